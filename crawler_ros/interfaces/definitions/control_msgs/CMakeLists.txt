# Written by crawler_ros for `crawler-ros build-interfaces` (the pip path; a ROS install uses
# the distribution's control_msgs): its interfaces, from their published descriptions, and their
# dependencies; the body shared by every package is cmake/interface_package.cmake.
cmake_minimum_required(VERSION 3.16)
project(control_msgs C CXX)

include("${CRAWLER_ROS_CMAKE}/interface_package.cmake")
crawler_ros_interface_package(
  FILES
  "msg/JointTolerance.msg"
  "msg/JointComponentTolerance.msg"
  "action/FollowJointTrajectory.action"
  DEPENDENCIES builtin_interfaces std_msgs trajectory_msgs action_msgs
)
