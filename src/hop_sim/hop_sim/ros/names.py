"""The stack's ROS names and QoS profiles, in one place (README, "The ROS 2 nodes").

Every node, the recorder and the demo take their topic, service and action names and their
QoS from here, so a name is spelled once (the replay publishes on the topics a recording
names). Importing this module loads rclpy.
"""

from __future__ import annotations

from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

CLOCK = "/clock"
ROVER_STATE = "/rover/state"
ROVER_ODOM = "/rover/odom"
ROVER_CONTACTS = "/rover/contacts"
ROVER_MARKER = "/rover/marker"
HOP_TAKEOFF = "/hop/takeoff"
HOP_TOUCHDOWN = "/hop/touchdown"
TERRAIN_MARKERS = "/terrain/markers"
TF = "/tf"
TF_STATIC = "/tf_static"
# What the live view (`hop view`) draws beyond the simulator's markers.
ROVER_TRAIL = "/rover/trail"
ROVER_CONTACT_MARKERS = "/rover/contact_markers"
ROVER_WHEELS = "/rover/wheels"

SIMULATOR = "/simulator"
PLACE_ROVER = f"{SIMULATOR}/place_rover"
EXECUTE_HOP = f"{SIMULATOR}/execute_hop"
# The ROS 2 simulation standard (simulation_interfaces), served under the simulator's namespace.
RESET_SIMULATION = f"{SIMULATOR}/reset_simulation"
GET_SIMULATION_STATE = f"{SIMULATOR}/get_simulation_state"
SET_SIMULATION_STATE = f"{SIMULATOR}/set_simulation_state"
STEP_SIMULATION = f"{SIMULATOR}/step_simulation"
SIMULATE_STEPS = f"{SIMULATOR}/simulate_steps"
GET_ENTITIES = f"{SIMULATOR}/get_entities"
GET_ENTITY_STATE = f"{SIMULATOR}/get_entity_state"
SET_ENTITY_STATE = f"{SIMULATOR}/set_entity_state"
GET_SIMULATOR_FEATURES = f"{SIMULATOR}/get_simulator_features"
PLAN_HOP = "/plan_hop"
HOP_TO = "/hop_to"

# What `hop record` records by default: every topic the simulator publishes.
PROJECT_TOPICS = (CLOCK, ROVER_STATE, ROVER_ODOM, ROVER_CONTACTS, HOP_TAKEOFF, HOP_TOUCHDOWN,
                  TERRAIN_MARKERS, ROVER_MARKER, TF, TF_STATIC)
PROJECT_NAMESPACES = ("/hop/", "/rover/")

# Events (take-off, touchdown, the terrain) are kept for late subscribers and the recorder.
EVENT_QOS = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE,
                       durability=DurabilityPolicy.TRANSIENT_LOCAL, history=HistoryPolicy.KEEP_LAST)
# The streams are reliable with a deep writer history: at real_time_factor 0 the simulator
# publishes in bursts (thousands of states a second), and a reliable keep-last writer drops what
# falls out of its history before a slower reader (a recorder) has it. The state is also
# transient_local, so a node that starts later learns where the rover is (and the latest states).
STREAM_HISTORY = 1000
STATE_QOS = QoSProfile(depth=STREAM_HISTORY, reliability=ReliabilityPolicy.RELIABLE,
                       durability=DurabilityPolicy.TRANSIENT_LOCAL, history=HistoryPolicy.KEEP_LAST)
# Plain reliable streams: /clock, odometry, contacts (a depth alone: rclpy's default profile,
# keep_last, reliable, volatile).
CLOCK_DEPTH = STREAM_HISTORY
STREAM_DEPTH = STREAM_HISTORY
# tf2's profiles, /tf reliable (with the streams' history) and /tf_static reliable +
# transient_local (every static frame is in the one message a late subscriber gets).
TF_DEPTH = STREAM_HISTORY
TF_STATIC_QOS = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                           durability=DurabilityPolicy.TRANSIENT_LOCAL, history=HistoryPolicy.KEEP_LAST)
# The live view's drawings: the trail keeps the state's history for late subscribers (a viewer
# or recorder that starts later gets the last STREAM_HISTORY segments), the wheels are latched
# (one message has all six), the contact markers stream as /rover/contacts does.
TRAIL_QOS = STATE_QOS
WHEELS_QOS = TF_STATIC_QOS
CONTACT_MARKERS_DEPTH = STREAM_HISTORY
