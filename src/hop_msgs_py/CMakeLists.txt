cmake_minimum_required(VERSION 3.16)
project(hop_msgs)

find_package(ament_cmake REQUIRED)
find_package(rosidl_default_generators REQUIRED)
find_package(std_msgs REQUIRED)
find_package(geometry_msgs REQUIRED)

rosidl_generate_interfaces(${PROJECT_NAME}
  "msg/RoverState.msg"
  "msg/ContactElement.msg"
  "msg/ContactArray.msg"
  "msg/BrakeCommand.msg"
  "msg/TakeoffEvent.msg"
  "msg/TouchdownEvent.msg"
  "srv/PlanHop.srv"
  "srv/PlaceRover.srv"
  "action/ExecuteHop.action"
  "action/HopTo.action"
  DEPENDENCIES std_msgs geometry_msgs
)

ament_export_dependencies(rosidl_default_runtime)
ament_package()
