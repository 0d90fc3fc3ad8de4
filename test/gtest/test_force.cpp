// Force math against hand-computed values (DESIGN §6–9, thesis Table 6.1).
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <random>
#include <stdexcept>
#include <string>

#include "harness_learning/force.hpp"

namespace hl = harness_learning;

namespace {

Eigen::VectorXd ramp(int n) { return Eigen::VectorXd::LinSpaced(n, 0.0, n - 1.0); }

// Message of the std::invalid_argument `f` throws ("" when it throws nothing).
template <typename F>
std::string errorOf(F f) {
  try {
    f();
  } catch (const std::invalid_argument& e) {
    return e.what();
  }
  return "";
}

}  // namespace

TEST(ContactForce, TorquesOverDistanceGiveTheLateralComponents) {
  hl::Wrench w;
  w << 100.0, 200.0, 3.0, 0.18, -0.36, 9.0;  // Fx, Fy, Tz do not enter F^C
  const Eigen::Vector3d f = hl::contactForceVector(w, 0.09);
  EXPECT_NEAR(f.x(), -4.0, 1e-12);  // Ty / d = -0.36 / 0.09
  EXPECT_NEAR(f.y(), -2.0, 1e-12);  // -Tx / d = -0.18 / 0.09
  EXPECT_NEAR(f.z(), 3.0, 1e-12);
  EXPECT_NEAR(hl::contactForce(w, 0.09), std::sqrt(16.0 + 4.0 + 9.0), 1e-12);
}

TEST(ContactForce, ArraysMatchSingleSamples) {
  hl::WrenchArray w(3, 6);
  w << 0, 0, 1, 0, 0, 0,     //
      0, 0, 0, 0.3, 0.4, 0,  //
      1, 1, -2, -0.1, 0.2, 5;
  const Eigen::VectorXd modules = hl::contactForces(w, 0.1);
  const hl::ForceVectorArray vectors = hl::contactForceVectors(w, 0.1);
  EXPECT_NEAR(modules[0], 1.0, 1e-12);
  EXPECT_NEAR(modules[1], 5.0, 1e-12);  // (4, -3, 0)
  EXPECT_NEAR(modules[2], 3.0, 1e-12);  // (2, 1, -2)
  for (int i = 0; i < 3; ++i) {
    const hl::Wrench row = w.row(i).transpose();
    EXPECT_NEAR(modules[i], hl::contactForce(row, 0.1), 1e-12);
    EXPECT_TRUE(vectors.row(i).transpose().isApprox(hl::contactForceVector(row, 0.1)));
  }
}

TEST(ContactForce, NonPositiveDistanceIsAnErrorNamingIt) {
  const hl::Wrench w = hl::Wrench::Ones();
  EXPECT_NE(errorOf([&] { hl::contactForce(w, 0.0); }).find("d_sc"), std::string::npos);
  EXPECT_NE(errorOf([&] { hl::contactForce(w, -0.5); }).find("-0.5"), std::string::npos);
  EXPECT_THROW(hl::contactForces(hl::WrenchArray::Ones(2, 6), NAN), std::invalid_argument);
}

TEST(Resampling, EqualCountsAreTheIdentity) {
  const Eigen::VectorXd f = ramp(1000);
  EXPECT_EQ(hl::resampleForces(f, 1000), f);
}

TEST(Resampling, OneExtraSampleIsAveragedIntoTheLastBin) {
  // N_s = 1001: ⌊j·1001/1000⌋ = j for j < 1000, so only bin 999 holds two samples (999, 1000).
  const Eigen::VectorXd r = hl::resampleForces(ramp(1001), 1000);
  ASSERT_EQ(r.size(), 1000);
  for (int j = 0; j < 999; ++j) EXPECT_EQ(r[j], j);
  EXPECT_DOUBLE_EQ(r[999], (999.0 + 1000.0) / 2.0);
}

