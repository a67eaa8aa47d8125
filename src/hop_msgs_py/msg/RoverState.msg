# Rover state, published by the simulator at its state rate.
# Frames: header.frame_id is the terrain frame ("terrain", z up); child_frame_id the body ("base_link").

uint8 PHASE_RESTING=0   # at rest, no brake command active
uint8 PHASE_BRAKING=1   # brake acting, rover in contact
uint8 PHASE_CONTACT=2   # in contact after the brake (micro-contacts, bounces, sliding)
uint8 PHASE_FLIGHT=3    # no contact
uint8 PHASE_SETTLED=4   # came to rest after a hop

std_msgs/Header header                # stamp: simulation time
string child_frame_id                 # "base_link"
geometry_msgs/Pose pose               # centre of mass [m] and attitude of base_link, in header.frame_id
geometry_msgs/Twist twist             # linear: CoM velocity [m/s]; angular: shell angular velocity [rad/s]; both relative to and in header.frame_id (which spins with a rotating asteroid)
geometry_msgs/Vector3 body_rates      # shell angular velocity [rad/s] in base_link, inertial (what a gyro on board measures)
float64[6] flywheel_speeds            # wheel speeds relative to the shell [rad/s], order +x,-x,+y,-y,+z,-z, about each wheel's body axis
bool in_contact                       # true when at least one contact element exists
uint32 contact_element_count          # number of contact elements (polygons) at this instant
uint8 phase                           # one of PHASE_*
