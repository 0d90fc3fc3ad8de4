cmake_minimum_required(VERSION 3.16)
project(harness_learning)

set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
if(NOT CMAKE_BUILD_TYPE)
  set(CMAKE_BUILD_TYPE Release)
endif()
add_compile_options(-Wall -Wextra)

find_package(catkin REQUIRED COMPONENTS
  roscpp rospy std_msgs geometry_msgs sensor_msgs trajectory_msgs std_srvs
  visualization_msgs actionlib actionlib_msgs message_generation kdl_parser urdf)
find_package(Eigen3 REQUIRED)
find_package(orocos_kdl REQUIRED)
find_package(ompl REQUIRED)
find_package(Python3 REQUIRED COMPONENTS Interpreter Development)
find_package(pybind11 REQUIRED)

# Helpers of this package (cmake/): the pybind11 module, the C++ nodes, the core's gtest.
include(cmake/HarnessPythonModule.cmake)
include(cmake/HarnessRosNode.cmake)
include(cmake/HarnessCoreTests.cmake)

catkin_python_setup()

add_message_files(FILES Waypoint.msg Path.msg)
add_service_files(FILES GetMask.srv SetBoardPose.srv)
add_action_files(FILES ExecutePath.action MoveTo.action)
generate_messages(DEPENDENCIES std_msgs geometry_msgs sensor_msgs actionlib_msgs)

catkin_package(
  INCLUDE_DIRS src/core/include
  LIBRARIES harness_core
  CATKIN_DEPENDS message_runtime roscpp std_msgs geometry_msgs sensor_msgs trajectory_msgs
                 std_srvs visualization_msgs actionlib actionlib_msgs kdl_parser urdf
  DEPENDS EIGEN3 orocos_kdl)

include_directories(src/core/include)
include_directories(SYSTEM ${EIGEN3_INCLUDE_DIRS} ${orocos_kdl_INCLUDE_DIRS} ${catkin_INCLUDE_DIRS})

# The core: force math, kinematics. Free of ROS but for urdf/kdl_parser parsing.
add_library(harness_core
  src/core/force.cpp
  src/core/kinematics.cpp
  src/core/kinematics_path.cpp
  src/core/collision.cpp
  src/core/planner.cpp)
target_include_directories(harness_core SYSTEM PRIVATE ${OMPL_INCLUDE_DIRS})
target_link_libraries(harness_core PUBLIC ${orocos_kdl_LIBRARIES} ${OMPL_LIBRARIES} ${catkin_LIBRARIES})
set_target_properties(harness_core PROPERTIES POSITION_INDEPENDENT_CODE ON)

# Python module harness_learning.core (cmake/HarnessPythonModule.cmake).
harness_add_python_module(core
  SOURCES
    src/core/bindings/module.cpp
    src/core/bindings/force_bindings.cpp
    src/core/bindings/kinematics_bindings.cpp
    src/core/bindings/planner_bindings.cpp
  LINK harness_core)

# The C++ ROS node(s), outside the ROS-free core (cmake/HarnessRosNode.cmake).
harness_add_ros_node(contact_force_node src/ros_nodes/contact_force_node.cpp)

install(TARGETS harness_core
  ARCHIVE DESTINATION ${CATKIN_PACKAGE_LIB_DESTINATION}
  LIBRARY DESTINATION ${CATKIN_PACKAGE_LIB_DESTINATION}
  RUNTIME DESTINATION ${CATKIN_PACKAGE_BIN_DESTINATION})
install(DIRECTORY src/core/include/harness_learning/
  DESTINATION ${CATKIN_PACKAGE_INCLUDE_DESTINATION})
# Python nodes: one line each.
set(PYTHON_NODES
  nodes/robot_description
  nodes/sim_node
  nodes/learning_server
  nodes/ideal_robot_node
  nodes/camera_node
  nodes/report
  nodes/supervisor
  nodes/harness
  nodes/route_harness
  nodes/learn
  nodes/learn_offline
  nodes/gripper_adapter
  nodes/alignment_node
  nodes/board_markers
  nodes/plan_board
  nodes/board_check
)
if(PYTHON_NODES)
  catkin_install_python(PROGRAMS ${PYTHON_NODES} DESTINATION ${CATKIN_PACKAGE_BIN_DESTINATION})
endif()
install(DIRECTORY config launch urdf rviz DESTINATION ${CATKIN_PACKAGE_SHARE_DESTINATION})

if(CATKIN_ENABLE_TESTING)
  find_package(rostest REQUIRED)
  # The core's gtest binary and the URDF it loads (cmake/HarnessCoreTests.cmake).
  harness_add_core_gtest(test_core
    SOURCES
      test/gtest/main.cpp
      test/gtest/test_force.cpp
      test/gtest/test_kinematics.cpp
      test/gtest/test_planner.cpp)
endif()