TEST(Resampling, FifteenHundredSamplesAlternateBinsOfOneAndTwo) {
  // Bin j starts at ⌊1.5·j⌋: even bins hold sample 1.5·j, odd bins 1.5·j ∓ 0.5; every mean is
  // 1.5·j, the last bin included (samples 1498, 1499), nothing is lumped at the end.
  const Eigen::VectorXd r = hl::resampleForces(ramp(1500), 1000);
  for (int j = 0; j < 1000; ++j) EXPECT_DOUBLE_EQ(r[j], 1.5 * j) << "bin " << j;
}

TEST(Resampling, TwoThousandNineHundredNinetyNineSamplesGiveBinsOfTwoOrThree) {
  // N_s = 2999: bin j holds samples ⌊2.999·j⌋ … ⌊2.999·(j+1)⌋ − 1; on a ramp its mean is the
  // midpoint of its first and last sample. The last bin is samples 2996..2998 (not 1001 of them).
  const Eigen::VectorXd r = hl::resampleForces(ramp(2999), 1000);
  for (int j = 0; j < 1000; ++j) {
    const long first = j * 2999L / 1000, last = (j + 1) * 2999L / 1000 - 1;
    ASSERT_GE(last - first + 1, 2) << "bin " << j;
    ASSERT_LE(last - first + 1, 3) << "bin " << j;
    EXPECT_DOUBLE_EQ(r[j], 0.5 * (first + last)) << "bin " << j;
  }
  EXPECT_DOUBLE_EQ(r[999], 2997.0);
}

namespace {

// Direct computation of DESIGN §7's equal bins: a plain sum over each bin's samples.
Eigen::VectorXd directBins(const Eigen::VectorXd& f, long n_r) {
  const long n_s = f.size();
  Eigen::VectorXd out(n_r);
  for (long j = 0; j < n_r; ++j) {
    const long first = static_cast<long>(std::floor(static_cast<double>(j) * n_s / n_r));
    const long end = static_cast<long>(std::floor(static_cast<double>(j + 1) * n_s / n_r));
    double total = 0.0;
    for (long i = first; i < end; ++i) total += f[i];
    out[j] = total / static_cast<double>(end - first);
  }
  return out;
}

}  // namespace

TEST(Resampling, EqualBinsMatchADirectComputationFromOneThousandToOneHundredThousandSamples) {
  std::mt19937 rng(18);
  std::uniform_real_distribution<double> force(0.0, 20.0);
  for (const long n_s : {1000L, 1001L, 1999L, 2000L, 2300L, 2999L, 3000L, 4321L, 9999L, 10007L,
                         33333L, 65536L, 99999L, 100000L}) {
    Eigen::VectorXd f(n_s);
    for (long i = 0; i < n_s; ++i) f[i] = force(rng);
    const Eigen::VectorXd r = hl::resampleForces(f, 1000);
    const Eigen::VectorXd expected = directBins(f, 1000);
    ASSERT_EQ(r.size(), 1000);
    for (int j = 0; j < 1000; ++j) {
      ASSERT_NEAR(r[j], expected[j], 1e-12 * std::max(1.0, std::abs(expected[j])))
          << "N_s = " << n_s << ", bin " << j;
    }
    // On a ramp every bin sits within one sample of its share j/N_r … (j+1)/N_r of the path.
    const Eigen::VectorXd on_ramp = hl::resampleForces(ramp(static_cast<int>(n_s)), 1000);
    for (int j = 0; j < 1000; ++j) {
      const double centre = (j + 0.5) * static_cast<double>(n_s) / 1000.0 - 0.5;
      ASSERT_LT(std::abs(on_ramp[j] - centre), 1.0) << "N_s = " << n_s << ", bin " << j;
    }
  }
}

TEST(Resampling, FewerSamplesAreInterpolatedLinearly) {
  // N_s = 999: output j at sample position j·998/999.
  const Eigen::VectorXd r = hl::resampleForces(ramp(999), 1000);
  for (int j = 0; j < 1000; ++j) EXPECT_NEAR(r[j], j * 998.0 / 999.0, 1e-9);
  // Three samples to five values: the midpoints are inserted.
  Eigen::VectorXd f(3);
  f << 1.0, 3.0, -1.0;
  Eigen::VectorXd expected(5);
  expected << 1.0, 2.0, 3.0, 1.0, -1.0;
  EXPECT_TRUE(hl::resampleForces(f, 5).isApprox(expected, 1e-12));
}

