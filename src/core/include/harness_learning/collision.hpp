// Collision model of the arm for the transit planner: every link's URDF collision shapes as
// capsules placed with the forward kinematics of the KDL chain, against oriented boxes (table,
// connector blocks, clips). Distances are exact (segment-box, segment-segment); motions are
// checked by conservative advancement, so a motion accepted by motionClear() keeps at least
// the requested clearance at every instant, not only at sampled states.
// Units: metres, radians. Poses are in the chain's base frame (panda_link0).
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <memory>
#include <string>
#include <vector>

namespace harness_learning {

/// An oriented box: centre and axes `pose` in the base frame, half side lengths [m].
struct Box {
  std::string name;
  Eigen::Isometry3d pose = Eigen::Isometry3d::Identity();
  Eigen::Vector3d half_extents = Eigen::Vector3d::Zero();
};

/// A capsule: the segment a-b [m] swept by a sphere of `radius` [m], in the frame of `link`.
struct Capsule {
  std::string link;
  Eigen::Vector3d a = Eigen::Vector3d::Zero();
  Eigen::Vector3d b = Eigen::Vector3d::Zero();
  double radius = 0.0;
};

/// Distance [m] from the segment a-b to the box (0 when they intersect); a, b in the base frame.
double segmentBoxDistance(const Eigen::Vector3d& a, const Eigen::Vector3d& b, const Box& box);
/// Distance [m] between the segments p0-p1 and q0-q1.
double segmentSegmentDistance(const Eigen::Vector3d& p0, const Eigen::Vector3d& p1,
                              const Eigen::Vector3d& q0, const Eigen::Vector3d& q1);

/// The closest pair of a configuration: distance [m] (0 on contact) and the two names.
struct Proximity {
  double distance = 0.0;
  std::string link;    ///< arm link of the pair
  std::string object;  ///< box name, or the other link for a self-collision pair
};

/// The arm's capsules and the scene's boxes. Immutable after construction: thread-safe.
class ArmCollisionModel {
 public:
  /// Capsules from the URDF <collision> shapes of the links on (or fixed to) the chain
  /// base_link -> tip_link: a cylinder becomes the capsule of its axis and radius, a box the
  /// capsule along its longest side with the half-diagonal of the other two as radius, a sphere
  /// a point capsule (all enclose the shape). Links that no joint moves (the base) are checked
  /// against the moving links only. self_collision adds the pairs between the hand (link6 ..
  /// fingers) and the base links (link0 .. link2).
  /// @throws std::invalid_argument for a bad URDF, chain, mesh shape or box.
  ArmCollisionModel(const std::string& urdf_xml, std::vector<Box> boxes,
                    const std::string& base_link = "panda_link0",
                    const std::string& tip_link = "tcp", bool self_collision = true);
  ~ArmCollisionModel();
  ArmCollisionModel(ArmCollisionModel&&) noexcept;
  ArmCollisionModel& operator=(ArmCollisionModel&&) noexcept;

  int dof() const;
  const std::vector<std::string>& jointNames() const;
  const Eigen::VectorXd& lower() const;  ///< [rad]
  const Eigen::VectorXd& upper() const;  ///< [rad]
  const std::vector<Box>& boxes() const;
  /// The capsules, each in its link's frame.
  const std::vector<Capsule>& capsules() const;
  /// The capsules placed in the base frame for joints q.
  std::vector<Capsule> capsulesAt(const Eigen::VectorXd& q) const;
  /// Number of checked pairs (capsule-scene and self pairs).
  int pairCount() const;

  /// Smallest distance [m] over all pairs for joints q (n,) [rad].
  double clearance(const Eigen::VectorXd& q) const;
  /// The closest pair for joints q.
  Proximity nearest(const Eigen::VectorXd& q) const;
  /// Distance [m] of every pair, (pairCount(),).
  Eigen::VectorXd pairDistances(const Eigen::VectorXd& q) const;

  /// True when the straight joint-space motion q0 -> q1 keeps every pair at >= margin [m] at
  /// every instant: states are checked (each needs >= margin + tolerance) at steps sized so that
  /// no point of the arm can move farther than the checked state's excess clearance over margin
  /// (rotation bound sum_j |dq_j| R_j). `fraction` (optional) receives the part of the motion
  /// certified before the first failing state; `checks` the number of states computed.
  bool motionClear(const Eigen::VectorXd& q0, const Eigen::VectorXd& q1, double margin,
                   double tolerance, double* fraction = nullptr, int* checks = nullptr) const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace harness_learning
