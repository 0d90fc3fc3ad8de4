# harness_add_python_module(<name> SOURCES <file>... [LINK <target>...])
#
# A pybind11 extension module harness_learning.<name>. It is written next to the Python package
# that catkin generates in the devel space (so `from harness_learning import <name>` works after
# sourcing devel/setup.bash) and installed beside the package's Python files.
function(harness_add_python_module name)
  cmake_parse_arguments(ARG "" "" "SOURCES;LINK" ${ARGN})
  if(NOT ARG_SOURCES)
    message(FATAL_ERROR "harness_add_python_module(${name}): no SOURCES")
  endif()
  add_library(${name} MODULE ${ARG_SOURCES})
  target_link_libraries(${name} PRIVATE pybind11::module ${ARG_LINK})
  pybind11_extension(${name})
  set_target_properties(${name} PROPERTIES
    LIBRARY_OUTPUT_DIRECTORY ${CATKIN_DEVEL_PREFIX}/${CATKIN_PACKAGE_PYTHON_DESTINATION})
  install(TARGETS ${name} LIBRARY DESTINATION ${CATKIN_PACKAGE_PYTHON_DESTINATION})
endfunction()
