// PandaKinematics against a plain modified-DH reference (DESIGN.md "Robot facts") and its IK,
// interpolation and time-parametrisation contracts. The URDF is generated at build time
// (HARNESS_TEST_URDF) from urdf/panda.urdf.in and config/robot.yaml.
#include <gtest/gtest.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <fstream>
#include <random>
#include <sstream>
#include <stdexcept>
#include <string>
#include <vector>

#include "harness_learning/kinematics.hpp"

namespace {

using harness_learning::PandaKinematics;

std::string readUrdf() {
  std::ifstream in(HARNESS_TEST_URDF);
  if (!in) throw std::runtime_error("cannot read " HARNESS_TEST_URDF);
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

const PandaKinematics& kin() {
  static const PandaKinematics k(readUrdf());
  return k;
}

/// A `tool:` value [m or rad] of config/robot.yaml (flat "  key: value  # comment" lines).
double toolValue(const std::string& key) {
  std::ifstream in(HARNESS_SOURCE_DIR "/config/robot.yaml");
  std::string line;
  bool in_tool = false;
  while (std::getline(in, line)) {
    if (!line.empty() && line[0] != ' ' && line[0] != '#') in_tool = line.rfind("tool:", 0) == 0;
    const auto pos = line.find(key + ":");
    if (in_tool && pos != std::string::npos && line.find_first_not_of(' ') == pos) {
      return std::stod(line.substr(pos + key.size() + 1));
    }
  }
  throw std::runtime_error("tool." + key + " not found in config/robot.yaml");
}

Eigen::Matrix4d dh(double a, double d, double alpha, double theta) {
  // Craig: RotX(alpha) TransX(a) RotZ(theta) TransZ(d).
  Eigen::Affine3d t = Eigen::Affine3d::Identity();
  t.rotate(Eigen::AngleAxisd(alpha, Eigen::Vector3d::UnitX()));
  t.translate(Eigen::Vector3d(a, 0, 0));
  t.rotate(Eigen::AngleAxisd(theta, Eigen::Vector3d::UnitZ()));
  t.translate(Eigen::Vector3d(0, 0, d));
  return t.matrix();
}

Eigen::Matrix4d referenceTcp(const Eigen::VectorXd& q) {
  const double a[] = {0, 0, 0, 0.0825, -0.0825, 0, 0.088};
  const double d[] = {0.333, 0, 0.316, 0, 0.384, 0, 0};
  const double al[] = {0, -M_PI / 2, M_PI / 2, M_PI / 2, -M_PI / 2, M_PI / 2, M_PI / 2};
  Eigen::Matrix4d t = Eigen::Matrix4d::Identity();
  for (int i = 0; i < 7; ++i) t = t * dh(a[i], d[i], al[i], q[i]);
  t = t * dh(0, 0.107, 0, 0);                                                             // flange
  t = t * dh(0, toolValue("ft_sensor_thickness"), 0, toolValue("flange_to_sensor_yaw"));  // F/T
  return t * dh(0, toolValue("tcp_depth"), 0, 0);                                         // TCP
}

Eigen::VectorXd ready() {
  Eigen::VectorXd q(7);
  q << 0.0, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785;
  return q;
}

Eigen::VectorXd randomJoints(std::mt19937& rng) {
  std::uniform_real_distribution<double> u(0.0, 1.0);
  Eigen::VectorXd q(7);
  for (int j = 0; j < 7; ++j)
    q[j] = kin().lower()[j] + u(rng) * (kin().upper()[j] - kin().lower()[j]);
  return q;
}

TEST(PandaKinematics, JointNamesAndLimitsComeFromTheUrdf) {
  ASSERT_EQ(kin().dof(), 7);
  EXPECT_EQ(kin().jointNames().front(), "panda_joint1");
  EXPECT_EQ(kin().jointNames().back(), "panda_joint7");
  EXPECT_DOUBLE_EQ(kin().lower()[3], -3.0718);
  EXPECT_DOUBLE_EQ(kin().upper()[5], 3.7525);
  EXPECT_DOUBLE_EQ(kin().velocityLimits()[0], 2.175);
  EXPECT_DOUBLE_EQ(kin().velocityLimits()[6], 2.61);
}

TEST(PandaKinematics, ForwardOfZeroAndReadyMatchesTheDhTable) {
  for (const Eigen::VectorXd& q : {Eigen::VectorXd(Eigen::VectorXd::Zero(7)), ready()}) {
    EXPECT_LT((kin().forward(q) - referenceTcp(q)).cwiseAbs().maxCoeff(), 1e-9);
  }
  // Zero configuration: flange at x = 0.088, z = 0.333 + 0.316 + 0.384 - 0.107.
  const Eigen::Matrix4d flange = kin().forwardLink(Eigen::VectorXd::Zero(7), "panda_link8");
  EXPECT_NEAR(flange(0, 3), 0.088, 1e-12);
  EXPECT_NEAR(flange(1, 3), 0.0, 1e-12);
  EXPECT_NEAR(flange(2, 3), 0.333 + 0.316 + 0.384 - 0.107, 1e-12);
}

TEST(PandaKinematics, ForwardOfRandomJointsMatchesTheDhTable) {
  std::mt19937 rng(1);
  for (int i = 0; i < 200; ++i) {
    const Eigen::VectorXd q = randomJoints(rng);
    ASSERT_LT((kin().forward(q) - referenceTcp(q)).cwiseAbs().maxCoeff(), 1e-9);
  }
}

TEST(PandaKinematics, ForwardOfAnUnknownLinkOrWrongSizeNamesTheInput) {
  try {
    kin().forwardLink(ready(), "nose");
    FAIL() << "no exception";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("nose"), std::string::npos);
  }
  EXPECT_THROW(kin().forward(Eigen::VectorXd::Zero(6)), std::invalid_argument);
}

TEST(PandaKinematics, JacobianMatchesFiniteDifferences) {
  const Eigen::VectorXd q = ready();
  const Eigen::MatrixXd jac = kin().jacobian(q);
  const Eigen::Matrix4d t0 = kin().forward(q);
  for (int j = 0; j < 7; ++j) {
    Eigen::VectorXd dq = q;
    dq[j] += 1e-7;
    const Eigen::Matrix4d t1 = kin().forward(dq);
    const Eigen::Vector3d v = (t1.topRightCorner<3, 1>() - t0.topRightCorner<3, 1>()) / 1e-7;
    EXPECT_LT((v - jac.block<3, 1>(0, j)).norm(), 1e-5) << "joint " << j;
  }
}

TEST(PandaKinematics, InverseRoundTripsRandomReachablePosesFromTheRestPosture) {
  std::mt19937 rng(7);
  int solved = 0;
  const int n = 1000;
  for (int i = 0; i < n; ++i) {
    const Eigen::Matrix4d target = kin().forward(randomJoints(rng));
    try {
      // A generous time limit: this checks the solver, not how loaded the machine is.
      const Eigen::VectorXd q = kin().inverse(target, ready(), 1.0);
      ASSERT_TRUE((q.array() >= kin().lower().array()).all());
      ASSERT_TRUE((q.array() <= kin().upper().array()).all());
      const Eigen::Matrix4d reached = kin().forward(q);
      ASSERT_LT((reached.topRightCorner<3, 1>() - target.topRightCorner<3, 1>()).norm(), 1e-5);
      const Eigen::AngleAxisd err(Eigen::Matrix3d(reached.topLeftCorner<3, 3>().transpose() *
                                                  target.topLeftCorner<3, 3>()));
      ASSERT_LT(err.angle(), 1e-5);
      ++solved;
    } catch (const std::invalid_argument&) {
    }
  }
  EXPECT_GE(solved, static_cast<int>(std::ceil(0.995 * n)));
}

TEST(PandaKinematics, DefaultsAreTenMicrometresTenMicroradiansAndFiveMilliseconds) {
  const harness_learning::KinematicsOptions defaults;
  EXPECT_EQ(defaults.position_tolerance, 1e-5);
  EXPECT_EQ(defaults.orientation_tolerance, 1e-5);
  EXPECT_EQ(defaults.time_limit, 0.005);
  EXPECT_EQ(kin().options().time_limit, 0.005);
}

TEST(PandaKinematics, AFailingSolveStopsAtTheTimeLimit) {
  // So many restarts that, without the limit, an unreachable pose would take tens of seconds.
  harness_learning::KinematicsOptions options;
  options.restarts = 1000000;
  const PandaKinematics k(readUrdf(), "panda_link0", "tcp", options);
  Eigen::Matrix4d far = k.forward(ready());
  far(0, 3) = 1.5;
  for (const double limit : {0.0, 0.02}) {  // 0: the options' 5 ms
    const auto t0 = std::chrono::steady_clock::now();
    std::string message;
    try {
      k.inverse(far, ready(), limit);
    } catch (const std::invalid_argument& e) {
      message = e.what();
    }
    const double elapsed =
        std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    const std::string expected =
        limit > 0 ? "time limit of 20 ms ran out" : "time limit of 5 ms ran out";
    EXPECT_NE(message.find(expected), std::string::npos) << message;
    EXPECT_NE(message.find("of 1000000 restarts"), std::string::npos) << message;
    // Generous (a loaded machine may pause the thread); without the limit this takes > 10 s.
    EXPECT_LT(elapsed, (limit > 0 ? limit : 0.005) + 0.5) << message;
  }
}

TEST(PandaKinematics, NoRestartRepeatsADescentAlreadyMade) {
  Eigen::Matrix4d far = kin().forward(ready());
  far(0, 3) = 1.5;  // unreachable: every restart is used
  const auto distinct = [](const std::vector<Eigen::VectorXd>& starts) {
    for (size_t a = 0; a < starts.size(); ++a) {
      for (size_t b = a + 1; b < starts.size(); ++b) {
        if ((starts[a] - starts[b]).cwiseAbs().maxCoeff() < 1e-6) return false;
      }
    }
    return true;
  };
  Eigen::VectorXd q;
  std::vector<Eigen::VectorXd> starts;
  // The seed is the rest posture (the ready pose): the first restart is a random one.
  EXPECT_FALSE(kin().solve(Eigen::Isometry3d(far), ready(), 5, q, 1.0, &starts));
  ASSERT_EQ(starts.size(), 6u);
  EXPECT_TRUE(starts[0].isApprox(ready()));
  EXPECT_TRUE(distinct(starts));
  // Another seed: the rest posture is the first restart, then random ones.
  const Eigen::VectorXd other = (ready().array() + 0.3).matrix();
  EXPECT_FALSE(kin().solve(Eigen::Isometry3d(far), other, 5, q, 1.0, &starts));
  ASSERT_EQ(starts.size(), 6u);
  EXPECT_TRUE(starts[0].isApprox(other.cwiseMax(kin().lower()).cwiseMin(kin().upper())));
  EXPECT_TRUE(starts[1].isApprox(kin().options().rest_posture));
  EXPECT_TRUE(distinct(starts));
}

TEST(PandaKinematics, InverseOfAnUnreachablePoseNamesIt) {
  Eigen::Matrix4d far = kin().forward(ready());
  far(0, 3) = 1.5;
  try {
    kin().inverse(far, ready());
    FAIL() << "no exception";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("(1.500, "), std::string::npos) << e.what();
  }
}