TEST(Resampling, OneSampleIsRepeated) {
  const Eigen::VectorXd r = hl::resampleForces(Eigen::VectorXd::Constant(1, 4.2), 1000);
  EXPECT_EQ(r, Eigen::VectorXd::Constant(1000, 4.2));
}

TEST(Resampling, NoSamplesIsAnErrorNamingNs) {
  const std::string e = errorOf([] { hl::resampleForces(Eigen::VectorXd(0), 1000); });
  EXPECT_NE(e.find("N_s = 0"), std::string::npos) << e;
}

TEST(Resampling, NonPositiveTargetCountIsAnError) {
  EXPECT_NE(errorOf([] { hl::resampleForces(ramp(10), 0); }).find("n_r must be > 0, got 0"),
            std::string::npos);
  EXPECT_NE(errorOf([] { hl::resampleForces(ramp(10), -3); }).find("-3"), std::string::npos);
}

TEST(Resampling, NonFiniteSampleIsAnErrorNamingItsIndex) {
  Eigen::VectorXd f = ramp(3000);
  f[1234] = NAN;
  EXPECT_NE(errorOf([&] { hl::resampleForces(f, 1000); }).find("forces[1234]"), std::string::npos);
  Eigen::VectorXd g = ramp(10);
  g[7] = INFINITY;
  EXPECT_NE(errorOf([&] { hl::resampleForces(g, 1000); }).find("forces[7]"), std::string::npos);
}

TEST(Score, SquaredIsMinusTheMeanSquare) {
  Eigen::VectorXd f(4);
  f << 1.0, 2.0, 3.0, 4.0;
  Eigen::VectorXd expected(4);
  expected << 1.0, 4.0, 9.0, 16.0;
  EXPECT_EQ(hl::penalties(f, hl::ScoreKind::kSquared), expected);
  EXPECT_DOUBLE_EQ(hl::score(f, hl::ScoreKind::kSquared), -7.5);
}

TEST(Score, VarianceIsMinusThePopulationVariance) {
  Eigen::VectorXd f(4);
  f << 1.0, 2.0, 3.0, 6.0;  // mean 3
  Eigen::VectorXd expected(4);
  expected << 4.0, 1.0, 0.0, 9.0;
  EXPECT_TRUE(hl::penalties(f, hl::ScoreKind::kVariance).isApprox(expected));
  EXPECT_DOUBLE_EQ(hl::score(f, hl::ScoreKind::kVariance), -3.5);
}

TEST(Score, ConstantForceHasZeroVarianceScore) {
  // 7.3 N is not a binary fraction: its mean carries one rounding, (F − μ)² ≈ 1e-30 N².
  const Eigen::VectorXd f = Eigen::VectorXd::Constant(1000, 7.3);
  EXPECT_NEAR(hl::score(f, hl::ScoreKind::kVariance), 0.0, 1e-20);
  EXPECT_NEAR(hl::score(f, hl::ScoreKind::kPeakMeanVariance), 0.0, 1e-20);
  EXPECT_LT(hl::score(f, hl::ScoreKind::kSquared), -53.0);  // 7.3² = 53.29
  // 2.5 N is exact in binary: exactly zero.
  const Eigen::VectorXd g = Eigen::VectorXd::Constant(1000, 2.5);
  EXPECT_EQ(hl::score(g, hl::ScoreKind::kVariance), 0.0);
  EXPECT_EQ(hl::penalties(g, hl::ScoreKind::kPeakMeanVariance), Eigen::VectorXd::Zero(1000));
}

