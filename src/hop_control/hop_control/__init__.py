"""hop_control: the trial-hop planner (ROS-free, `planner`) and the controller node."""