TEST(PandaKinematics, CartesianPathIsContinuousAlongRandomPaths) {
  std::mt19937 rng(3);
  std::uniform_real_distribution<double> x(0.35, 0.6), y(-0.25, 0.25), z(0.05, 0.3);
  Eigen::VectorXd down(4);
  down << 1, 0, 0, 0;  // fingers pointing down
  for (int trial = 0; trial < 20; ++trial) {
    Eigen::MatrixXd wp(4, 3);
    for (int m = 0; m < 4; ++m) wp.row(m) << x(rng), y(rng), z(rng);
    const auto path = kin().cartesianPath(ready(), wp, down, 0.005, 0.1);
    ASSERT_EQ(path.joints.rows(), path.positions.rows());
    for (Eigen::Index k = 1; k < path.joints.rows(); ++k) {
      ASSERT_LE((path.positions.row(k) - path.positions.row(k - 1)).norm(), 0.005 + 1e-9);
      ASSERT_LE((path.joints.row(k) - path.joints.row(k - 1)).cwiseAbs().maxCoeff(), 0.1);
      const Eigen::Vector3d p =
          kin().forward(path.joints.row(k).transpose()).topRightCorner<3, 1>();
      ASSERT_LT((p - path.positions.row(k).transpose()).norm(), 1e-5);
    }
    for (int m = 0; m < 4; ++m) {
      const Eigen::Vector3d reached = path.positions.row(path.waypoint_indices[m]).transpose();
      EXPECT_LT((reached - wp.row(m).transpose()).norm(), 1e-12);
    }
  }
}

