# The message types of vfc-hil's recordings, for a ROS 2 workspace: with this package built,
# `ros2 bag play` publishes /vfc/sample, /vfc/events, /can/frames and /vfc/summary too
# (docs/ros2.md).
cmake_minimum_required(VERSION 3.8)
project(vfc_hil_msgs)

find_package(ament_cmake REQUIRED)
find_package(diagnostic_msgs REQUIRED)
find_package(rosidl_default_generators REQUIRED)

rosidl_generate_interfaces(${PROJECT_NAME}
  "msg/Sample.msg"
  "msg/Event.msg"
  "msg/CanFrame.msg"
  "msg/Summary.msg"
  DEPENDENCIES diagnostic_msgs
)

ament_export_dependencies(rosidl_default_runtime)
ament_package()
