cmake_minimum_required(VERSION 3.8)
project(gear_msgs)

find_package(ament_cmake REQUIRED)
find_package(rosidl_default_generators REQUIRED)
find_package(builtin_interfaces REQUIRED)
find_package(std_msgs REQUIRED)

rosidl_generate_interfaces(${PROJECT_NAME}
  "msg/EncoderIntervals.msg"
  "msg/AngleSignal.msg"
  "msg/CrackEstimate.msg"
  "msg/ConsumerProgress.msg"
  "msg/TsaContext.msg"
  DEPENDENCIES builtin_interfaces std_msgs
)

ament_export_dependencies(rosidl_default_runtime)
ament_package()
