// Collision-free transit planning in the Panda's joint space: OMPL RRTConnect within the joint
// limits, validity from ArmCollisionModel (capsules vs boxes, with a clearance margin), then
// shortcutting. Every motion is certified by conservative advancement (collision.hpp), so the
// returned path keeps the margin at every instant, not only at its vertices.
// Units: metres, radians, seconds.
#pragma once

#include <Eigen/Core>
#include <memory>
#include <string>

#include "harness_learning/collision.hpp"

namespace harness_learning {

/// Settings of the planner (config/robot.yaml `planner:`).
struct PlannerOptions {
  double margin = 0.005;     ///< [m] clearance kept between arm capsules and boxes at all times
  double tolerance = 0.002;  ///< [m] extra clearance every checked state needs (sets the step)
  double time_limit = 1.0;   ///< [s] wall-time limit of the search
  double range = 0.0;        ///< [rad] longest RRT edge (0: OMPL's default, 20 % of the extent)
  unsigned int seed = 0;     ///< seed of OMPL's random generator, set before each plan
  bool simplify = true;      ///< shortcut and drop redundant vertices after the search
  int shortcut_rounds = 3;   ///< rounds of vertex reduction + shortcutting
};

/// A planned path and how it was found.
struct PlanResult {
  Eigen::MatrixXd path;        ///< [rad] (K, n) vertices, row 0 = start, row K-1 = goal
  double planning_time = 0.0;  ///< [s] wall time of the whole plan() call
  int raw_vertices = 0;        ///< vertices found by the search before simplification
  bool direct = false;         ///< the straight start-goal motion was free (no search needed)
  double length = 0.0;         ///< [rad] joint-space length (sum of the segments' norms)
};

/// Plans between joint configurations. plan() holds a global lock while it runs, since OMPL's
/// seed is global; all other methods are const and thread-safe.
class MotionPlanner {
 public:
  explicit MotionPlanner(std::shared_ptr<const ArmCollisionModel> model,
                         PlannerOptions options = {});

  const ArmCollisionModel& model() const;
  const PlannerOptions& options() const;

  /// True when q is within the joint limits and every pair has >= margin + tolerance.
  bool isValid(const Eigen::VectorXd& q) const;
  /// Empty when q is a valid `what` ("start", "goal"), else why not: the joint outside its
  /// limits, or the closest link-object pair and its distance.
  std::string whyInvalid(const Eigen::VectorXd& q, const std::string& what) const;
  /// True when the straight motion q0 -> q1 keeps >= margin at every instant.
  bool motionValid(const Eigen::VectorXd& q0, const Eigen::VectorXd& q1) const;
  /// -1 when every segment of path (K, n) is certified, else the first failing segment.
  int firstInvalidSegment(const Eigen::MatrixXd& path) const;

  /// A collision-free path start -> goal within options().time_limit (or `options` given).
  /// The start may be outside its limits by <= 1e-3 rad (a joint state on a limit); it is
  /// clamped and row 0 of the path is the clamped start.
  /// @throws std::invalid_argument when the start or the goal is invalid (message says which,
  ///   the joint or the colliding link and object); std::runtime_error when no path is found
  ///   within the time limit.
  PlanResult plan(const Eigen::VectorXd& start, const Eigen::VectorXd& goal) const;
  PlanResult plan(const Eigen::VectorXd& start, const Eigen::VectorXd& goal,
                  const PlannerOptions& options) const;

 private:
  std::shared_ptr<const ArmCollisionModel> model_;
  PlannerOptions options_;
};

}  // namespace harness_learning
