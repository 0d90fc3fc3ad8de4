// Straight-line Cartesian paths and their time-parametrisation (see kinematics.hpp), written on
// the public PandaKinematics API (forward, solve).
#include <cmath>
#include <cstdio>
#include <limits>
#include <stdexcept>
#include <string>
#include <vector>

#include "harness_learning/kinematics.hpp"

namespace harness_learning {

namespace {

// The IK of a path's points is bounded by the restarts, not by the wall-clock time limit of
// inverse(): a loaded machine must not fail a path that is reachable.
constexpr double kNoTimeLimit = std::numeric_limits<double>::infinity();

std::string position(const Eigen::Vector3d& p) {
  char buf[96];
  std::snprintf(buf, sizeof(buf), "(%.3f, %.3f, %.3f) m", p.x(), p.y(), p.z());
  return buf;
}

std::string segmentName(Eigen::Index m) {
  return m == 0 ? "segment 0 (start -> waypoint 0)"
                : "segment " + std::to_string(m) + " (waypoint " + std::to_string(m - 1) +
                      " -> waypoint " + std::to_string(m) + ")";
}

}  // namespace

CartesianPath PandaKinematics::cartesianPath(const Eigen::VectorXd& q_start,
                                             const Eigen::MatrixXd& positions,
                                             const Eigen::VectorXd& orientation_xyzw, double step,
                                             double max_joint_step) const {
  const KinematicsOptions& opt = options();
  if (step <= 0.0) step = opt.cartesian_step;
  if (max_joint_step <= 0.0) max_joint_step = opt.max_joint_step;
  if (!std::isfinite(step) || !std::isfinite(max_joint_step)) {
    throw std::invalid_argument("step and max_joint_step must be finite");
  }
  if (positions.cols() != 3 || positions.rows() < 1 || !positions.allFinite()) {
    throw std::invalid_argument("positions must be a finite (M, 3) array with M >= 1, got (" +
                                std::to_string(positions.rows()) + ", " +
                                std::to_string(positions.cols()) + ")");
  }
  if (orientation_xyzw.size() != 4 || !orientation_xyzw.allFinite() ||
      orientation_xyzw.norm() < 1e-9) {
    throw std::invalid_argument("orientation must be a non-zero quaternion (x, y, z, w)");
  }
  const Eigen::Index n = dof();
  if (q_start.size() != n || !q_start.allFinite()) {
    throw std::invalid_argument("q_start must hold " + std::to_string(n) + " finite angles");
  }
  constexpr double kLimitSlack = 1e-3;  // [rad] a measured start may sit just past a limit
  for (Eigen::Index j = 0; j < n; ++j) {
    if (q_start[j] < lower()[j] - kLimitSlack || q_start[j] > upper()[j] + kLimitSlack) {
      char buf[160];
      std::snprintf(buf, sizeof(buf), "q_start[%ld] (%s) = %.4f rad is outside [%.4f, %.4f]",
                    static_cast<long>(j), jointNames()[j].c_str(), q_start[j], lower()[j],
                    upper()[j]);
      throw std::invalid_argument(buf);
    }
  }
  const Eigen::Quaterniond q_path = Eigen::Quaterniond(orientation_xyzw[3], orientation_xyzw[0],
                                                       orientation_xyzw[1], orientation_xyzw[2])
                                        .normalized();
  Eigen::VectorXd q = q_start.cwiseMax(lower()).cwiseMin(upper());
  const Eigen::Isometry3d start(forward(q));
  const Eigen::Quaterniond q_from(start.linear());

  // Every waypoint must be reachable at the path orientation before any segment is resolved.
  Eigen::VectorXd q_check = q;
  for (Eigen::Index m = 0; m < positions.rows(); ++m) {
    Eigen::Isometry3d goal = Eigen::Isometry3d::Identity();
    goal.translation() = positions.row(m).transpose();
    goal.linear() = q_path.toRotationMatrix();
    Eigen::VectorXd q_goal;
    if (!solve(goal, q_check, opt.restarts, q_goal, kNoTimeLimit)) {
      throw std::invalid_argument("waypoint " + std::to_string(m) + " at " +
                                  position(goal.translation()) +
                                  " is unreachable: no IK solution within joint limits at the "
                                  "path orientation");
    }
    q_check = q_goal;
  }

  std::vector<Eigen::VectorXd> joints{q};
  std::vector<Eigen::Vector3d> points{start.translation()};
  Eigen::VectorXi waypoint_indices(positions.rows());
  Eigen::Vector3d p_prev = start.translation();
  for (Eigen::Index m = 0; m < positions.rows(); ++m) {
    const Eigen::Vector3d p_to = positions.row(m).transpose();
    const double dist = (p_to - p_prev).norm();
    const double angle = m == 0 ? q_from.angularDistance(q_path) : 0.0;
    const int steps = static_cast<int>(
        std::max(std::ceil(dist / step - 1e-9), std::ceil(angle / opt.angular_step - 1e-9)));
    for (int k = 1; k <= steps; ++k) {
      const double s = static_cast<double>(k) / steps;
      Eigen::Isometry3d target = Eigen::Isometry3d::Identity();
      target.translation() = p_prev + s * (p_to - p_prev);
      target.linear() = (m == 0 ? q_from.slerp(s, q_path) : q_path).toRotationMatrix();
      Eigen::VectorXd q_new;
      if (!solve(target, q, opt.restarts, q_new, kNoTimeLimit)) {
        throw std::invalid_argument(segmentName(m) + ": the point at " +
                                    position(target.translation()) +
                                    " is unreachable: no IK solution within joint limits");
      }
      Eigen::Index worst = 0;
      const double jump = (q_new - q).cwiseAbs().maxCoeff(&worst);
      if (jump > max_joint_step) {
        char buf[200];
        std::snprintf(buf, sizeof(buf),
                      ": joint %s jumps %.3f rad > max_joint_step %.3f rad between points %zu "
                      "and %zu near ",
                      jointNames()[worst].c_str(), jump, max_joint_step, joints.size() - 1,
                      joints.size());
        throw std::invalid_argument(segmentName(m) + buf + position(target.translation()));
      }
      q = q_new;
      joints.push_back(q);
      points.push_back(target.translation());
    }
    waypoint_indices[m] = static_cast<int>(joints.size()) - 1;
    p_prev = p_to;
  }
  CartesianPath path;
  path.joints.resize(static_cast<Eigen::Index>(joints.size()), n);
  path.positions.resize(static_cast<Eigen::Index>(points.size()), 3);
  for (std::size_t i = 0; i < joints.size(); ++i) {
    path.joints.row(static_cast<Eigen::Index>(i)) = joints[i].transpose();
    path.positions.row(static_cast<Eigen::Index>(i)) = points[i].transpose();
  }
  path.waypoint_indices = waypoint_indices;
  return path;
}

Eigen::VectorXd PandaKinematics::timeParametrize(const Eigen::MatrixXd& joints,
                                                 const Eigen::MatrixXd& positions,
                                                 double speed) const {
  if (!(speed > 0.0) || !std::isfinite(speed)) {
    throw std::invalid_argument("speed must be a finite value > 0 m/s, got " +
                                std::to_string(speed));
  }
  if (joints.cols() != dof() || joints.rows() < 1 || !joints.allFinite()) {
    throw std::invalid_argument("joints must be a finite (K, " + std::to_string(dof()) +
                                ") array with K >= 1, got (" + std::to_string(joints.rows()) +
                                ", " + std::to_string(joints.cols()) + ")");
  }
  if (positions.cols() != 3 || positions.rows() != joints.rows() || !positions.allFinite()) {
    throw std::invalid_argument(
        "positions must be a finite (K, 3) array with K = " + std::to_string(joints.rows()) +
        " rows like joints, got (" + std::to_string(positions.rows()) + ", " +
        std::to_string(positions.cols()) + ")");
  }
  const Eigen::RowVectorXd inv_vmax = velocityLimits().cwiseInverse().transpose();
  Eigen::VectorXd times = Eigen::VectorXd::Zero(joints.rows());
  for (Eigen::Index k = 1; k < joints.rows(); ++k) {
    const double t_cart = (positions.row(k) - positions.row(k - 1)).norm() / speed;
    const double t_joint =
        ((joints.row(k) - joints.row(k - 1)).cwiseAbs().cwiseProduct(inv_vmax)).maxCoeff();
    times[k] = times[k - 1] + std::max(t_cart, t_joint);
  }
  return times;
}

}  // namespace harness_learning