TEST(Score, PeakMeanVarianceWeighsEachDeviationByPeakAndMean) {
  Eigen::VectorXd f(4);
  f << 1.0, 2.0, 3.0, 6.0;  // peak 6, mean 3, variance 3.5
  Eigen::VectorXd expected(4);
  expected << 72.0, 18.0, 0.0, 162.0;  // 18 · (F_i − 3)²
  EXPECT_TRUE(hl::penalties(f, hl::ScoreKind::kPeakMeanVariance).isApprox(expected));
  EXPECT_DOUBLE_EQ(hl::score(f, hl::ScoreKind::kPeakMeanVariance), -6.0 * 3.0 * 3.5);
}

// Forces with a given peak, mean and population variance: one sample at the peak and the other
// n − 1 split evenly between m − s and m + s, whose mean m and spread s solve the totals
// Σ F = n·mean and Σ F² = n·(variance + mean²).
Eigen::VectorXd forcesWith(double peak, double mean, double variance) {
  const int n = 100001;
  const int rest = n - 1;
  const double m = (n * mean - peak) / rest;
  const double s = std::sqrt((n * (variance + mean * mean) - peak * peak) / rest - m * m);
  Eigen::VectorXd f(n);
  f[0] = peak;
  for (int i = 1; i < n; ++i) f[i] = (i % 2 ? m - s : m + s);
  return f;
}

TEST(Score, EveryRowOfThesisTable61IsMinusPeakTimesMeanTimesVariance) {
  struct Row {
    const char* path;
    double peak, mean, variance, score;
  };
  const Row rows[] = {
      {"SPC1 I", 9.70, 4.33, 4.06, -171.02},    {"SPC1 R", 6.95, 3.83, 1.81, -48.24},
      {"SPC2 I", 21.25, 4.65, 11.75, -1161.40}, {"SPC2 R", 9.38, 4.42, 4.3, -177.21},
      {"TPC1 I", 10.32, 7.31, 3.57, -269.72},   {"TPC1 R", 4.77, 3.20, 0.58, -8.88},
      {"TPC2 I", 28.47, 6.76, 45.94, -8853.21}, {"TPC2 R", 18.93, 5.24, 20.43, -2030.91},
      {"EPC1 I", 9.27, 2.29, 2.35, -49.67},     {"EPC1 R", 8.61, 1.96, 2.68, -45.50},
      {"EPC2 I", 8.69, 3.57, 4.98, -155.28},    {"EPC2 R", 6.72, 3.40, 2.49, -56.93},
  };
  for (const Row& r : rows) {
    const Eigen::VectorXd f = forcesWith(r.peak, r.mean, r.variance);
    ASSERT_NEAR(f.maxCoeff(), r.peak, 1e-9) << r.path;
    ASSERT_NEAR(f.mean(), r.mean, 1e-9) << r.path;
    ASSERT_NEAR((f.array() - f.mean()).square().mean(), r.variance, 1e-6) << r.path;
    const double s = hl::score(f, hl::ScoreKind::kPeakMeanVariance);
    EXPECT_NEAR(s, r.score, 0.01 * std::abs(r.score)) << r.path;
  }
}

TEST(Score, UnknownKindAndEmptyForcesAreErrorsNamingThem) {
  EXPECT_EQ(hl::parseScoreKind("variance"), hl::ScoreKind::kVariance);
  EXPECT_EQ(hl::scoreKindName(hl::ScoreKind::kPeakMeanVariance), "peak_mean_variance");
  EXPECT_NE(errorOf([] { hl::parseScoreKind("mean"); }).find("'mean'"), std::string::npos);
  EXPECT_NE(errorOf([] { hl::score(Eigen::VectorXd(0), hl::ScoreKind::kSquared); }).find("empty"),
            std::string::npos);
}

TEST(Mutation, WeightsSumTheWindowAroundEachCentre) {
  // N_r = 20, N_p = 5: half-width 2; penalties 0, 1, …, 19.
  const Eigen::VectorXd p = ramp(20);
  EXPECT_EQ(hl::mutationHalfWidth(20, 5), 2);
  Eigen::VectorXi centres(2);
  centres << 5, 10;
  const Eigen::VectorXd w = hl::mutationWeights(p, centres, 2);
  EXPECT_DOUBLE_EQ(w[0], 3 + 4 + 5 + 6 + 7);
  EXPECT_DOUBLE_EQ(w[1], 8 + 9 + 10 + 11 + 12);
}

