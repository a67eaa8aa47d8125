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

PLACE_ROVER = "/simulator/place_rover"
EXECUTE_HOP = "/simulator/execute_hop"
PLAN_HOP = "/plan_hop"

# What `hop record` records by default: every topic the simulator publishes.
PROJECT_TOPICS = (CLOCK, ROVER_STATE, ROVER_ODOM, ROVER_CONTACTS, HOP_TAKEOFF, HOP_TOUCHDOWN,
                  TERRAIN_MARKERS, ROVER_MARKER)
PROJECT_NAMESPACES = ("/hop/", "/rover/")

# Events (take-off, touchdown, the terrain) are kept for late subscribers and the recorder.
EVENT_QOS = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE,
                       durability=DurabilityPolicy.TRANSIENT_LOCAL, history=HistoryPolicy.KEEP_LAST)
# The state stream is reliable so a recorder keeps every sample; transient_local with a short
# history so a node that starts later still learns where the rover is.
STATE_QOS = QoSProfile(depth=50, reliability=ReliabilityPolicy.RELIABLE,
                       durability=DurabilityPolicy.TRANSIENT_LOCAL, history=HistoryPolicy.KEEP_LAST)
# Plain reliable streams: /clock, odometry, contacts (a depth alone: rclpy's default profile,
# keep_last, reliable, volatile).
CLOCK_DEPTH = 100
STREAM_DEPTH = 50
