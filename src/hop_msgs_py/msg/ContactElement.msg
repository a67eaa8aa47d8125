# One contact element of the elastic-foundation model (paper eqs. 8-14). Terrain frame, SI units.

geometry_msgs/Point center            # element centre, where its force acts [m]
geometry_msgs/Vector3 normal          # unit normal, from the terrain body into the rover
float64 normal_force                  # F_n >= 0 [N] (spring + ramped damping, no tension)
geometry_msgs/Vector3 friction_force  # regularised Coulomb friction on the rover [N]
float64 penetration                   # u_n [m]
float64 area                          # A_k, projected on the plane normal to `normal` [m^2]
int32 terrain_body_id                 # -1: ground plane; >= 0: rock index in the terrain
geometry_msgs/Point[] cell            # the polygon of area A_k the element stands for, corners in order,
                                      # in the plane through `center` normal to `normal` [m]
