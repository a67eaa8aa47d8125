"""The paper's control strategy (§3.2), ROS-free: ``planner`` (eqs. 30 and 31, the shooting
planner, hop directions, yaw), ``settings`` (the controller's parameters and their defaults) and
``strategy`` (the trial-hop decisions the controller node and the studies share, and their play
on a simulation)."""
