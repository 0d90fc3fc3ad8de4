#include "harness_learning/force.hpp"

#include <algorithm>
#include <cmath>
#include <sstream>
#include <stdexcept>

namespace harness_learning {
namespace {

[[noreturn]] void fail(const std::string& message) { throw std::invalid_argument(message); }

std::string str(double value) {
  std::ostringstream s;
  s << value;
  return s.str();
}

void checkDsc(double d_sc) {
  if (!(d_sc > 0.0) || !std::isfinite(d_sc)) {
    fail("d_sc must be a finite distance > 0 m, got " + str(d_sc));
  }
}

void checkRows(Eigen::Index expected, Eigen::Index got, const char* what) {
  if (expected != got) {
    fail(std::string(what) + " has " + std::to_string(got) + " rows, expected " +
         std::to_string(expected));
  }
}

// Index of the first non-finite value of `values`, which is known to hold one.
[[noreturn]] void failNonFinite(const Eigen::Ref<const Eigen::VectorXd>& values, const char* what) {
  Eigen::Index i = 0;
  while (i < values.size() && std::isfinite(values[i])) ++i;
  const double v = i < values.size() ? values[i] : std::nan("");
  fail(std::string(what) + "[" + std::to_string(i) + "] is not finite: " + str(v));
}

// Sum of f[0..n) with four independent accumulators, so the adds pipeline (and vectorise)
// instead of waiting on one another; the rounding is no worse than a plain loop's.
double sum(const double* f, Eigen::Index n) {
  double a0 = 0.0, a1 = 0.0, a2 = 0.0, a3 = 0.0;
  Eigen::Index i = 0;
  for (; i + 4 <= n; i += 4) {
    a0 += f[i];
    a1 += f[i + 1];
    a2 += f[i + 2];
    a3 += f[i + 3];
  }
  for (; i < n; ++i) a0 += f[i];
  return (a0 + a1) + (a2 + a3);
}

void checkNotEmpty(const Eigen::Ref<const Eigen::VectorXd>& forces) {
  if (forces.size() == 0) fail("forces is empty (N_s = 0): there is nothing to score");
}

}  // namespace

ScoreKind parseScoreKind(const std::string& kind) {
  if (kind == "squared") return ScoreKind::kSquared;
  if (kind == "variance") return ScoreKind::kVariance;
  if (kind == "peak_mean_variance") return ScoreKind::kPeakMeanVariance;
  fail("kind must be 'squared', 'variance' or 'peak_mean_variance', got '" + kind + "'");
}

std::string scoreKindName(ScoreKind kind) {
  switch (kind) {
    case ScoreKind::kSquared:
      return "squared";
    case ScoreKind::kVariance:
      return "variance";
    case ScoreKind::kPeakMeanVariance:
      return "peak_mean_variance";
  }
  fail("unknown ScoreKind " + std::to_string(static_cast<int>(kind)));
}

Eigen::Vector3d contactForceVector(const Eigen::Ref<const Wrench>& wrench, double d_sc) {
  checkDsc(d_sc);
  return {wrench[4] / d_sc, -wrench[3] / d_sc, wrench[2]};
}

double contactForce(const Eigen::Ref<const Wrench>& wrench, double d_sc) {
  return contactForceVector(wrench, d_sc).norm();
}

void contactForceVectors(const Eigen::Ref<const WrenchArray>& wrenches, double d_sc,
                         Eigen::Ref<ForceVectorArray> out) {
  checkDsc(d_sc);
  checkRows(wrenches.rows(), out.rows(), "out");
  const double inv = 1.0 / d_sc;
  out.col(0) = wrenches.col(4) * inv;
  out.col(1) = wrenches.col(3) * -inv;
  out.col(2) = wrenches.col(2);
}

ForceVectorArray contactForceVectors(const Eigen::Ref<const WrenchArray>& wrenches, double d_sc) {
  ForceVectorArray out(wrenches.rows(), 3);
  contactForceVectors(wrenches, d_sc, out);
  return out;
}

void contactForces(const Eigen::Ref<const WrenchArray>& wrenches, double d_sc,
                   Eigen::Ref<Eigen::VectorXd> out) {
  checkDsc(d_sc);
  checkRows(wrenches.rows(), out.size(), "out");
  const double inv = 1.0 / d_sc;
  for (Eigen::Index i = 0; i < wrenches.rows(); ++i) {
    const double fx = wrenches(i, 4) * inv;
    const double fy = wrenches(i, 3) * inv;
    const double fz = wrenches(i, 2);
    out[i] = std::sqrt(fx * fx + fy * fy + fz * fz);
  }
}

Eigen::VectorXd contactForces(const Eigen::Ref<const WrenchArray>& wrenches, double d_sc) {
  Eigen::VectorXd out(wrenches.rows());
  contactForces(wrenches, d_sc, out);
  return out;
}

void resampleForces(const Eigen::Ref<const Eigen::VectorXd>& forces,
                    Eigen::Ref<Eigen::VectorXd> out) {
  const Eigen::Index n_s = forces.size();
  const Eigen::Index n_r = out.size();
  if (n_r <= 0) fail("n_r must be > 0, got " + std::to_string(n_r));
  if (n_s == 0) fail("forces is empty (N_s = 0): cannot resample to n_r = " + std::to_string(n_r));
  const double* f = forces.data();
  if (n_s < n_r) {
    // Linear interpolation: output j sits at sample position j·(N_s − 1)/(N_r − 1).
    if (!forces.allFinite()) failNonFinite(forces, "forces");
    const double step = n_r > 1 ? static_cast<double>(n_s - 1) / static_cast<double>(n_r - 1) : 0;
    for (Eigen::Index j = 0; j < n_r; ++j) {
      const double x = static_cast<double>(j) * step;
      const Eigen::Index i = std::min(static_cast<Eigen::Index>(x), n_s - 1);
      const double frac = x - static_cast<double>(i);
      out[j] = (i + 1 < n_s && frac > 0.0) ? f[i] + frac * (f[i + 1] - f[i]) : f[i];
    }
    return;
  }
  // Equal bins (DESIGN §7): bin j averages samples ⌊j·N_s/N_r⌋ … ⌊(j+1)·N_s/N_r⌋ − 1, so the
  // bins hold ⌊N_s/N_r⌋ or ⌈N_s/N_r⌉ samples and each covers 1/N_r of the path.
  Eigen::Index first = 0;
  for (Eigen::Index j = 0; j < n_r; ++j) {
    const Eigen::Index end = (j + 1) * n_s / n_r;
    out[j] = sum(f + first, end - first) / static_cast<double>(end - first);
    first = end;
  }
  // Every sample is in exactly one bin, so a non-finite sample shows in the output.
  if (!out.allFinite()) failNonFinite(forces, "forces");
}

Eigen::VectorXd resampleForces(const Eigen::Ref<const Eigen::VectorXd>& forces, int n_r) {
  if (n_r <= 0) fail("n_r must be > 0, got " + std::to_string(n_r));
  Eigen::VectorXd out(n_r);
  resampleForces(forces, out);
  return out;
}

void penalties(const Eigen::Ref<const Eigen::VectorXd>& forces, ScoreKind kind,
               Eigen::Ref<Eigen::VectorXd> out) {
  checkNotEmpty(forces);
  checkRows(forces.size(), out.size(), "out");
  const double mean = forces.mean();
  if (!std::isfinite(mean)) failNonFinite(forces, "forces");
  switch (kind) {
    case ScoreKind::kSquared:
      out = forces.array().square().matrix();
      return;
    case ScoreKind::kVariance:
      out = (forces.array() - mean).square().matrix();
      return;
    case ScoreKind::kPeakMeanVariance:
      out = ((forces.maxCoeff() * mean) * (forces.array() - mean).square()).matrix();
      return;
  }
  fail("unknown ScoreKind " + std::to_string(static_cast<int>(kind)));
}

Eigen::VectorXd penalties(const Eigen::Ref<const Eigen::VectorXd>& forces, ScoreKind kind) {
  Eigen::VectorXd out(forces.size());
  penalties(forces, kind, out);
  return out;
}

double score(const Eigen::Ref<const Eigen::VectorXd>& forces, ScoreKind kind) {
  checkNotEmpty(forces);
  return -penalties(forces, kind).mean();
}

Eigen::VectorXd mutationWeights(const Eigen::Ref<const Eigen::VectorXd>& penalties,
                                const Eigen::Ref<const Eigen::VectorXi>& centres, int half_width) {
  const Eigen::Index n_r = penalties.size();
  if (n_r == 0) fail("penalties is empty: no samples to weigh the waypoints with");
  if (half_width < 0) fail("half_width must be >= 0 samples, got " + std::to_string(half_width));
  Eigen::VectorXd weights(centres.size());
  for (Eigen::Index i = 0; i < centres.size(); ++i) {
    const Eigen::Index c = centres[i];
    if (c < 0 || c >= n_r) {
      fail("centres[" + std::to_string(i) + "] = " + std::to_string(c) +
           " is not a sample index in [0, " + std::to_string(n_r) + ")");
    }
    const Eigen::Index first = std::max<Eigen::Index>(0, c - half_width);
    const Eigen::Index last = std::min<Eigen::Index>(n_r - 1, c + half_width);
    weights[i] = penalties.segment(first, last - first + 1).sum();
  }
  return weights;
}

Eigen::VectorXd mutationProbabilities(const Eigen::Ref<const Eigen::VectorXd>& weights) {
  const Eigen::Index m = weights.size();
  if (m == 0) fail("weights is empty: there is no mutable waypoint to choose");
  for (Eigen::Index i = 0; i < m; ++i) {
    if (!(weights[i] >= 0.0) || !std::isfinite(weights[i])) {
      fail("weights[" + std::to_string(i) + "] must be finite and >= 0, got " + str(weights[i]));
    }
  }
  const double total = weights.sum();
  if (total == 0.0) return Eigen::VectorXd::Constant(m, 1.0 / static_cast<double>(m));
  return weights / total;
}

int mutationHalfWidth(int n_r, int n_points) {
  if (n_r <= 0) fail("n_r must be > 0, got " + std::to_string(n_r));
  if (n_points <= 0) fail("n_points must be > 0, got " + std::to_string(n_points));
  return n_r / (2 * n_points);
}

int waypointSampleIndex(double t_i, double duration, int n_r) {
  if (n_r <= 0) fail("n_r must be > 0, got " + std::to_string(n_r));
  if (!(duration > 0.0) || !std::isfinite(duration)) {
    fail("duration must be finite and > 0 s, got " + str(duration));
  }
  if (!(t_i >= 0.0 && t_i <= duration)) {
    fail("t_i = " + str(t_i) + " s is outside the trajectory [0, " + str(duration) + "] s");
  }
  // The equal bin (DESIGN §7) that holds time t_i: ⌊t_i/T · N_r⌋, the end time in the last bin.
  // The 1e-9 sample keeps times computed as i·T/N_p on their bin edge despite rounding.
  const double position = t_i * static_cast<double>(n_r) / duration;
  return static_cast<int>(std::min<double>(std::floor(position + 1e-9), n_r - 1));
}

}  // namespace harness_learning
