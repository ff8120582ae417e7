<?xml version="1.0"?>
<!-- spade_ros on a rectified stereo camera (stereo_image_proc-style topics), docs/ros.md.
     The build folder build/src/spade/ros is a ROS package (package.xml, the spade_ros program, launch/):
       ROS_PACKAGE_PATH=$PWD/build/src/spade/ros:$ROS_PACKAGE_PATH roslaunch spade_ros spade_stereo.launch camera:=/stereo
     Outputs: $(arg camera)/depth, confidence, sparse_points_used, points; /diagnostics. -->
<launch>
  <arg name="camera" default="/stereo"/>            <!-- namespace holding left/ and right/ -->
  <arg name="models_dir" default=""/>               <!-- folder with the weights ("" = $SPADE_MODELS_DIR, ./models) -->
  <arg name="weights" default=""/>
  <arg name="backbone" default=""/>
  <arg name="weight_free" default="false"/>         <!-- true: no network (edge-aware completion) -->
  <arg name="device" default="cpu"/>
  <arg name="precision" default="fp32"/>
  <arg name="threads" default="0"/>                 <!-- 0 = all cores -->
  <arg name="policy" default="drop-oldest"/>        <!-- or block -->
  <arg name="queue_size" default="4"/>
  <arg name="stereo_threads" default="1"/>
  <arg name="approximate_sync" default="false"/>

  <node pkg="spade_ros" type="spade_ros" name="spade_ros" ns="$(arg camera)" output="screen">
    <param name="input" value="stereo"/>
    <param name="models_dir" value="$(arg models_dir)"/>
    <param name="weights" value="$(arg weights)"/>
    <param name="backbone" value="$(arg backbone)"/>
    <param name="weight_free" value="$(arg weight_free)"/>
    <param name="device" value="$(arg device)"/>
    <param name="precision" value="$(arg precision)"/>
    <param name="threads" value="$(arg threads)"/>
    <param name="policy" value="$(arg policy)"/>
    <param name="queue_size" value="$(arg queue_size)"/>
    <param name="stereo_threads" value="$(arg stereo_threads)"/>
    <param name="approximate_sync" value="$(arg approximate_sync)"/>
    <param name="sync_queue_size" value="5"/>
    <param name="max_stamp_difference" value="0.005"/>
    <param name="cloud_decimation" value="4"/>
    <param name="diagnostics_period" value="1.0"/>
    <!-- a driver with other names: remap, e.g. -->
    <!-- <remap from="left/image_rect" to="left/image_rect_color"/> -->
  </node>
</launch>
