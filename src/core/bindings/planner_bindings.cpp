// Python bindings of the collision model and the transit planner (numpy in and out;
// std::invalid_argument -> ValueError, std::runtime_error -> RuntimeError).
#include <pybind11/eigen.h>
#include <pybind11/stl.h>

#include <memory>
#include <optional>

#include "bindings.hpp"
#include "harness_learning/collision.hpp"
#include "harness_learning/planner.hpp"

namespace py = pybind11;

namespace harness_learning::bindings {

namespace {

Box makeBox(const std::string& name, const Eigen::Matrix4d& pose,
            const Eigen::Vector3d& half_extents) {
  const Eigen::Matrix3d r = pose.topLeftCorner<3, 3>();
  if (!pose.allFinite() || (r.transpose() * r - Eigen::Matrix3d::Identity()).norm() > 1e-6) {
    throw std::invalid_argument("box '" + name + "': pose must be a finite rigid 4x4 transform");
  }
  Box b;
  b.name = name;
  b.pose.matrix() = pose;
  b.half_extents = half_extents;
  return b;
}

}  // namespace

void bindPlanner(py::module_& m) {
  py::class_<Box>(m, "Box", "An oriented box of the planning scene (base frame, metres).")
      .def(py::init(&makeBox), py::arg("name"), py::arg("pose"), py::arg("half_extents"),
           "name, pose (4, 4) of the box centre and axes in the base frame, half_extents (3,) "
           "[m] > 0.")
      .def_readonly("name", &Box::name)
      .def_property_readonly("pose", [](const Box& b) { return Eigen::Matrix4d(b.pose.matrix()); })
      .def_readonly("half_extents", &Box::half_extents)
      .def("__repr__", [](const Box& b) { return "<Box " + b.name + ">"; });

  py::class_<Capsule>(m, "Capsule", "Segment a-b [m] swept by a sphere of radius [m].")
      .def_readonly("link", &Capsule::link)
      .def_readonly("a", &Capsule::a)
      .def_readonly("b", &Capsule::b)
      .def_readonly("radius", &Capsule::radius);

  py::class_<ArmCollisionModel, std::shared_ptr<ArmCollisionModel>>(m, "ArmCollisionModel", R"doc(
The arm's URDF collision shapes as capsules (KDL forward kinematics) against scene boxes.
Distances [m] are exact capsule-box and capsule-capsule distances (0 on contact).)doc")
      .def(py::init<const std::string&, std::vector<Box>, const std::string&, const std::string&,
                    bool>(),
           py::arg("urdf_xml"), py::arg("boxes"), py::arg("base_link") = "panda_link0",
           py::arg("tip_link") = "tcp", py::arg("self_collision") = true,
           "boxes: list of Box in the base frame; self_collision adds hand-vs-base pairs.")
      .def_property_readonly("joint_names", &ArmCollisionModel::jointNames)
      .def_property_readonly("lower", &ArmCollisionModel::lower, "(7,) [rad]")
      .def_property_readonly("upper", &ArmCollisionModel::upper, "(7,) [rad]")
      .def_property_readonly("boxes", &ArmCollisionModel::boxes)
      .def_property_readonly("capsules", &ArmCollisionModel::capsules,
                             "list of Capsule, each in its link's frame")
      .def_property_readonly("pair_count", &ArmCollisionModel::pairCount)
      .def("capsules_at", &ArmCollisionModel::capsulesAt, py::arg("q"),
           "list of Capsule placed in the base frame for joints q (7,) [rad]")
      .def("clearance", &ArmCollisionModel::clearance, py::arg("q"),
           "smallest distance [m] between the arm and the boxes (or itself) at q")
      .def(
          "nearest",
          [](const ArmCollisionModel& c, const Eigen::VectorXd& q) {
            const Proximity p = c.nearest(q);
            return py::make_tuple(p.distance, p.link, p.object);
          },
          py::arg("q"), "(distance [m], link, object) of the closest pair at q")
      .def("pair_distances", &ArmCollisionModel::pairDistances, py::arg("q"))
      .def(
          "motion_clear",
          [](const ArmCollisionModel& c, const Eigen::VectorXd& q0, const Eigen::VectorXd& q1,
             double margin, double tolerance) {
            double fraction = 0.0;
            int checks = 0;
            const bool ok = c.motionClear(q0, q1, margin, tolerance, &fraction, &checks);
            return py::make_tuple(ok, fraction, checks);
          },
          py::arg("q0"), py::arg("q1"), py::arg("margin"), py::arg("tolerance"),
          "(clear, fraction, checks): clear when the straight motion q0 -> q1 keeps >= margin "
          "[m] at every instant (conservative advancement; checked states need margin + "
          "tolerance); fraction of the motion certified; number of states computed.");

  py::class_<PlanResult>(m, "PlanResult", "A planned joint-space path.")
      .def_readonly("path", &PlanResult::path, "(K, 7) vertices [rad], start to goal")
      .def_readonly("planning_time", &PlanResult::planning_time, "[s] wall time of plan()")
      .def_readonly("raw_vertices", &PlanResult::raw_vertices, "vertices before simplification")
      .def_readonly("direct", &PlanResult::direct, "the straight motion was free")
      .def_readonly("length", &PlanResult::length, "[rad] joint-space length");

  py::class_<MotionPlanner>(m, "MotionPlanner", R"doc(
Collision-free joint-space transit planner: OMPL RRTConnect within the joint limits, then
shortcutting; every edge certified to keep `margin` [m] at every instant.)doc")
      .def(py::init([](std::shared_ptr<ArmCollisionModel> model, double margin, double tolerance,
                       double time_limit, double range, unsigned int seed, bool simplify,
                       int shortcut_rounds) {
             PlannerOptions o;
             o.margin = margin;
             o.tolerance = tolerance;
             o.time_limit = time_limit;
             o.range = range;
             o.seed = seed;
             o.simplify = simplify;
             o.shortcut_rounds = shortcut_rounds;
             return MotionPlanner(std::move(model), o);
           }),
           py::arg("model"), py::kw_only(), py::arg("margin") = 0.005, py::arg("tolerance") = 0.002,
           py::arg("time_limit") = 1.0, py::arg("range") = 0.0, py::arg("seed") = 0,
           py::arg("simplify") = true, py::arg("shortcut_rounds") = 3,
           "margin [m] kept at all times, tolerance [m] extra clearance of checked states, "
           "time_limit [s], range [rad] longest RRT edge (0: OMPL default), seed of OMPL's "
           "RNG (set before every plan), simplify, shortcut_rounds.")
      .def_property_readonly("margin", [](const MotionPlanner& p) { return p.options().margin; })
      .def_property_readonly("tolerance",
                             [](const MotionPlanner& p) { return p.options().tolerance; })
      .def_property_readonly("time_limit",
                             [](const MotionPlanner& p) { return p.options().time_limit; })
      .def("is_valid", &MotionPlanner::isValid, py::arg("q"),
           "q within limits and >= margin + tolerance from everything")
      .def("why_invalid", &MotionPlanner::whyInvalid, py::arg("q"), py::arg("what") = "q",
           "'' when q is valid, else the reason naming the joint or the link and object")
      .def("motion_valid", &MotionPlanner::motionValid, py::arg("q0"), py::arg("q1"))
      .def("first_invalid_segment", &MotionPlanner::firstInvalidSegment, py::arg("path"),
           "-1 when every segment of path (K, 7) keeps the margin, else the first bad one")
      .def(
          "plan",
          [](const MotionPlanner& p, const Eigen::VectorXd& start, const Eigen::VectorXd& goal,
             std::optional<double> time_limit, std::optional<unsigned int> seed,
             std::optional<bool> simplify) {
            PlannerOptions o = p.options();
            if (time_limit) o.time_limit = *time_limit;
            if (seed) o.seed = *seed;
            if (simplify) o.simplify = *simplify;
            py::gil_scoped_release release;
            return p.plan(start, goal, o);
          },
          py::arg("start"), py::arg("goal"), py::kw_only(), py::arg("time_limit") = py::none(),
          py::arg("seed") = py::none(), py::arg("simplify") = py::none(),
          "PlanResult from start (7,) to goal (7,) [rad]. ValueError when the start or goal "
          "is outside the joint limits or in collision (the message says which), "
          "RuntimeError when no path is found within time_limit [s].");
}

}  // namespace harness_learning::bindings
