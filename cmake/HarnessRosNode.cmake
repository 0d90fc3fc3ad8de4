# harness_add_ros_node(<name> <source>)
#
# A C++ ROS node: the thin roscpp adapter around the ROS-free core (harness_core). It is built
# after every message this package and its dependencies generate and installed in the package's
# lib directory, so that `rosrun harness_learning <name>` and launch files find it.
function(harness_add_ros_node name source)
  add_executable(${name} ${source})
  target_link_libraries(${name} harness_core ${catkin_LIBRARIES})
  add_dependencies(${name} ${${PROJECT_NAME}_EXPORTED_TARGETS} ${catkin_EXPORTED_TARGETS})
  install(TARGETS ${name} RUNTIME DESTINATION ${CATKIN_PACKAGE_BIN_DESTINATION})
endfunction()
