cmake_minimum_required(VERSION 3.16)
project(glider_msgs)

find_package(ament_cmake REQUIRED)
find_package(rosidl_default_generators REQUIRED)
find_package(std_msgs REQUIRED)

rosidl_generate_interfaces(${PROJECT_NAME}
  "msg/Pitch.msg"
  "msg/MovingMass.msg"
  "msg/Ballast.msg"
  "msg/Depth.msg"
  "msg/ActuatorCommand.msg"
  "msg/GlidePath.msg"
  "msg/GliderState.msg"
  "msg/PositionFix.msg"
  "msg/StepMeasurements.msg"
  "msg/Heading.msg"
  "msg/Roll.msg"
  "msg/Course.msg"
  "msg/Navigation.msg"
  "msg/MissionProgress.msg"
  "msg/WaterDensity.msg"
  "msg/BuoyancyChange.msg"
  "srv/SetGlidePath.srv"
  DEPENDENCIES std_msgs
)

ament_export_dependencies(rosidl_default_runtime)
ament_package()
