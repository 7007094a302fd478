cmake_minimum_required(VERSION 3.8)
project(tasched_interfaces)

find_package(ament_cmake REQUIRED)
find_package(rosidl_default_generators REQUIRED)
find_package(builtin_interfaces REQUIRED)
find_package(std_msgs REQUIRED)
find_package(action_msgs REQUIRED)

set(interface_files
  "msg/SkyField.msg"
  "msg/SchedulingBlock.msg"
  "msg/SitePlan.msg"
  "msg/ObservationTask.msg"
  "msg/TelescopeQueue.msg"
  "msg/TelescopeStatus.msg"
  "msg/ObservationResult.msg"
  "msg/SiteConditions.msg"
  "msg/SiteReport.msg"
  "msg/PlanStatistics.msg"
  "msg/TargetState.msg"
  "srv/SubmitTarget.srv"
  "srv/Replan.srv"
  "srv/SetTelescopeState.srv"
  "srv/GetSitePlan.srv"
  "srv/CancelTarget.srv"
  "srv/GetTargetState.srv"
  "action/ExecuteObservation.action"
)

rosidl_generate_interfaces(${PROJECT_NAME}
  ${interface_files}
  DEPENDENCIES builtin_interfaces std_msgs action_msgs
)

ament_export_dependencies(rosidl_default_runtime)
ament_package()
