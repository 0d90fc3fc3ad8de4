// Each part of the core registers its own Python functions on the module.
#pragma once

#include <pybind11/pybind11.h>

namespace harness_learning::bindings {

void bindForce(pybind11::module_& m);
void bindKinematics(pybind11::module_& m);
void bindPlanner(pybind11::module_& m);

}  // namespace harness_learning::bindings
