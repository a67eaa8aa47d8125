"""MCAP recordings without ROS: message definitions, QoS metadata, the writer and the reader.

The file format is the MCAP `ros2` profile as rosbag2 writes it (`writer`); `reader` reads
such files back and summarises them. Nothing here imports rclpy or a message package: the ROS
shells that subscribe and publish are `hop_sim.ros.recorder` and `hop_sim.ros.replayer`.
"""
