// Transit planner: see planner.hpp. OMPL's RRTConnect with a motion validator that certifies
// each edge by conservative advancement, then step-bounded (deterministic) simplification.
#include "harness_learning/planner.hpp"

#include <ompl/base/MotionValidator.h>
#include <ompl/base/ProblemDefinition.h>
#include <ompl/base/SpaceInformation.h>
#include <ompl/base/spaces/RealVectorStateSpace.h>
#include <ompl/geometric/PathGeometric.h>
#include <ompl/geometric/PathSimplifier.h>
#include <ompl/geometric/planners/rrt/RRTConnect.h>
#include <ompl/util/Console.h>
#include <ompl/util/RandomNumbers.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <iostream>
#include <mutex>
#include <stdexcept>
#include <utility>

namespace harness_learning {

namespace ob = ompl::base;
namespace og = ompl::geometric;

namespace {

constexpr double kStartLimitSlack = 1e-3;  // [rad] a start this far outside a limit is clamped

std::string fmt(const char* format, double a = 0, double b = 0, double c = 0, double d = 0) {
  char buf[200];
  std::snprintf(buf, sizeof(buf), format, a, b, c, d);
  return buf;
}

/// Forwards OMPL's errors to stderr, drops its info and the "seed changed" notice (plan()
/// re-seeds on purpose before every search).
class OmplMessages : public ompl::msg::OutputHandler {
 public:
  void log(const std::string& text, ompl::msg::LogLevel level, const char* /*file*/,
           int /*line*/) override {
    if (level < ompl::msg::LOG_ERROR || text.find("seed") != std::string::npos) return;
    std::cerr << "OMPL: " << text << '\n';
  }
};

void installOmplMessages() {
  static OmplMessages handler;
  static std::once_flag once;
  std::call_once(once, [] { ompl::msg::useOutputHandler(&handler); });
}

Eigen::VectorXd toEigen(const ob::State* s, int n) {
  const auto* v = s->as<ob::RealVectorStateSpace::StateType>();
  Eigen::VectorXd q(n);
  for (int j = 0; j < n; ++j) q[j] = v->values[j];
  return q;
}

void fromEigen(const Eigen::VectorXd& q, ob::State* s) {
  auto* v = s->as<ob::RealVectorStateSpace::StateType>();
  for (Eigen::Index j = 0; j < q.size(); ++j) v->values[j] = q[j];
}

/// Certifies an OMPL edge with ArmCollisionModel::motionClear.
class CapsuleMotionValidator : public ob::MotionValidator {
 public:
  CapsuleMotionValidator(ob::SpaceInformation* si, const ArmCollisionModel& model,
                         const PlannerOptions& options)
      : ob::MotionValidator(si), model_(model), options_(options), n_(model.dof()) {}

  bool checkMotion(const ob::State* s1, const ob::State* s2) const override {
    const bool ok =
        model_.motionClear(toEigen(s1, n_), toEigen(s2, n_), options_.margin, options_.tolerance);
    ok ? ++valid_ : ++invalid_;
    return ok;
  }

  bool checkMotion(const ob::State* s1, const ob::State* s2,
                   std::pair<ob::State*, double>& last_valid) const override {
    double fraction = 0.0;
    const bool ok = model_.motionClear(toEigen(s1, n_), toEigen(s2, n_), options_.margin,
                                       options_.tolerance, &fraction);
    if (!ok) {
      if (last_valid.first != nullptr) {
        si_->getStateSpace()->interpolate(s1, s2, fraction, last_valid.first);
      }
      last_valid.second = fraction;
    }
    ok ? ++valid_ : ++invalid_;
    return ok;
  }

