# Written by crawler_ros for `crawler-ros build-interfaces` (the pip path; a ROS install uses
# the distribution's rosbag2_interfaces): its interfaces, from their published descriptions, and their
# dependencies; the body shared by every package is cmake/interface_package.cmake.
cmake_minimum_required(VERSION 3.16)
project(rosbag2_interfaces C CXX)

include("${CRAWLER_ROS_CMAKE}/interface_package.cmake")
crawler_ros_interface_package(
  FILES
  "srv/Pause.srv"
  "srv/Resume.srv"
  "srv/TogglePaused.srv"
  "srv/IsPaused.srv"
  "srv/PlayNext.srv"
  "srv/Burst.srv"
  "srv/Seek.srv"
  "srv/SetRate.srv"
  "srv/GetRate.srv"
  DEPENDENCIES builtin_interfaces
)
