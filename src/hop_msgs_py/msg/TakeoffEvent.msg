# Take-off: the instant contact ends for good before the ballistic flight.

std_msgs/Header header                # stamp: simulation time of take-off; frame_id: "terrain"
uint32 hop_id                         # counts hops since the simulator started
geometry_msgs/Point position          # CoM at take-off [m]
geometry_msgs/Vector3 velocity        # CoM velocity at take-off [m/s]
float64 v_h                           # take-off speed |velocity| [m/s]
float64 theta_h                       # angle between velocity and the local ground plane [rad]
float64 takeoff_time                  # time from brake start to take-off [s]
uint32 micro_contacts                 # contact losses and re-contacts before take-off
BrakeCommand command                  # the brake command that caused this take-off
