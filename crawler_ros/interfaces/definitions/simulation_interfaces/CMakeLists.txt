# Written by crawler_ros for `crawler-ros build-interfaces` (the pip path; a ROS install uses
# the distribution's simulation_interfaces): its interfaces, from their published descriptions, and their
# dependencies; the body shared by every package is cmake/interface_package.cmake.
cmake_minimum_required(VERSION 3.16)
project(simulation_interfaces C CXX)

include("${CRAWLER_ROS_CMAKE}/interface_package.cmake")
crawler_ros_interface_package(
  FILES
  "msg/Result.msg"
  "msg/SimulationState.msg"
  "msg/SimulatorFeatures.msg"
  "srv/GetSimulatorFeatures.srv"
  "srv/GetSimulationState.srv"
  "srv/SetSimulationState.srv"
  "srv/ResetSimulation.srv"
  "srv/StepSimulation.srv"
  "action/SimulateSteps.action"
  DEPENDENCIES builtin_interfaces action_msgs
)
