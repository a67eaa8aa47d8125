"""hop_sim: hopping-rover physics (ROS-free modules) and the simulator node.

The physics modules import numpy and scipy only; `rclpy` is imported by the node and the
ROS-facing parts of the command-line tool alone.
"""

__version__ = "0.1.0"
