// Panda kinematics: see kinematics.hpp. KDL supplies the chain (segments and joint axes); the
// forward pass, the Jacobian and the Levenberg-Marquardt IK are written here on Eigen so that
// no solver state is shared between calls.
// (About 400 lines on purpose: forward pass, Jacobian and IK share the chain data; the
// Cartesian path planning is in kinematics_path.cpp.)
#include "harness_learning/kinematics.hpp"

#include <urdf/model.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <kdl/chain.hpp>
#include <kdl/tree.hpp>
#include <kdl_parser/kdl_parser.hpp>
#include <map>
#include <random>
#include <stdexcept>

namespace harness_learning {

namespace {

using Vector6d = Eigen::Matrix<double, 6, 1>;
using Clock = std::chrono::steady_clock;

std::string fmt(const char* format, double a = 0, double b = 0, double c = 0) {
  char buf[160];
  std::snprintf(buf, sizeof(buf), format, a, b, c);
  return buf;
}

std::string position(const Eigen::Vector3d& p) {
  return fmt("(%.3f, %.3f, %.3f) m", p.x(), p.y(), p.z());
}

Eigen::Isometry3d toEigen(const KDL::Frame& f) {
  Eigen::Isometry3d t = Eigen::Isometry3d::Identity();
  for (int r = 0; r < 3; ++r) {
    for (int c = 0; c < 3; ++c) t.linear()(r, c) = f.M(r, c);
    t.translation()(r) = f.p(r);
  }
  return t;
}

/// The 6-D error target - current: position [m] and rotation vector [rad], base frame.
Vector6d poseError(const Eigen::Isometry3d& target, const Eigen::Isometry3d& current) {
  Vector6d e;
  e.head<3>() = target.translation() - current.translation();
  const Eigen::AngleAxisd aa(target.linear() * current.linear().transpose());
  e.tail<3>() = aa.angle() * aa.axis();
  return e;
}

/// The seconds of a time limit argument: <= 0 takes the options' value.
double effectiveLimit(double time_limit, const KinematicsOptions& options) {
  if (std::isnan(time_limit)) throw std::invalid_argument("time_limit is NaN");
  return time_limit > 0.0 ? time_limit : options.time_limit;
}

Clock::time_point deadlineAfter(double seconds) {
  const Clock::time_point now = Clock::now();
  const auto budget = std::chrono::duration<double>(seconds);
  if (budget >= Clock::time_point::max() - now) return Clock::time_point::max();
  return now + std::chrono::duration_cast<Clock::duration>(budget);
}

/// How a search for an IK solution ended.
struct SolveOutcome {
  bool solved = false;
  bool timed_out = false;  ///< the time limit ended it before the restarts were spent
  int restarts_tried = 0;  ///< descents after the one from the seed
};

/// A chain from the base to one link and, per segment, the index of its joint in q (-1: fixed).
struct LinkChain {
  KDL::Chain chain;
  std::vector<int> joint_index;
};

}  // namespace

struct PandaKinematics::Impl {
  std::string base, tip;
  KinematicsOptions options;
  std::vector<std::string> names;
  Eigen::VectorXd lower, upper, vmax;
  LinkChain tip_chain;
  std::map<std::string, LinkChain> links;

  void checkJoints(const Eigen::VectorXd& q, const char* what) const {
    if (q.size() != static_cast<Eigen::Index>(names.size())) {
      throw std::invalid_argument(std::string(what) + " has " + std::to_string(q.size()) +
                                  " values, expected " + std::to_string(names.size()) + " (" +
                                  names.front() + " .. " + names.back() + ")");
    }
    for (Eigen::Index j = 0; j < q.size(); ++j) {
      if (!std::isfinite(q[j])) {
        throw std::invalid_argument(std::string(what) + "[" + std::to_string(j) + "] (" + names[j] +
                                    ") is not finite");
      }
    }
  }

