// harness_learning.core: the C++ core exposed to Python (numpy in and out).
#include <pybind11/pybind11.h>

#include "bindings.hpp"

PYBIND11_MODULE(core, m) {
  m.doc() =
      "C++ core of harness_learning: contact force and score math, Panda kinematics. "
      "Units: metres, radians, newtons, seconds.";
  harness_learning::bindings::bindForce(m);
  harness_learning::bindings::bindKinematics(m);
  harness_learning::bindings::bindPlanner(m);
}
