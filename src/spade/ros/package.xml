<?xml version="1.0"?>
<!-- Lets rospack / roslaunch find the node in the build folder (CMake copies this file beside spade_ros);
     the node itself is built by the project's CMake, not by catkin. -->
<package format="2">
  <name>spade_ros</name>
  <version>0.1.0</version>
  <description>SPADE metric depth from one RGB image + sparse metric points (stereo, clouds, sparse depth).</description>
  <maintainer email="spade@example.invalid">SPADE</maintainer>
  <license>Apache-2.0</license>
  <buildtool_depend>cmake</buildtool_depend>
  <depend>roscpp</depend>
  <depend>sensor_msgs</depend>
  <depend>std_msgs</depend>
  <depend>diagnostic_msgs</depend>
  <depend>message_filters</depend>
</package>