  /// Pose of the chain's last frame; with J, also the tip Jacobian (6, n) in the base frame.
  Eigen::Isometry3d pose(const LinkChain& lc, const Eigen::VectorXd& q,
                         Eigen::MatrixXd* jac = nullptr) const {
    KDL::Frame f = KDL::Frame::Identity();
    Eigen::Matrix<double, 3, Eigen::Dynamic> axes(3, q.size()), origins(3, q.size());
    for (unsigned int s = 0; s < lc.chain.getNrOfSegments(); ++s) {
      const KDL::Segment& seg = lc.chain.getSegment(s);
      const int j = lc.joint_index[s];
      if (jac != nullptr && j >= 0) {
        const KDL::Vector axis = f.M * seg.getJoint().JointAxis();
        const KDL::Vector origin = f * seg.getJoint().JointOrigin();
        axes.col(j) << axis.x(), axis.y(), axis.z();
        origins.col(j) << origin.x(), origin.y(), origin.z();
      }
      f = f * seg.pose(j >= 0 ? q[j] : 0.0);
    }
    const Eigen::Isometry3d t = toEigen(f);
    if (jac != nullptr) {
      jac->setZero(6, q.size());
      for (Eigen::Index j = 0; j < q.size(); ++j) {
        const Eigen::Vector3d z = axes.col(j);
        jac->block<3, 1>(0, j) = z.cross(t.translation() - origins.col(j));
        jac->block<3, 1>(3, j) = z;
      }
    }
    return t;
  }

  bool converged(const Vector6d& e) const {
    return e.head<3>().norm() < options.position_tolerance &&
           e.tail<3>().norm() < options.orientation_tolerance;
  }

  /// One Levenberg-Marquardt descent from q (in place), clamped to the limits; it gives up at
  /// the first iteration that starts after `deadline`.
  bool descend(const Eigen::Isometry3d& target, Eigen::VectorXd& q,
               Clock::time_point deadline) const {
    constexpr double kMaxStep = 0.5;       // [rad] largest joint change per iteration
    constexpr double kMaxNullStep = 0.01;  // [rad] largest rest-posture pull per iteration
    const Eigen::Index n = q.size();
    Eigen::MatrixXd jac;
    Vector6d e = poseError(target, pose(tip_chain, q, &jac));
    double cost = e.squaredNorm();
    double mu = 1e-3;
    for (int it = 0; it < options.max_iterations; ++it) {
      if (converged(e)) return true;
      if (Clock::now() > deadline) return false;
      // Active set: a joint resting on a limit and pushed past it leaves the Jacobian, so the
      // step moves the free joints along the boundary instead of being clamped away.
      Eigen::MatrixXd jac_free = jac;
      Eigen::LDLT<Eigen::Matrix<double, 6, 6>> ldlt;
      Eigen::VectorXd dq;
      for (int pass = 0; pass < 3; ++pass) {
        ldlt.compute(jac_free * jac_free.transpose() +
                     mu * Eigen::Matrix<double, 6, 6>::Identity());
        dq = jac_free.transpose() * ldlt.solve(e);
        bool changed = false;
        for (Eigen::Index j = 0; j < n; ++j) {
          const bool blocked =
              (q[j] <= lower[j] && dq[j] < 0.0) || (q[j] >= upper[j] && dq[j] > 0.0);
          if (blocked && !jac_free.col(j).isZero()) {
            jac_free.col(j).setZero();
            changed = true;
          }
        }
        if (!changed) break;
      }
      const double big = dq.cwiseAbs().maxCoeff();
      if (big > kMaxStep) dq *= kMaxStep / big;
      Eigen::VectorXd null_step = Eigen::VectorXd::Zero(n);
      if (options.rest_posture_weight > 0.0) {
        const Eigen::VectorXd pull = options.rest_posture_weight * (options.rest_posture - q);
        null_step = pull - jac_free.transpose() * ldlt.solve(jac_free * pull);
        const double nbig = null_step.cwiseAbs().maxCoeff();
        if (nbig > kMaxNullStep) null_step *= kMaxNullStep / nbig;
      }
      bool accepted = false;
      for (int with_null = 1; with_null >= 0 && !accepted; --with_null) {
        if (with_null == 1 && options.rest_posture_weight <= 0.0) continue;
        Eigen::VectorXd q_new = q + dq + (with_null == 1 ? null_step : Eigen::VectorXd::Zero(n));
        q_new = q_new.cwiseMax(lower).cwiseMin(upper);
        Eigen::MatrixXd jac_new;
        const Vector6d e_new = poseError(target, pose(tip_chain, q_new, &jac_new));
        if (e_new.squaredNorm() < cost) {
          q = q_new;
          e = e_new;
          jac = jac_new;
          cost = e.squaredNorm();
          accepted = true;
        }
      }
      if (accepted) {
        mu = std::max(mu * 0.3, 1e-9);
      } else {
        mu *= 8.0;
        if (mu > 1e3) break;  // stuck: a local minimum or a joint limit
      }
    }
    return converged(e);
  }

