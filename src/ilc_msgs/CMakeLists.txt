cmake_minimum_required(VERSION 3.8)
project(ilc_msgs)

find_package(ament_cmake REQUIRED)
find_package(rosidl_default_generators REQUIRED)
find_package(builtin_interfaces REQUIRED)
find_package(std_msgs REQUIRED)
find_package(sensor_msgs REQUIRED)
find_package(diagnostic_msgs REQUIRED)

rosidl_generate_interfaces(${PROJECT_NAME}
  "msg/FrequencyBand.msg"
  "msg/JointCertificate.msg"
  "msg/ConvergenceCertificate.msg"
  "msg/MemoryProvenance.msg"
  "msg/FeedforwardMemory.msg"
  "msg/TrialFinished.msg"
  "msg/TrialReport.msg"
  "srv/GetNextMemory.srv"
  "srv/LearnFromBag.srv"
  "srv/ResetJoints.srv"
  "srv/Rollback.srv"
  DEPENDENCIES builtin_interfaces std_msgs sensor_msgs diagnostic_msgs
)

ament_export_dependencies(rosidl_default_runtime)
ament_package()
