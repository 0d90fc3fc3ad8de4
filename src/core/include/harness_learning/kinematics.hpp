// Panda kinematics on a KDL chain parsed from the URDF: forward kinematics of any link, inverse
// kinematics of the tip pose (damped least squares / Levenberg-Marquardt with joint-limit
// clamping, random restarts and a rest-posture null-space term), straight-line Cartesian paths
// and their time-parametrisation. Units: metres, radians, seconds. Poses are 4x4 homogeneous
// transforms of the link (or tip) frame in the base frame.
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <memory>
#include <string>
#include <vector>

namespace harness_learning {

/// Settings of the IK and of the Cartesian interpolation (config/robot.yaml `kinematics:`).
struct KinematicsOptions {
  Eigen::VectorXd rest_posture;         ///< [rad] (n,); empty: the Panda ready pose (or mid-range)
  int restarts = 20;                    ///< random restarts before a pose is declared unreachable
  double position_tolerance = 1e-5;     ///< [m] IK converged when |p error| is below this
  double orientation_tolerance = 1e-5;  ///< [rad] ... and the rotation error angle below this
  double time_limit = 0.005;            ///< [s] wall-clock budget of one IK solve (seed + restarts)
  double rest_posture_weight = 0.1;     ///< [-] null-space pull toward rest_posture (0 = none)
  double cartesian_step = 0.005;        ///< [m] spacing of interpolated points along a segment
  double angular_step = 0.05;           ///< [rad] largest orientation change between points
  double max_joint_step = 0.10;         ///< [rad] largest joint change between neighbouring points
  int max_iterations = 100;             ///< LM iterations per attempt (seed or restart)
  unsigned int seed = 0;                ///< seed of the restart RNG (re-seeded on every solve)
};

/// A Cartesian path resolved into joint space.
struct CartesianPath {
  Eigen::MatrixXd joints;            ///< [rad] (K, n), row 0 is q_start
  Eigen::MatrixXd positions;         ///< [m] (K, 3) TCP positions in the base frame
  Eigen::VectorXi waypoint_indices;  ///< (M,) row of `joints` at which waypoint m is reached
};

/// Kinematics of the chain base_link -> tip_link of a URDF (revolute joints with limits).
/// Const methods are thread-safe (no solver state is kept between calls).
class PandaKinematics {
 public:
  /// @throws std::invalid_argument when the URDF does not parse or the links are not a chain.
  explicit PandaKinematics(const std::string& urdf_xml,
                           const std::string& base_link = "panda_link0",
                           const std::string& tip_link = "tcp", KinematicsOptions options = {});
  ~PandaKinematics();
  PandaKinematics(PandaKinematics&&) noexcept;
  PandaKinematics& operator=(PandaKinematics&&) noexcept;

  int dof() const;
  const std::vector<std::string>& jointNames() const;
  const Eigen::VectorXd& lower() const;           ///< [rad]
  const Eigen::VectorXd& upper() const;           ///< [rad]
  const Eigen::VectorXd& velocityLimits() const;  ///< [rad/s]
  const KinematicsOptions& options() const;
  const std::string& baseLink() const;
  const std::string& tipLink() const;

  /// Tip pose in the base frame for joints q (n,) [rad].
  Eigen::Matrix4d forward(const Eigen::VectorXd& q) const;
  /// Pose of any link below the base (arm links, ft_sensor, fingers, tcp) in the base frame.
  Eigen::Matrix4d forwardLink(const Eigen::VectorXd& q, const std::string& link) const;
  /// Geometric Jacobian (6, n) of the tip: rows vx, vy, vz, wx, wy, wz in the base frame.
  Eigen::MatrixXd jacobian(const Eigen::VectorXd& q) const;

  /// Joints within limits that put the tip at `pose` (4x4), starting from `seed` (n,) [rad],
  /// then from the rest posture (unless it is the seed) and random joints, until a solution is
  /// found, the restarts are spent or `time_limit` [s] has passed (<= 0: the options' value).
  /// A failing solve returns within the time limit plus one LM iteration (a few microseconds).
  /// @throws std::invalid_argument naming the pose and the cause when no solution is found.
  Eigen::VectorXd inverse(const Eigen::MatrixXd& pose, const Eigen::VectorXd& seed,
                          double time_limit = 0.0) const;
  /// As inverse() but without throwing: returns false when no solution is found. Every
  /// descent starts from a different joint vector (none is repeated); `starts`, when given,
  /// receives those start vectors in order.
  bool solve(const Eigen::Isometry3d& target, const Eigen::VectorXd& seed, int restarts,
             Eigen::VectorXd& q, double time_limit = 0.0,
             std::vector<Eigen::VectorXd>* starts = nullptr) const;

  /// Straight segments FK(q_start) -> positions.row(0) -> ... at `step` [m] spacing; the
  /// orientation (quaternion x, y, z, w) is slerped from the start along the first segment and
  /// held after. step/max_joint_step <= 0 take the options' values. Its IK is bounded by the
  /// restarts only, not by the time limit (a loaded machine does not fail a reachable path).
  /// @throws std::invalid_argument naming the waypoint (unreachable) or segment (joint jump).
  CartesianPath cartesianPath(const Eigen::VectorXd& q_start, const Eigen::MatrixXd& positions,
                              const Eigen::VectorXd& orientation_xyzw, double step = 0.0,
                              double max_joint_step = 0.0) const;

  /// Times [s] from 0 for the K points: segment duration = max(|dp| / speed,
  /// max_j |dq_j| / vmax_j), so the TCP moves at <= speed [m/s] and no joint exceeds its limit.
  Eigen::VectorXd timeParametrize(const Eigen::MatrixXd& joints, const Eigen::MatrixXd& positions,
                                  double speed) const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace harness_learning
