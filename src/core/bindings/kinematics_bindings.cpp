#include "bindings.hpp"
namespace harness_learning::bindings {
void bindKinematics(pybind11::module_&) {}
}  // namespace harness_learning::bindings
