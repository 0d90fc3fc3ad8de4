// harness_learning.core force functions: numpy in and out. float64 C-contiguous inputs are read
// in place and results are written straight into the returned arrays (no intermediate copies).
#include <pybind11/numpy.h>

#include <cstdint>
#include <string>

#include "bindings.hpp"
#include "harness_learning/force.hpp"

namespace py = pybind11;

namespace harness_learning::bindings {
namespace {

using DoubleArray = py::array_t<double, py::array::c_style | py::array::forcecast>;
using ConstVectorMap = Eigen::Map<const Eigen::VectorXd>;
using VectorMap = Eigen::Map<Eigen::VectorXd>;

std::string shapeOf(const py::array& a) {
  std::string s = "(";
  for (py::ssize_t i = 0; i < a.ndim(); ++i) {
    s += (i ? ", " : "") + std::to_string(a.shape(i));
  }
  return s + (a.ndim() == 1 ? ",)" : ")");
}

ConstVectorMap vector1d(const DoubleArray& a, const char* name) {
  if (a.ndim() != 1) {
    throw py::value_error(std::string(name) + " must be a 1-D array, got shape " + shapeOf(a));
  }
  return {a.data(), a.shape(0)};
}

// (N, 6) wrench rows; the caller has checked the shape.
Eigen::Map<const WrenchArray> wrenchRows(const DoubleArray& a) { return {a.data(), a.shape(0), 6}; }

void checkWrenchShape(const DoubleArray& wrench) {
  const bool one = wrench.ndim() == 1 && wrench.shape(0) == 6;
  const bool many = wrench.ndim() == 2 && wrench.shape(1) == 6;
  if (!one && !many) {
    throw py::value_error("wrench must have shape (6,) or (N, 6) [Fx, Fy, Fz, Tx, Ty, Tz], got " +
                          shapeOf(wrench));
  }
}

py::object contactForcePy(const DoubleArray& wrench, double d_sc) {
  checkWrenchShape(wrench);
  if (wrench.ndim() == 1) {
    return py::float_(contactForce(Eigen::Map<const Wrench>(wrench.data()), d_sc));
  }
  py::array_t<double> out(wrench.shape(0));
  contactForces(wrenchRows(wrench), d_sc, VectorMap(out.mutable_data(), out.shape(0)));
  return std::move(out);
}

py::array_t<double> contactForceVectorPy(const DoubleArray& wrench, double d_sc) {
  checkWrenchShape(wrench);
  if (wrench.ndim() == 1) {
    py::array_t<double> out(3);
    VectorMap(out.mutable_data(), 3) =
        contactForceVector(Eigen::Map<const Wrench>(wrench.data()), d_sc);
    return out;
  }
  const py::ssize_t n = wrench.shape(0);
  py::array_t<double> out({n, py::ssize_t{3}});
  contactForceVectors(wrenchRows(wrench), d_sc,
                      Eigen::Map<ForceVectorArray>(out.mutable_data(), n, 3));
  return out;
}

py::array_t<double> resampleForcesPy(const DoubleArray& forces, int n_r) {
  const ConstVectorMap f = vector1d(forces, "forces");
  if (n_r <= 0) throw py::value_error("n_r must be > 0, got " + std::to_string(n_r));
  py::array_t<double> out(n_r);
  resampleForces(f, VectorMap(out.mutable_data(), n_r));
  return out;
}

py::array_t<double> penaltiesPy(const DoubleArray& forces, const std::string& kind) {
  const ConstVectorMap f = vector1d(forces, "forces");
  const ScoreKind k = parseScoreKind(kind);
  py::array_t<double> out(f.size());
  penalties(f, k, VectorMap(out.mutable_data(), f.size()));
  return out;
}

double scorePy(const DoubleArray& forces, const std::string& kind) {
  return score(vector1d(forces, "forces"), parseScoreKind(kind));
}

py::array_t<double> mutationWeightsPy(const DoubleArray& penalty, const py::object& centres_in,
                                      int half_width) {
  const ConstVectorMap p = vector1d(penalty, "penalties");
  const py::array centres = py::array::ensure(centres_in);
  if (!centres) throw py::value_error("centres must be an array of integer sample indices");
  const char kind = centres.dtype().kind();
  if (centres.size() > 0 && kind != 'i' && kind != 'u') {
    throw py::value_error("centres must be integer sample indices, got dtype " +
                          std::string(py::str(centres.dtype())));
  }
  if (centres.ndim() != 1) {
    throw py::value_error("centres must be a 1-D array, got shape " + shapeOf(centres));
  }
  const auto c = py::array_t<std::int64_t, py::array::forcecast>::ensure(centres);
  Eigen::VectorXi indices(c.shape(0));
  const auto view = c.unchecked<1>();
  for (py::ssize_t i = 0; i < c.shape(0); ++i) {
    if (view(i) < 0 || view(i) >= p.size()) {  // before narrowing to int
      throw py::value_error("centres[" + std::to_string(i) + "] = " + std::to_string(view(i)) +
                            " is not a sample index in [0, " + std::to_string(p.size()) + ")");
    }
    indices[i] = static_cast<int>(view(i));
  }
  const Eigen::VectorXd w = mutationWeights(p, indices, half_width);
  py::array_t<double> out(w.size());
  VectorMap(out.mutable_data(), w.size()) = w;
  return out;
}

py::array_t<double> mutationProbabilitiesPy(const DoubleArray& weights) {
  const Eigen::VectorXd p = mutationProbabilities(vector1d(weights, "weights"));
  py::array_t<double> out(p.size());
  VectorMap(out.mutable_data(), p.size()) = p;
  return out;
}

}  // namespace

void bindForce(py::module_& m) {
  m.def("contact_force", &contactForcePy, py::arg("wrench"), py::arg("d_sc"),
        R"(Module |F^C| [N] of the finger-cable contact force (DESIGN §6).

wrench: (6,) or (N, 6) [Fx, Fy, Fz, Tx, Ty, Tz] in the F/T sensor frame (z along the
    finger) [N, N·m].
d_sc: distance [m] > 0 from the sensor origin to the contact, along sensor z.
Returns a float for one wrench, an (N,) float64 array for N.
F^C = (Ty/d_sc, -Tx/d_sc, Fz). Raises ValueError on a bad shape or d_sc.)");
  m.def("contact_force_vector", &contactForceVectorPy, py::arg("wrench"), py::arg("d_sc"),
        R"(Contact force vector F^C = (Ty/d_sc, -Tx/d_sc, Fz) [N] in the F/T sensor frame.

wrench: (6,) or (N, 6) [Fx, Fy, Fz, Tx, Ty, Tz] in the sensor frame [N, N·m];
d_sc [m] > 0. Returns (3,) or (N, 3) float64.)");
  m.def("resample_forces", &resampleForcesPy, py::arg("forces"), py::arg("n_r") = 1000,
        R"(Resamples N_s force samples [N] to n_r values [N] (DESIGN §7).

N_s >= n_r: equal bins; value j is the mean of samples floor(j*N_s/n_r) ..
floor((j+1)*N_s/n_r) - 1, so bin sizes differ by at most one sample and each bin covers
1/n_r of the path. 0 < N_s < n_r: linear interpolation over the same time span. Raises ValueError for N_s = 0, n_r <= 0 or a non-finite sample.)");
  m.def("penalties", &penaltiesPy, py::arg("forces"), py::arg("kind"),
        R"(Per-sample penalties f(F_i) of a score function (DESIGN §8), (N,) float64.

forces: (N,) contact force modules [N], N > 0.
kind: "squared" (5.1) f = F_i^2 [N^2]; "variance" (5.7) f = (F_i - mean)^2 [N^2];
"peak_mean_variance" (chapter 6) f = max(F) * mean * (F_i - mean)^2 [N^4].)");
  m.def("score", &scorePy, py::arg("forces"), py::arg("kind"),
        R"(Score S = -mean(penalties(forces, kind)) (DESIGN §8); higher is better.

forces: (N,) contact force modules [N]; kind as in penalties().)");
  m.def("mutation_weights", &mutationWeightsPy, py::arg("penalties"), py::arg("centres"),
        py::arg("half_width"),
        R"(Mutation weight W_i of each mutable waypoint (DESIGN §9, thesis 5.2), (M,) float64.

penalties: (N_r,) per-sample penalties of the resampled forces.
centres: (M,) integer sample index in [0, N_r) at which the executed trajectory passes
    waypoint i: min(floor(t_i / T * N_r), N_r - 1) (see waypoint_sample_index).
half_width: window half-width [samples] >= 0, floor(N_r / (2 N_p)) (see mutation_half_width).
W_i = sum of penalties[c_i - h .. c_i + h], the window clamped at the array ends.)");
  m.def("mutation_probabilities", &mutationProbabilitiesPy, py::arg("weights"),
        R"(Probabilities P_i = W_i / sum(W) (thesis 5.3), (M,) float64; all-zero W gives uniform.

Raises ValueError on no weights or a negative or non-finite weight.)");
  m.def("mutation_half_width", &mutationHalfWidth, py::arg("n_r"), py::arg("n_points"),
        "Half-width floor(n_r / (2 n_points)) [samples] of the mutation weight window for a path\n"
        "of n_points points N_p (DESIGN §9).");
  m.def("waypoint_sample_index", &waypointSampleIndex, py::arg("t_i"), py::arg("duration"),
        py::arg("n_r"),
        "Sample index min(floor(t_i / duration * n_r), n_r - 1) at which a trajectory of\n"
        "duration [s] passes a waypoint reached at time t_i [s], 0 <= t_i <= duration: the\n"
        "equal resampling bin (DESIGN §7) that holds t_i.");
}

}  // namespace harness_learning::bindings