TEST(Mutation, WindowIsClampedAtTheFirstAndLastMutableWaypoint) {
  const Eigen::VectorXd p = ramp(20);
  Eigen::VectorXi centres(4);
  centres << 0, 1, 18, 19;
  const Eigen::VectorXd w = hl::mutationWeights(p, centres, 3);
  EXPECT_DOUBLE_EQ(w[0], 0 + 1 + 2 + 3);
  EXPECT_DOUBLE_EQ(w[1], 0 + 1 + 2 + 3 + 4);
  EXPECT_DOUBLE_EQ(w[2], 15 + 16 + 17 + 18 + 19);
  EXPECT_DOUBLE_EQ(w[3], 16 + 17 + 18 + 19);
  // A window wider than the array takes every sample.
  EXPECT_DOUBLE_EQ(hl::mutationWeights(p, centres, 50)[2], p.sum());
}

TEST(Mutation, CentreOfAWaypointIsItsTimeFraction) {
  EXPECT_EQ(hl::waypointSampleIndex(0.0, 8.0, 1000), 0);
  EXPECT_EQ(hl::waypointSampleIndex(8.0, 8.0, 1000), 999);
  EXPECT_EQ(hl::waypointSampleIndex(2.0, 8.0, 1000), 250);  // the bin holding 1/4 of T
  EXPECT_EQ(hl::waypointSampleIndex(1.999, 8.0, 1000), 249);
  // Equidistant waypoints at constant speed: the thesis' i·⌊N_r/N_p⌋ (5.2).
  for (int i = 0; i < 10; ++i)
    EXPECT_EQ(hl::waypointSampleIndex(12.0 * i / 10, 12.0, 1000), 100 * i);
  EXPECT_NE(errorOf([] { hl::waypointSampleIndex(9.0, 8.0, 1000); }).find("t_i = 9"),
            std::string::npos);
  EXPECT_THROW(hl::waypointSampleIndex(1.0, 0.0, 1000), std::invalid_argument);
  EXPECT_THROW(hl::mutationHalfWidth(1000, 0), std::invalid_argument);
}

TEST(Mutation, BadCentresAndHalfWidthAreErrorsNamingThem) {
  const Eigen::VectorXd p = ramp(20);
  Eigen::VectorXi centres(2);
  centres << 3, 20;
  EXPECT_NE(errorOf([&] { hl::mutationWeights(p, centres, 2); }).find("centres[1] = 20"),
            std::string::npos);
  centres << 3, 4;
  EXPECT_NE(errorOf([&] { hl::mutationWeights(p, centres, -1); }).find("half_width"),
            std::string::npos);
  EXPECT_THROW(hl::mutationWeights(Eigen::VectorXd(0), centres, 1), std::invalid_argument);
}

TEST(Mutation, ProbabilitiesAreNormalisedWeights) {
  Eigen::VectorXd w(3);
  w << 1.0, 3.0, 0.0;
  Eigen::VectorXd expected(3);
  expected << 0.25, 0.75, 0.0;
  EXPECT_TRUE(hl::mutationProbabilities(w).isApprox(expected));
}

TEST(Mutation, AllZeroWeightsGiveUniformProbabilities) {
  EXPECT_EQ(hl::mutationProbabilities(Eigen::VectorXd::Zero(4)),
            Eigen::VectorXd::Constant(4, 0.25));
}

TEST(Mutation, NegativeOrMissingWeightsAreErrors) {
  Eigen::VectorXd w(2);
  w << 1.0, -2.0;
  EXPECT_NE(errorOf([&] { hl::mutationProbabilities(w); }).find("weights[1]"), std::string::npos);
  EXPECT_NE(errorOf([] { hl::mutationProbabilities(Eigen::VectorXd(0)); }).find("empty"),
            std::string::npos);
}
