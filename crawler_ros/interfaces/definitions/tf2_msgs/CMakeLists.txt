# Written by crawler_ros for `crawler-ros build-interfaces` (the pip path; a ROS install uses
# the distribution's tf2_msgs): its interfaces, from their published descriptions, and their
# dependencies; the body shared by every package is cmake/interface_package.cmake.
cmake_minimum_required(VERSION 3.16)
project(tf2_msgs C CXX)

include("${CRAWLER_ROS_CMAKE}/interface_package.cmake")
crawler_ros_interface_package(
  FILES
  "msg/TFMessage.msg"
  DEPENDENCIES geometry_msgs
)
