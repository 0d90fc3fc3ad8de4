// Collision model (exact distances, conservative motion checks) and the transit planner:
// planning around a tall box, start/goal failures with their messages, reproducibility.
// The URDF is the build-time one of test_kinematics (HARNESS_TEST_URDF).
#include <gtest/gtest.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <fstream>
#include <memory>
#include <random>
#include <sstream>
#include <stdexcept>
#include <string>
#include <vector>

#include "harness_learning/collision.hpp"
#include "harness_learning/planner.hpp"

namespace {

using harness_learning::ArmCollisionModel;
using harness_learning::Box;
using harness_learning::MotionPlanner;
using harness_learning::PlannerOptions;
using harness_learning::PlanResult;

std::string readUrdf() {
  std::ifstream in(HARNESS_TEST_URDF);
  if (!in) throw std::runtime_error("cannot read " HARNESS_TEST_URDF);
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

Box box(const std::string& name, const Eigen::Vector3d& centre, const Eigen::Vector3d& half) {
  Box b;
  b.name = name;
  b.pose.translation() = centre;
  b.half_extents = half;
  return b;
}

Box table() { return box("table", {0.3, 0.0, -0.05}, {1.0, 1.0, 0.05}); }
/// 1.2 m tall post in front of the robot where the hand passes when joint 1 swings the ready
/// pose (TCP at x = 0.307 m) from +0.9 to -0.9 rad.
Box post() { return box("post", {0.33, 0.0, 0.6}, {0.03, 0.03, 0.6}); }

Eigen::VectorXd ready(double q1 = 0.0) {
  Eigen::VectorXd q(7);
  q << q1, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785;
  return q;
}

std::shared_ptr<const ArmCollisionModel> scene(std::vector<Box> boxes) {
  return std::make_shared<const ArmCollisionModel>(readUrdf(), std::move(boxes));
}

/// Smallest clearance [m] sampled every `step` [rad] (joint-space norm) along the path.
double denseClearance(const ArmCollisionModel& model, const Eigen::MatrixXd& path, double step) {
  double best = model.clearance(path.row(0).transpose());
  for (Eigen::Index k = 0; k + 1 < path.rows(); ++k) {
    const Eigen::VectorXd a = path.row(k).transpose(), b = path.row(k + 1).transpose();
    const int n = std::max(1, static_cast<int>(std::ceil((b - a).norm() / step)));
    for (int i = 1; i <= n; ++i) {
      best = std::min(best, model.clearance(a + (b - a) * (static_cast<double>(i) / n)));
    }
  }
  return best;
}

TEST(SegmentBoxDistance, MatchesHandValues) {
  const Box b = box("b", {0, 0, 0}, {1, 1, 1});
  EXPECT_NEAR(harness_learning::segmentBoxDistance({-3, 0, 2}, {3, 0, 2}, b), 1.0, 1e-12);
  EXPECT_NEAR(harness_learning::segmentBoxDistance({-3, 0, 0}, {3, 0, 0}, b), 0.0, 1e-12);
  EXPECT_NEAR(harness_learning::segmentBoxDistance({2, 2, 2}, {3, 3, 3}, b), std::sqrt(3.0), 1e-12);
  EXPECT_NEAR(harness_learning::segmentBoxDistance({3, 0, 0}, {0, 3, 0}, b), std::sqrt(0.5),
              1e-9);  // the line x + y = 3 passes the edge at x = y = 1 at 1/sqrt(2)
  Box turned = box("t", {0, 0, 0}, {1, 0.1, 0.1});
  turned.pose.linear() = Eigen::AngleAxisd(M_PI / 2, Eigen::Vector3d::UnitZ()).toRotationMatrix();
  EXPECT_NEAR(harness_learning::segmentBoxDistance({0.5, -2, 0}, {0.5, 2, 0}, turned), 0.4, 1e-9);
}

TEST(SegmentSegmentDistance, MatchesHandValues) {
  EXPECT_NEAR(
      harness_learning::segmentSegmentDistance({0, 0, 0}, {1, 0, 0}, {0.5, -1, 1}, {0.5, 1, 1}),
      1.0, 1e-12);
  EXPECT_NEAR(harness_learning::segmentSegmentDistance({0, 0, 0}, {1, 0, 0}, {2, 0, 0}, {3, 0, 0}),
              1.0, 1e-12);
  EXPECT_NEAR(harness_learning::segmentSegmentDistance({0, 0, 0}, {0, 0, 0}, {0, 1, 0}, {0, 1, 0}),
              1.0, 1e-12);
}

TEST(ArmCollisionModel, CapsulesCoverEveryLinkWithCollisionShapes) {
  const auto model = scene({table()});
  std::vector<std::string> links;
  for (const auto& c : model->capsules()) links.push_back(c.link);
  for (const char* l : {"panda_link0", "panda_link4", "panda_link7", "ft_sensor", "fingers"}) {
    EXPECT_NE(std::find(links.begin(), links.end(), l), links.end()) << l;
  }
  EXPECT_GT(model->clearance(ready()), 0.1);  // the ready pose is well above the table
}

TEST(ArmCollisionModel, CertifiedMotionsKeepTheMarginWhenSampledDensely) {
  const auto model = scene({table(), post()});
  std::mt19937 rng(3);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  const double margin = 0.01, tolerance = 0.002;
  int certified = 0;
  for (int trial = 0; trial < 300; ++trial) {
    Eigen::VectorXd q0(7), q1(7);
    for (int j = 0; j < 7; ++j) {
      const double lo = model->lower()[j], hi = model->upper()[j];
      q0[j] = lo + u(rng) * (hi - lo);
      q1[j] = q0[j] + (u(rng) - 0.5) * 0.6 * (hi - lo);
      q1[j] = std::clamp(q1[j], lo, hi);
    }
    if (!model->motionClear(q0, q1, margin, tolerance)) continue;
    ++certified;
    Eigen::MatrixXd path(2, 7);
    path.row(0) = q0.transpose();
    path.row(1) = q1.transpose();
    EXPECT_GE(denseClearance(*model, path, 0.001), margin) << "trial " << trial;
  }
  EXPECT_GT(certified, 20);
}

TEST(MotionPlanner, PlansAroundATallBoxAndTheDenseCheckFindsNoCollision) {
  const MotionPlanner planner(scene({table(), post()}));
  const Eigen::VectorXd start = ready(0.9), goal = ready(-0.9);
  ASSERT_TRUE(planner.isValid(start)) << planner.whyInvalid(start, "start");
  ASSERT_TRUE(planner.isValid(goal)) << planner.whyInvalid(goal, "goal");
  ASSERT_FALSE(planner.motionValid(start, goal));  // the post blocks the direct swing
  const PlanResult r = planner.plan(start, goal);
  EXPECT_FALSE(r.direct);
  ASSERT_GE(r.path.rows(), 3);
  EXPECT_TRUE(r.path.row(0).isApprox(start.transpose()));
  EXPECT_TRUE(r.path.row(r.path.rows() - 1).isApprox(goal.transpose()));
  EXPECT_EQ(planner.firstInvalidSegment(r.path), -1);
  EXPECT_GE(denseClearance(planner.model(), r.path, 0.002), planner.options().margin);
  for (Eigen::Index k = 0; k < r.path.rows(); ++k) {
    EXPECT_TRUE((r.path.row(k).transpose().array() >= planner.model().lower().array()).all());
    EXPECT_TRUE((r.path.row(k).transpose().array() <= planner.model().upper().array()).all());
  }
}

template <typename F>
std::string messageOf(F&& f, double* seconds) {
  const auto t0 = std::chrono::steady_clock::now();
  try {
    f();
  } catch (const std::invalid_argument& e) {
    *seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    return e.what();
  }
  return "no exception";
}

TEST(MotionPlanner, GoalInsideAnObstacleFailsFastNamingIt) {
  const MotionPlanner planner(scene({table(), post()}));
  Eigen::VectorXd goal = ready(0.0);  // TCP near x = 0.4 m: reaching into the post
  goal[1] = 0.35;
  goal[3] = -1.9;
  ASSERT_LT(planner.model().clearance(goal), planner.options().margin);
  double seconds = 1e9;
  const std::string msg = messageOf([&] { planner.plan(ready(0.9), goal); }, &seconds);
  EXPECT_NE(msg.find("goal is in collision"), std::string::npos) << msg;
  EXPECT_NE(msg.find("'post'"), std::string::npos) << msg;
  EXPECT_LT(seconds, planner.options().time_limit);
}

TEST(MotionPlanner, GoalOutsideTheJointLimitsFailsFastNamingTheJoint) {
  const MotionPlanner planner(scene({table()}));
  Eigen::VectorXd goal = ready();
  goal[3] = 0.2;  // panda_joint4 upper limit is -0.0698
  double seconds = 1e9;
  const std::string msg = messageOf([&] { planner.plan(ready(), goal); }, &seconds);
  EXPECT_NE(msg.find("goal[3] (panda_joint4) = 0.2000 rad is outside the joint limits"),
            std::string::npos)
      << msg;
  EXPECT_LT(seconds, planner.options().time_limit);
}

TEST(MotionPlanner, StartInCollisionFailsNamingTheStart) {
  const MotionPlanner planner(scene({table(), post()}));
  Eigen::VectorXd start = ready(0.0);
  start[1] = 0.35;
  start[3] = -1.9;
  double seconds = 1e9;
  const std::string msg = messageOf([&] { planner.plan(start, ready(0.9)); }, &seconds);
  EXPECT_NE(msg.find("start is in collision"), std::string::npos) << msg;
}

TEST(MotionPlanner, FixedSeedReproducesThePlan) {
  PlannerOptions o;
  o.seed = 42;
  const MotionPlanner planner(scene({table(), post()}), o);
  const PlanResult a = planner.plan(ready(0.9), ready(-0.9));
  const PlanResult b = planner.plan(ready(0.9), ready(-0.9));
  ASSERT_EQ(a.path.rows(), b.path.rows());
  EXPECT_EQ((a.path - b.path).cwiseAbs().maxCoeff(), 0.0);
}

TEST(MotionPlanner, FreeStraightMotionNeedsNoSearch) {
  const MotionPlanner planner(scene({table()}));
  const PlanResult r = planner.plan(ready(0.3), ready(-0.3));
  EXPECT_TRUE(r.direct);
  EXPECT_EQ(r.path.rows(), 2);
}

}  // namespace
