# All contact elements at one instant, with their resultant on the rover.

std_msgs/Header header                # stamp: simulation time; frame_id: "terrain"
ContactElement[] elements
geometry_msgs/Vector3 total_force     # sum of element forces on the rover [N], terrain frame
geometry_msgs/Vector3 total_torque    # sum of element moments about the rover CoM [N m], terrain frame
