// Python bindings of PandaKinematics (numpy in and out; std::invalid_argument -> ValueError).
#include <pybind11/eigen.h>
#include <pybind11/stl.h>

#include <optional>

#include "bindings.hpp"
#include "harness_learning/kinematics.hpp"

namespace py = pybind11;

namespace harness_learning::bindings {

void bindKinematics(py::module_& m) {
  py::class_<CartesianPath>(m, "CartesianPath",
                            "A Cartesian path resolved into joints (base frame, m and rad).")
      .def_readonly("joints", &CartesianPath::joints,
                    "(K, 7) joint positions [rad]; row 0 = q_start")
      .def_readonly("positions", &CartesianPath::positions, "(K, 3) TCP positions [m] in the base")
      .def_readonly("waypoint_indices", &CartesianPath::waypoint_indices,
                    "(M,) row at which waypoint m is reached")
      .def("__len__", [](const CartesianPath& p) { return p.joints.rows(); });

  py::class_<PandaKinematics>(m, "PandaKinematics", R"doc(
Kinematics of the chain base_link -> tip_link of a URDF (KDL chain, urdfdom + kdl_parser).
Poses are 4x4 transforms of the tip (or link) frame in the base frame [m]; joints [rad].
Keyword settings default to config/robot.yaml's `kinematics:` values (use
harness_learning.robot_description.panda_kinematics() to read them from the file).)doc")
      .def(py::init([](const std::string& urdf_xml, const std::string& base_link,
                       const std::string& tip_link, std::optional<Eigen::VectorXd> rest_posture,
                       int restarts, double position_tolerance, double orientation_tolerance,
                       double rest_posture_weight, double cartesian_step, double angular_step,
                       double max_joint_step, int max_iterations, unsigned int seed,
                       double time_limit) {
             KinematicsOptions o;
             if (rest_posture) o.rest_posture = *rest_posture;
             o.restarts = restarts;
             o.position_tolerance = position_tolerance;
             o.orientation_tolerance = orientation_tolerance;
             o.rest_posture_weight = rest_posture_weight;
             o.cartesian_step = cartesian_step;
             o.angular_step = angular_step;
             o.max_joint_step = max_joint_step;
             o.max_iterations = max_iterations;
             o.seed = seed;
             o.time_limit = time_limit;
             return PandaKinematics(urdf_xml, base_link, tip_link, o);
           }),
           py::arg("urdf_xml"), py::arg("base_link") = "panda_link0", py::arg("tip_link") = "tcp",
           py::kw_only(), py::arg("rest_posture") = py::none(), py::arg("restarts") = 20,
           py::arg("position_tolerance") = 1e-5, py::arg("orientation_tolerance") = 1e-5,
           py::arg("rest_posture_weight") = 0.1, py::arg("cartesian_step") = 0.005,
           py::arg("angular_step") = 0.05, py::arg("max_joint_step") = 0.10,
           py::arg("max_iterations") = 100, py::arg("seed") = 0, py::arg("time_limit") = 0.005,
           "rest_posture (7,) [rad] (default: the ready pose), restarts: random IK restarts, "
           "tolerances [m] and [rad], rest_posture_weight: null-space pull, cartesian_step [m], "
           "angular_step [rad], max_joint_step [rad], max_iterations per IK attempt, seed of the "
           "restart RNG, time_limit [s] of one IK solve (wall clock).")
      .def_property_readonly(
          "time_limit", [](const PandaKinematics& k) { return k.options().time_limit; },
          "default time limit [s] of one inverse() solve")
      .def_property_readonly("joint_names", &PandaKinematics::jointNames)
      .def_property_readonly("lower", &PandaKinematics::lower, "(7,) lower joint limits [rad]")
      .def_property_readonly("upper", &PandaKinematics::upper, "(7,) upper joint limits [rad]")
      .def_property_readonly("velocity_limits", &PandaKinematics::velocityLimits,
                             "(7,) joint velocity limits [rad/s]")
      .def_property_readonly("rest_posture",
                             [](const PandaKinematics& k) { return k.options().rest_posture; })
      .def_property_readonly("base_link", &PandaKinematics::baseLink)
      .def_property_readonly("tip_link", &PandaKinematics::tipLink)
      .def("forward", &PandaKinematics::forward, py::arg("q"),
           "(4, 4) tip pose in the base frame for joints q (7,) [rad].")
      .def("forward_link", &PandaKinematics::forwardLink, py::arg("q"), py::arg("link_name"),
           "(4, 4) pose of link_name (e.g. panda_link8, ft_sensor, fingers) in the base frame.")
      .def("jacobian", &PandaKinematics::jacobian, py::arg("q"),
           "(6, 7) tip Jacobian in the base frame: rows vx, vy, vz [m/s], wx, wy, wz [rad/s].")
      .def(
          "inverse",
          [](const PandaKinematics& k, const Eigen::MatrixXd& pose, const Eigen::VectorXd& seed,
             std::optional<double> time_limit) {
            if (time_limit && !(*time_limit > 0.0)) {
              throw py::value_error("time_limit must be > 0 s, got " + std::to_string(*time_limit));
            }
            py::gil_scoped_release release;
            return k.inverse(pose, seed, time_limit.value_or(0.0));
          },
          py::arg("T"), py::arg("seed"), py::arg("time_limit") = py::none(),
          "(7,) joints within limits putting the tip at T (4, 4, base frame), searched from "
          "seed (7,), then the rest posture (unless it is the seed) and random restarts, for at "
          "most time_limit [s] (default: the constructor's, 5 ms); ValueError naming the pose "
          "and the cause (restarts spent or time limit) when no solution is found.")
      .def(
          "cartesian_path",
          [](const PandaKinematics& k, const Eigen::VectorXd& q_start,
             const Eigen::MatrixXd& positions, const Eigen::VectorXd& orientation,
             std::optional<double> step, std::optional<double> max_joint_step) {
            return k.cartesianPath(q_start, positions, orientation, step.value_or(0.0),
                                   max_joint_step.value_or(0.0));
          },
          py::arg("q_start"), py::arg("positions"), py::arg("orientation"),
          py::arg("step") = py::none(), py::arg("max_joint_step") = py::none(),
          "Straight TCP segments FK(q_start) -> positions[0] -> ... (M, 3) [m] at step [m] "
          "spacing, orientation quaternion (x, y, z, w) slerped along the first segment. "
          "ValueError naming the waypoint (unreachable) or the segment (joint jump > "
          "max_joint_step [rad]).")
      .def("time_parametrize", &PandaKinematics::timeParametrize, py::arg("joints"),
           py::arg("positions"), py::arg("speed"),
           "(K,) times [s] from 0: TCP speed <= speed [m/s], joints within velocity limits.");
}

}  // namespace harness_learning::bindings