TEST(PandaKinematics, CartesianPathIsBoundedByRestartsNotByTheTimeLimit) {
  // A time limit no solve can meet: inverse() gives up, the path's point IK does not.
  harness_learning::KinematicsOptions options;
  options.time_limit = 1e-12;
  const PandaKinematics k(readUrdf(), "panda_link0", "tcp", options);
  Eigen::Matrix4d target = k.forward(ready());
  target(2, 3) -= 0.05;
  EXPECT_THROW(k.inverse(target, ready()), std::invalid_argument);
  Eigen::MatrixXd wp(2, 3);
  wp << 0.45, 0.1, 0.2, 0.5, -0.1, 0.1;
  Eigen::VectorXd down(4);
  down << 1, 0, 0, 0;
  EXPECT_GT(k.cartesianPath(ready(), wp, down).joints.rows(), 10);
}

TEST(PandaKinematics, CartesianPathNamesTheUnreachableWaypoint) {
  Eigen::MatrixXd wp(3, 3);
  wp << 0.45, 0.2, 0.03, 0.5, 0.1, 0.05, 1.4, -0.1, 0.05;
  Eigen::VectorXd down(4);
  down << 1, 0, 0, 0;
  try {
    kin().cartesianPath(ready(), wp, down);
    FAIL() << "no exception";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("waypoint 2 at (1.400, -0.100, 0.050) m is unreachable"),
              std::string::npos)
        << e.what();
  }
}

