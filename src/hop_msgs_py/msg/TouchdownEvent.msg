# First touchdown after a take-off, or the rover settling at rest after its bounces.

uint8 KIND_TOUCHDOWN=0
uint8 KIND_SETTLED=1

std_msgs/Header header                # stamp: simulation time; frame_id: "terrain"
uint32 hop_id                         # the hop this event ends (same as its TakeoffEvent)
uint8 kind                            # KIND_TOUCHDOWN or KIND_SETTLED
geometry_msgs/Point position          # CoM at this event [m]
geometry_msgs/Point takeoff_position  # CoM at take-off [m]
float64 distance                      # horizontal distance from the take-off position [m]
float64 flight_time                   # time from take-off to this event [s]
uint32 bounces                        # touchdowns since take-off (KIND_SETTLED), else 1