  /// Descents from the seed (clamped to the limits), the rest posture unless it is that seed,
  /// then random joints (RNG re-seeded per call), until one converges, `restarts` restarts are
  /// spent or `time_limit` [s] has passed. No descent starts where an earlier one did.
  SolveOutcome search(const Eigen::Isometry3d& target, const Eigen::VectorXd& seed, int restarts,
                      double time_limit, Eigen::VectorXd& q,
                      std::vector<Eigen::VectorXd>* starts = nullptr) const {
    const Clock::time_point deadline = deadlineAfter(time_limit);
    SolveOutcome outcome;
    q = seed.cwiseMax(lower).cwiseMin(upper);
    const Eigen::VectorXd start = q;
    if (starts != nullptr) starts->assign(1, q);
    outcome.solved = descend(target, q, deadline);
    std::mt19937 rng(options.seed);
    std::uniform_real_distribution<double> unit(0.0, 1.0);
    // A start within 1e-9 rad of an earlier one would repeat its descent.
    bool rest_tried = (start - options.rest_posture).cwiseAbs().maxCoeff() < 1e-9;
    while (!outcome.solved && outcome.restarts_tried < restarts) {
      if (Clock::now() > deadline) {
        outcome.timed_out = true;
        break;
      }
      if (!rest_tried) {
        q = options.rest_posture;
        rest_tried = true;
      } else {
        for (Eigen::Index j = 0; j < q.size(); ++j)
          q[j] = lower[j] + unit(rng) * (upper[j] - lower[j]);
      }
      ++outcome.restarts_tried;
      if (starts != nullptr) starts->push_back(q);
      outcome.solved = descend(target, q, deadline);
    }
    if (!outcome.solved && Clock::now() > deadline) outcome.timed_out = true;
    return outcome;
  }
};

PandaKinematics::PandaKinematics(const std::string& urdf_xml, const std::string& base_link,
                                 const std::string& tip_link, KinematicsOptions options)
    : impl_(std::make_unique<Impl>()) {
  Impl& m = *impl_;
  m.base = base_link;
  m.tip = tip_link;
  urdf::Model model;
  if (!model.initString(urdf_xml)) {
    throw std::invalid_argument("urdf_xml does not parse as a URDF robot");
  }
  KDL::Tree tree;
  if (!kdl_parser::treeFromUrdfModel(model, tree)) {
    throw std::invalid_argument("urdf_xml: kdl_parser could not build a KDL tree");
  }
  for (const std::string* l : {&base_link, &tip_link}) {
    if (!model.getLink(*l)) throw std::invalid_argument("link '" + *l + "' is not in the URDF");
  }
  KDL::Chain chain;
  if (!tree.getChain(base_link, tip_link, chain)) {
    throw std::invalid_argument("no chain from base_link '" + base_link + "' to tip_link '" +
                                tip_link + "'");
  }
  m.tip_chain.chain = chain;
  std::vector<double> lo, hi, vel;
  for (unsigned int s = 0; s < chain.getNrOfSegments(); ++s) {
    const KDL::Joint& kj = chain.getSegment(s).getJoint();
    if (kj.getType() == KDL::Joint::None) {
      m.tip_chain.joint_index.push_back(-1);
      continue;
    }
    const auto uj = model.getJoint(kj.getName());
    if (!uj || uj->type != urdf::Joint::REVOLUTE || !uj->limits) {
      throw std::invalid_argument("joint '" + kj.getName() +
                                  "' must be revolute with <limit> (continuous and prismatic "
                                  "joints are not supported)");
    }
    if (!(uj->limits->lower < uj->limits->upper) || !(uj->limits->velocity > 0.0)) {
      throw std::invalid_argument("joint '" + kj.getName() +
                                  "' needs lower < upper and velocity > 0 in its <limit>");
    }
    m.tip_chain.joint_index.push_back(static_cast<int>(m.names.size()));
    m.names.push_back(kj.getName());
    lo.push_back(uj->limits->lower);
    hi.push_back(uj->limits->upper);
    vel.push_back(uj->limits->velocity);
  }
  if (m.names.empty()) throw std::invalid_argument("the chain has no movable joint");
  const auto n = static_cast<Eigen::Index>(m.names.size());
  m.lower = Eigen::Map<const Eigen::VectorXd>(lo.data(), n);
  m.upper = Eigen::Map<const Eigen::VectorXd>(hi.data(), n);
  m.vmax = Eigen::Map<const Eigen::VectorXd>(vel.data(), n);

  // Every link below the base whose movable joints all belong to the tip chain.
  for (const auto& [name, link] : model.links_) {
    auto up = link;
    while (up && up->name != base_link) up = up->getParent();
    LinkChain lc;
    if (!up || !tree.getChain(base_link, name, lc.chain)) continue;
    bool ok = true;
    for (unsigned int s = 0; s < lc.chain.getNrOfSegments() && ok; ++s) {
      const KDL::Joint& kj = lc.chain.getSegment(s).getJoint();
      if (kj.getType() == KDL::Joint::None) {
        lc.joint_index.push_back(-1);
        continue;
      }
      const auto it = std::find(m.names.begin(), m.names.end(), kj.getName());
      ok = it != m.names.end();
      lc.joint_index.push_back(static_cast<int>(it - m.names.begin()));
    }
    if (ok) m.links.emplace(name, std::move(lc));
  }

  if (options.rest_posture.size() == 0) {
    options.rest_posture = 0.5 * (m.lower + m.upper);
    if (n == 7) options.rest_posture << 0.0, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785;
  }
  m.checkJoints(options.rest_posture, "rest_posture");
  options.rest_posture = options.rest_posture.cwiseMax(m.lower).cwiseMin(m.upper);
  if (options.restarts < 0) throw std::invalid_argument("restarts must be >= 0");
  if (options.max_iterations < 1) throw std::invalid_argument("max_iterations must be >= 1");
  if (options.rest_posture_weight < 0) throw std::invalid_argument("rest_posture_weight < 0");
  for (const auto& [v, what] : {std::pair{options.position_tolerance, "position_tolerance"},
                                {options.time_limit, "time_limit"},
                                {options.orientation_tolerance, "orientation_tolerance"},
                                {options.cartesian_step, "cartesian_step"},
                                {options.angular_step, "angular_step"},
                                {options.max_joint_step, "max_joint_step"}}) {
    if (!(v > 0.0)) throw std::invalid_argument(std::string(what) + fmt(" must be > 0, got %g", v));
  }
  m.options = options;
}

PandaKinematics::~PandaKinematics() = default;
PandaKinematics::PandaKinematics(PandaKinematics&&) noexcept = default;
PandaKinematics& PandaKinematics::operator=(PandaKinematics&&) noexcept = default;

int PandaKinematics::dof() const { return static_cast<int>(impl_->names.size()); }
const std::vector<std::string>& PandaKinematics::jointNames() const { return impl_->names; }
const Eigen::VectorXd& PandaKinematics::lower() const { return impl_->lower; }
const Eigen::VectorXd& PandaKinematics::upper() const { return impl_->upper; }
const Eigen::VectorXd& PandaKinematics::velocityLimits() const { return impl_->vmax; }
const KinematicsOptions& PandaKinematics::options() const { return impl_->options; }
const std::string& PandaKinematics::baseLink() const { return impl_->base; }
const std::string& PandaKinematics::tipLink() const { return impl_->tip; }

Eigen::Matrix4d PandaKinematics::forward(const Eigen::VectorXd& q) const {
  impl_->checkJoints(q, "q");
  return impl_->pose(impl_->tip_chain, q).matrix();
}

Eigen::Matrix4d PandaKinematics::forwardLink(const Eigen::VectorXd& q,
                                             const std::string& link) const {
  impl_->checkJoints(q, "q");
  const auto it = impl_->links.find(link);
  if (it == impl_->links.end()) {
    throw std::invalid_argument("link '" + link + "' is not below '" + impl_->base +
                                "' on the chain to '" + impl_->tip + "'");
  }
  return impl_->pose(it->second, q).matrix();
}

Eigen::MatrixXd PandaKinematics::jacobian(const Eigen::VectorXd& q) const {
  impl_->checkJoints(q, "q");
  Eigen::MatrixXd jac;
  impl_->pose(impl_->tip_chain, q, &jac);
  return jac;
}

bool PandaKinematics::solve(const Eigen::Isometry3d& target, const Eigen::VectorXd& seed,
                            int restarts, Eigen::VectorXd& q, double time_limit,
                            std::vector<Eigen::VectorXd>* starts) const {
  const Impl& m = *impl_;
  m.checkJoints(seed, "seed");
  return m.search(target, seed, restarts, effectiveLimit(time_limit, m.options), q, starts).solved;
}

Eigen::VectorXd PandaKinematics::inverse(const Eigen::MatrixXd& pose, const Eigen::VectorXd& seed,
                                         double time_limit) const {
  const Impl& m = *impl_;
  if (pose.rows() != 4 || pose.cols() != 4 || !pose.allFinite()) {
    throw std::invalid_argument("pose must be a finite 4x4 homogeneous transform, got " +
                                std::to_string(pose.rows()) + "x" + std::to_string(pose.cols()));
  }
  const Eigen::Matrix3d r = pose.topLeftCorner<3, 3>();
  const double ortho = (r.transpose() * r - Eigen::Matrix3d::Identity()).cwiseAbs().maxCoeff();
  if (ortho > 1e-6 || r.determinant() < 0.0) {
    throw std::invalid_argument(
        fmt("pose rotation is not a rotation matrix (|R^T R - I| = %.2e)", ortho));
  }
  const double limit = effectiveLimit(time_limit, m.options);
  m.checkJoints(seed, "seed");
  Eigen::Isometry3d target = Eigen::Isometry3d::Identity();
  target.linear() = r;
  target.translation() = pose.topRightCorner<3, 1>();
  Eigen::VectorXd q;
  const SolveOutcome outcome = m.search(target, seed, m.options.restarts, limit, q);
  if (!outcome.solved) {
    const std::string restarts = std::to_string(m.options.restarts) + " restarts";
    const std::string cause = outcome.timed_out
                                  ? fmt(": the time limit of %g ms ran out after ", limit * 1e3) +
                                        std::to_string(outcome.restarts_tried) + " of " + restarts
                                  : " after " + restarts;
    throw std::invalid_argument("pose at " + position(target.translation()) +
                                " is unreachable: no IK solution within joint limits" + cause);
  }
  return q;
}

}  // namespace harness_learning