 private:
  const ArmCollisionModel& model_;
  const PlannerOptions& options_;
  int n_;
};

double pathLength(const Eigen::MatrixXd& path) {
  double length = 0.0;
  for (Eigen::Index k = 1; k < path.rows(); ++k) {
    length += (path.row(k) - path.row(k - 1)).norm();
  }
  return length;
}

void checkOptions(const PlannerOptions& o) {
  if (!(o.margin >= 0.0)) throw std::invalid_argument(fmt("margin must be >= 0, got %g", o.margin));
  if (!(o.tolerance > 0.0)) {
    throw std::invalid_argument(fmt("tolerance must be > 0 m, got %g", o.tolerance));
  }
  if (!(o.time_limit > 0.0)) {
    throw std::invalid_argument(fmt("time_limit must be > 0 s, got %g", o.time_limit));
  }
  if (!(o.range >= 0.0)) throw std::invalid_argument(fmt("range must be >= 0, got %g", o.range));
  if (o.shortcut_rounds < 0) throw std::invalid_argument("shortcut_rounds must be >= 0");
}

}  // namespace

MotionPlanner::MotionPlanner(std::shared_ptr<const ArmCollisionModel> model, PlannerOptions options)
    : model_(std::move(model)), options_(options) {
  if (!model_) throw std::invalid_argument("model must not be null");
  checkOptions(options_);
  installOmplMessages();
}

const ArmCollisionModel& MotionPlanner::model() const { return *model_; }
const PlannerOptions& MotionPlanner::options() const { return options_; }

std::string MotionPlanner::whyInvalid(const Eigen::VectorXd& q, const std::string& what) const {
  const auto& names = model_->jointNames();
  if (q.size() != model_->dof()) {
    return what + " has " + std::to_string(q.size()) + " joint values, expected " +
           std::to_string(model_->dof());
  }
  for (Eigen::Index j = 0; j < q.size(); ++j) {
    if (!std::isfinite(q[j])) return what + "[" + std::to_string(j) + "] is not finite";
    if (q[j] < model_->lower()[j] || q[j] > model_->upper()[j]) {
      return what + "[" + std::to_string(j) + "] (" + names[static_cast<size_t>(j)] + ") = " +
             fmt("%.4f rad is outside the joint limits [%.4f, %.4f] rad", q[j], model_->lower()[j],
                 model_->upper()[j]);
    }
  }
  const Proximity p = model_->nearest(q);
  if (p.distance < options_.margin + options_.tolerance) {
    return what + " is in collision: link '" + p.link + "' is " + fmt("%.4f m from '", p.distance) +
           p.object +
           fmt("' (needs >= margin %.4f + tolerance %.4f m)", options_.margin, options_.tolerance);
  }
  return {};
}

bool MotionPlanner::isValid(const Eigen::VectorXd& q) const { return whyInvalid(q, "q").empty(); }

bool MotionPlanner::motionValid(const Eigen::VectorXd& q0, const Eigen::VectorXd& q1) const {
  return model_->motionClear(q0, q1, options_.margin, options_.tolerance);
}

int MotionPlanner::firstInvalidSegment(const Eigen::MatrixXd& path) const {
  if (path.cols() != model_->dof()) {
    throw std::invalid_argument("path must have " + std::to_string(model_->dof()) +
                                " columns, got " + std::to_string(path.cols()));
  }
  if (path.rows() == 1) return isValid(path.row(0).transpose()) ? -1 : 0;
  for (Eigen::Index k = 0; k + 1 < path.rows(); ++k) {
    if (!isValid(path.row(k).transpose()) ||
        !motionValid(path.row(k).transpose(), path.row(k + 1).transpose())) {
      return static_cast<int>(k);
    }
  }
  return -1;
}

PlanResult MotionPlanner::plan(const Eigen::VectorXd& start, const Eigen::VectorXd& goal) const {
  return plan(start, goal, options_);
}

PlanResult MotionPlanner::plan(const Eigen::VectorXd& start_in, const Eigen::VectorXd& goal,
                               const PlannerOptions& options) const {
  checkOptions(options);
  static std::mutex global;  // OMPL's seed generator is process-wide
  const std::lock_guard<std::mutex> lock(global);
  const auto t0 = std::chrono::steady_clock::now();
  const auto elapsed = [&t0] {
    return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  };
  const int n = model_->dof();
  Eigen::VectorXd start = start_in;
  if (start.size() == n && start.allFinite()) {
    const Eigen::VectorXd lo = model_->lower().array() - kStartLimitSlack;
    const Eigen::VectorXd hi = model_->upper().array() + kStartLimitSlack;
    if ((start.array() >= lo.array()).all() && (start.array() <= hi.array()).all()) {
      start = start.cwiseMax(model_->lower()).cwiseMin(model_->upper());
    }
  }
  const MotionPlanner checker(model_, options);
  const Eigen::VectorXd& start_ref = start;
  for (const auto& [q, what] : {std::pair{&start_ref, "start"}, std::pair{&goal, "goal"}}) {
    const std::string why = checker.whyInvalid(*q, what);
    if (!why.empty()) throw std::invalid_argument(why);
  }

  PlanResult result;
  if (checker.motionValid(start, goal)) {
    result.path.resize(2, n);
    result.path.row(0) = start.transpose();
    result.path.row(1) = goal.transpose();
    result.direct = true;
    result.raw_vertices = 2;
    result.length = pathLength(result.path);
    result.planning_time = elapsed();
    return result;
  }

  ompl::RNG::setSeed(options.seed + 1u);  // OMPL rejects seed 0
  auto space = std::make_shared<ob::RealVectorStateSpace>(static_cast<unsigned int>(n));
  ob::RealVectorBounds bounds(static_cast<unsigned int>(n));
  for (int j = 0; j < n; ++j) {
    bounds.setLow(static_cast<unsigned int>(j), model_->lower()[j]);
    bounds.setHigh(static_cast<unsigned int>(j), model_->upper()[j]);
  }
  space->setBounds(bounds);
  auto si = std::make_shared<ob::SpaceInformation>(space);
  si->setStateValidityChecker(
      [&checker, n](const ob::State* s) { return checker.isValid(toEigen(s, n)); });
  si->setMotionValidator(
      std::make_shared<CapsuleMotionValidator>(si.get(), *model_, checker.options()));
  si->setup();
  ob::ScopedState<> s(space), g(space);
  fromEigen(start, s.get());
  fromEigen(goal, g.get());
  auto pdef = std::make_shared<ob::ProblemDefinition>(si);
  pdef->setStartAndGoalStates(s, g);
  auto rrt = std::make_shared<og::RRTConnect>(si);
  if (options.range > 0.0) rrt->setRange(options.range);
  rrt->setProblemDefinition(pdef);
  rrt->setup();
  const double remaining = std::max(options.time_limit - elapsed(), 1e-3);
  const ob::PlannerStatus status = rrt->solve(ob::timedPlannerTerminationCondition(remaining));
  if (status != ob::PlannerStatus::EXACT_SOLUTION) {
    throw std::runtime_error(
        fmt("no collision-free path found within the time limit of %g s", options.time_limit) +
        " (RRTConnect: " + status.asString() + ")");
  }
  og::PathGeometric path(*pdef->getSolutionPath()->as<og::PathGeometric>());
  result.raw_vertices = static_cast<int>(path.getStateCount());
  if (options.simplify) {
    og::PathSimplifier simplifier(si);
    for (int round = 0; round < options.shortcut_rounds; ++round) {
      bool changed = simplifier.reduceVertices(path);
      changed = simplifier.shortcutPath(path) || changed;
      if (!changed) break;
    }
  }
  result.path.resize(static_cast<Eigen::Index>(path.getStateCount()), n);
  for (std::size_t k = 0; k < path.getStateCount(); ++k) {
    result.path.row(static_cast<Eigen::Index>(k)) = toEigen(path.getState(k), n).transpose();
  }
  result.path.row(0) = start.transpose();
  result.path.row(result.path.rows() - 1) = goal.transpose();
  const int bad = checker.firstInvalidSegment(result.path);
  if (bad >= 0) {
    throw std::runtime_error("the planned path failed its final check at segment " +
                             std::to_string(bad));
  }
  result.length = pathLength(result.path);
  result.planning_time = elapsed();
  return result;
}

}  // namespace harness_learning
