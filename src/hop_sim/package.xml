<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>hop_sim</name>
  <version>0.1.0</version>
  <description>Hopping-rover simulator: rigid-body and flywheel dynamics, polygonal elastic-foundation contact, rock terrains, the simulator node and the hop command-line tool.</description>
  <maintainer email="maintainers@hop-stack.org">hop stack maintainers</maintainer>
  <license>Apache-2.0</license>

  <!-- ROS: the node, its interfaces, and the packages whose .msg files the recorder reads
       from share/ for its MCAP schemas (std_msgs/Header, builtin_interfaces/Time). -->
  <exec_depend>rclpy</exec_depend>
  <exec_depend>rcl_interfaces</exec_depend>
  <exec_depend>ament_index_python</exec_depend>
  <exec_depend>hop_msgs</exec_depend>
  <exec_depend>builtin_interfaces</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>nav_msgs</exec_depend>
  <exec_depend>visualization_msgs</exec_depend>
  <exec_depend>rosgraph_msgs</exec_depend>
  <exec_depend>tf2_msgs</exec_depend>
  <exec_depend>simulation_interfaces</exec_depend>

  <!-- Python, by their rosdep keys (rosdistro rosdep/python.yaml). -->
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-scipy</exec_depend>
  <exec_depend>python3-numba</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>
  <exec_depend>python3-trimesh-pip</exec_depend>
  <!-- rosdep has no key for these; install them from PyPI (requirements.txt pins them):
       mcap (recording, replay), mcap-ros2-support (hop replay's summary), zstandard and lz4
       (the reader's own chunk decompression, checked against the chunk's CRC), distributed (studies on a Dask cluster; it brings dask) and foxglove-sdk
       (hop view's Foxglove WebSocket server). -->

  <!-- hop demo starts hop_control's controller as a separate process when it is installed;
       that is a launch-style edge, not a dependency: hop_control depends on hop_sim. -->

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