TEST(PandaKinematics, CartesianPathRefusesJointJumpsNamingTheSegment) {
  Eigen::MatrixXd wp(1, 3);
  wp << 0.45, 0.2, 0.03;
  Eigen::VectorXd down(4);
  down << 1, 0, 0, 0;
  try {
    kin().cartesianPath(ready(), wp, down, 0.005, 1e-4);
    FAIL() << "no exception";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("segment 0"), std::string::npos) << e.what();
  }
}

TEST(PandaKinematics, TimeParametrisationRespectsSpeedAndJointLimits) {
  Eigen::MatrixXd wp(2, 3);
  wp << 0.45, 0.2, 0.03, 0.55, -0.05, 0.02;
  Eigen::VectorXd down(4);
  down << 1, 0, 0, 0;
  const auto path = kin().cartesianPath(ready(), wp, down);
  for (double speed : {0.01, 0.05, 2.0}) {
    const Eigen::VectorXd t = kin().timeParametrize(path.joints, path.positions, speed);
    ASSERT_EQ(t[0], 0.0);
    bool some_bound_tight = false;
    for (Eigen::Index k = 1; k < t.size(); ++k) {
      const double dt = t[k] - t[k - 1];
      ASSERT_GT(dt, 0.0);
      const double v = (path.positions.row(k) - path.positions.row(k - 1)).norm() / dt;
      ASSERT_LE(v, speed * (1 + 1e-9));
      const Eigen::VectorXd qd =
          (path.joints.row(k) - path.joints.row(k - 1)).transpose().cwiseAbs() / dt;
      ASSERT_TRUE((qd.array() <= kin().velocityLimits().array() * (1 + 1e-9)).all());
      some_bound_tight = some_bound_tight || v > speed * (1 - 1e-9) ||
                         (qd.array() >= kin().velocityLimits().array() * (1 - 1e-9)).any();
    }
    EXPECT_TRUE(some_bound_tight);  // durations are the bound, not padded
  }
  EXPECT_THROW(kin().timeParametrize(path.joints, path.positions, 0.0), std::invalid_argument);
}

}  // namespace
