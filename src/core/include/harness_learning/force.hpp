// Force math of the learning server: contact force from the F/T sensor's wrench (DESIGN §6),
// resampling to N_r values (§7), per-sample penalties and scores of the thesis' three score
// functions (§8) and the waypoints' mutation weights and probabilities (§9).
//
// Frames: every wrench and force is in the F/T sensor frame (origin at the sensor, z axis along
// the finger). Units: newtons [N], newton-metres [N·m], metres [m].
// Bad input throws std::invalid_argument whose text names the argument and its value.
#pragma once

#include <Eigen/Core>
#include <string>

namespace harness_learning {

/// One wrench sample [Fx, Fy, Fz, Tx, Ty, Tz] in the sensor frame [N, N·m].
using Wrench = Eigen::Matrix<double, 6, 1>;
/// N wrench samples, one per row (row-major so that numpy (N, 6) arrays map without a copy).
using WrenchArray = Eigen::Matrix<double, Eigen::Dynamic, 6, Eigen::RowMajor>;
/// N force vectors, one per row [N].
using ForceVectorArray = Eigen::Matrix<double, Eigen::Dynamic, 3, Eigen::RowMajor>;

/// The score functions of the thesis (§8): f(F_i) per sample, S = −mean f.
enum class ScoreKind {
  kSquared,           ///< (5.1) f = F_i²
  kVariance,          ///< (5.7) f = (F_i − μ)²
  kPeakMeanVariance,  ///< chapter 6: f = F_max · μ · (F_i − μ)²
};

/// "squared", "variance" or "peak_mean_variance" → ScoreKind; anything else throws.
ScoreKind parseScoreKind(const std::string& kind);
/// The name parseScoreKind accepts for `kind`.
std::string scoreKindName(ScoreKind kind);

/// Contact force vector F^C [N] in the sensor frame from one wrench, for a contact at distance
/// d_sc [m] > 0 along the sensor z axis: (τ_y/d_sc, −τ_x/d_sc, F_z).
Eigen::Vector3d contactForceVector(const Eigen::Ref<const Wrench>& wrench, double d_sc);
/// Module |F^C| [N] of the contact force of one wrench.
double contactForce(const Eigen::Ref<const Wrench>& wrench, double d_sc);

/// F^C of every row of `wrenches` into the rows of `out` (same number of rows) [N].
void contactForceVectors(const Eigen::Ref<const WrenchArray>& wrenches, double d_sc,
                         Eigen::Ref<ForceVectorArray> out);
ForceVectorArray contactForceVectors(const Eigen::Ref<const WrenchArray>& wrenches, double d_sc);
/// |F^C| of every row of `wrenches` into `out` (size = rows) [N].
void contactForces(const Eigen::Ref<const WrenchArray>& wrenches, double d_sc,
                   Eigen::Ref<Eigen::VectorXd> out);
Eigen::VectorXd contactForces(const Eigen::Ref<const WrenchArray>& wrenches, double d_sc);

/// Resamples N_s force samples [N] to `out.size()` = N_r values (DESIGN §7). N_s ≥ N_r: equal
/// bins, value j is the mean of samples ⌊j·N_s/N_r⌋ … ⌊(j+1)·N_s/N_r⌋ − 1 (bin sizes differ by
/// at most one sample); 0 < N_s < N_r: linear interpolation over the same time span.
/// Single pass, no allocation. Throws on N_s = 0, N_r = 0 or a non-finite sample.
void resampleForces(const Eigen::Ref<const Eigen::VectorXd>& forces,
                    Eigen::Ref<Eigen::VectorXd> out);
/// As above into a new vector of n_r values; n_r ≤ 0 throws.
Eigen::VectorXd resampleForces(const Eigen::Ref<const Eigen::VectorXd>& forces, int n_r = 1000);

/// Per-sample penalties f(F_i) of `kind` into `out` (same size as forces). Empty forces throw.
void penalties(const Eigen::Ref<const Eigen::VectorXd>& forces, ScoreKind kind,
               Eigen::Ref<Eigen::VectorXd> out);
Eigen::VectorXd penalties(const Eigen::Ref<const Eigen::VectorXd>& forces, ScoreKind kind);

/// Score S = −(1/N) Σ f(F_i) [N² or N⁴ by kind]. Empty forces throw.
double score(const Eigen::Ref<const Eigen::VectorXd>& forces, ScoreKind kind);

/// Mutation weight of each waypoint (5.2): W_i = Σ penalties_k over k ∈ [c_i − h, c_i + h]
/// clamped to [0, N_r − 1], with c_i = centres(i) a sample index in [0, N_r) and h = half_width
/// ≥ 0. Throws on an empty `penalties`, a centre out of range or a negative half-width.
Eigen::VectorXd mutationWeights(const Eigen::Ref<const Eigen::VectorXd>& penalties,
                                const Eigen::Ref<const Eigen::VectorXi>& centres, int half_width);

/// Probabilities P_i = W_i / Σ W (5.3); all-zero weights give the uniform distribution.
/// Throws on no weights or a negative or non-finite weight.
Eigen::VectorXd mutationProbabilities(const Eigen::Ref<const Eigen::VectorXd>& weights);

/// Half-width ⌊N_r/(2·N_p)⌋ of the weight window [samples] for N_p path points (§9).
int mutationHalfWidth(int n_r, int n_points);

/// Sample index at which the executed trajectory of duration T [s] passes a waypoint at time
/// t_i [s] (0 ≤ t_i ≤ T, T > 0): the equal bin that holds t_i, min(⌊t_i/T · N_r⌋, N_r − 1)
/// (DESIGN §7, §9). For equidistant times t_i = i·T/N_p it is the thesis' i·⌊N_r/N_p⌋ when N_p
/// divides N_r. (With N_s < N_r, interpolated, it is within one sample of the nearest value.)
int waypointSampleIndex(double t_i, double duration, int n_r);

}  // namespace harness_learning
