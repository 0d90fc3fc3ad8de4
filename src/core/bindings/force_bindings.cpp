#include "bindings.hpp"
namespace harness_learning::bindings {
void bindForce(pybind11::module_&) {}
}  // namespace harness_learning::bindings
