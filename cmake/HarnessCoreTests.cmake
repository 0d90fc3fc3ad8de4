# harness_add_core_gtest(<name> SOURCES <file>...)
#
# The gtest binary of the ROS-free core (linked with harness_core). Two compile definitions
# point it at its inputs: HARNESS_SOURCE_DIR (the package, for config/robot.yaml) and
# HARNESS_TEST_URDF, the Panda URDF generated at build time from urdf/panda.urdf.in and
# config/robot.yaml by `python -m harness_learning.robot.description` (regenerated when either
# or the generator changes). Call it inside if(CATKIN_ENABLE_TESTING).
function(harness_add_core_gtest name)
  cmake_parse_arguments(ARG "" "" "SOURCES" ${ARGN})
  catkin_add_gtest(${name} ${ARG_SOURCES})
  target_link_libraries(${name} harness_core)
  set(urdf ${CMAKE_CURRENT_BINARY_DIR}/panda.urdf)
  add_custom_command(OUTPUT ${urdf}
    COMMAND ${CMAKE_COMMAND} -E env PYTHONPATH=${CMAKE_CURRENT_SOURCE_DIR}/src
      ${PYTHON_EXECUTABLE} -m harness_learning.robot.description -o ${urdf}
    DEPENDS urdf/panda.urdf.in config/robot.yaml src/harness_learning/robot/description.py
    WORKING_DIRECTORY ${CMAKE_CURRENT_SOURCE_DIR})
  add_custom_target(${name}_urdf DEPENDS ${urdf})
  add_dependencies(${name} ${name}_urdf)
  target_compile_definitions(${name} PRIVATE
    HARNESS_SOURCE_DIR="${CMAKE_CURRENT_SOURCE_DIR}"
    HARNESS_TEST_URDF="${urdf}")
endfunction()
