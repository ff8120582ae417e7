# The spade_ros node (docs/ros.md): a ROS-agnostic adapter (depth_node_core.{h,cc}: plain images, camera
# parameters and points in, plain outputs and counters out; owns the streaming Pipeline and the DepthEstimator)
# and the ROS 1 plumbing (ros1_node.cc), built when roscpp is found through pkg-config (Debian 12's ROS 1
# packages: libroscpp-dev, libsensor-msgs-dev, libdiagnostic-msgs-dev, libmessage-filters-dev).
if(NOT TARGET spade_stereo)
  message(STATUS "spade_ros: skipped (needs the OpenCV build for stereo: SPADE_WITH_OPENCV=ON)")
  return()
endif()

# The adapter and the reference program need no ROS: always built, and tested without a ROS master.
add_library(spade_ros_core depth_node_core.cc)
target_include_directories(spade_ros_core PUBLIC $<BUILD_INTERFACE:${PROJECT_SOURCE_DIR}/src>
                           $<BUILD_INTERFACE:${PROJECT_BINARY_DIR}/include>)
target_link_libraries(spade_ros_core PUBLIC spade_pipeline spade_stereo PRIVATE spade_app)
spade_target_warnings(spade_ros_core)

# The library's output for the inputs the ROS tests publish (their expected values).
add_executable(spade_ros_reference ros_reference.cc)
target_link_libraries(spade_ros_reference PRIVATE spade_pipeline spade_stereo spade_io)
spade_target_warnings(spade_ros_reference)

if(SPADE_BUILD_TESTS)
  add_executable(ros_depth_node_core_test depth_node_core_test.cc)
  target_link_libraries(ros_depth_node_core_test PRIVATE spade_ros_core spade_testing)
  spade_target_warnings(ros_depth_node_core_test)
  add_test(NAME ros_depth_node_core_test COMMAND ros_depth_node_core_test)
  set_tests_properties(ros_depth_node_core_test PROPERTIES ENVIRONMENT "SPADE_SHARED_DIR=${SPADE_SHARED_DIR}"
                       TIMEOUT 300 SKIP_RETURN_CODE 77)
endif()

find_package(PkgConfig QUIET)
if(PkgConfig_FOUND)
  pkg_check_modules(SPADE_ROS1 QUIET IMPORTED_TARGET roscpp sensor_msgs std_msgs diagnostic_msgs message_filters)
endif()
if(NOT SPADE_ROS1_FOUND)
  message(STATUS "spade_ros: roscpp not found (pkg-config roscpp sensor_msgs std_msgs diagnostic_msgs "
                 "message_filters; Debian: libroscpp-dev libsensor-msgs-dev libdiagnostic-msgs-dev "
                 "libmessage-filters-dev): the ROS node is not built")
  return()
endif()
message(STATUS "spade_ros: building the ROS 1 node against roscpp ${SPADE_ROS1_roscpp_VERSION}")

add_executable(spade_ros ros1_node.cc)
# Imported targets' include folders are SYSTEM includes: ROS headers do not trip the project's -Werror.
target_link_libraries(spade_ros PRIVATE spade_ros_core PkgConfig::SPADE_ROS1)
spade_target_warnings(spade_ros)
# The build folder is a ROS package for rospack/roslaunch: package.xml and launch/ beside the program
# (ROS_PACKAGE_PATH=build/src/spade/ros roslaunch spade_ros spade_stereo.launch; docs/ros.md).
configure_file(package.xml ${CMAKE_CURRENT_BINARY_DIR}/package.xml COPYONLY)
configure_file(launch/spade_stereo.launch ${CMAKE_CURRENT_BINARY_DIR}/launch/spade_stereo.launch COPYONLY)
install(TARGETS spade_ros RUNTIME DESTINATION lib/spade_ros)  # where roslaunch looks for a package's nodes
install(FILES package.xml DESTINATION share/spade_ros)
install(FILES launch/spade_stereo.launch DESTINATION share/spade_ros/launch)

# Tests against a real ROS master (rosmaster on 127.0.0.1, a free port), driven by Debian's rospy. The pyenv
# `python3` on PATH has no rospy: the system interpreter runs them.
if(SPADE_BUILD_TESTS)
  set(_ros_python /usr/bin/python3)
  execute_process(COMMAND ${_ros_python} -c "import rospy, rosbag, numpy, PIL, sensor_msgs.msg, diagnostic_msgs.msg"
                  RESULT_VARIABLE _ros_py_rc OUTPUT_QUIET ERROR_QUIET)
  find_program(SPADE_ROSMASTER rosmaster)
  if(NOT _ros_py_rc EQUAL 0 OR NOT SPADE_ROSMASTER)
    message(STATUS "spade_ros: no rosmaster, or ${_ros_python} lacks rospy/rosbag/numpy/PIL/sensor_msgs/diagnostic_msgs (Debian: python3-rospy python3-rosbag python3-sensor-msgs python3-diagnostic-msgs): ROS node tests not added")
  else()
    foreach(_case stereo_exact image_sparse_depth image_cloud flood_drop_oldest bad_messages rosbag_playback
                  launch_file bad_parameters)
      add_test(NAME ros_node_${_case}
               COMMAND ${_ros_python} ${CMAKE_CURRENT_SOURCE_DIR}/test/ros_node_test.py RosNodeTest.test_${_case})
      set_tests_properties(ros_node_${_case} PROPERTIES TIMEOUT 180 SKIP_RETURN_CODE 77 ENVIRONMENT
        "SPADE_ROS_NODE=$<TARGET_FILE:spade_ros>;SPADE_ROS_REFERENCE=$<TARGET_FILE:spade_ros_reference>;ROS_HOME=${CMAKE_CURRENT_BINARY_DIR}/ros_home")
    endforeach()
  endif()
endif()
