"""harness_learning.core force math against plain numpy references (DESIGN §6–9)."""

import re

import numpy as np
import pytest

from harness_learning import core

SIZES = [1, 2, 7, 999, 1000, 1001, 1500, 4321, 20000]
KINDS = ["squared", "variance", "peak_mean_variance"]


# Plain numpy references, written from DESIGN.md independently of the C++.
def ref_contact_vector(wrench: np.ndarray, d_sc: float) -> np.ndarray:
    w = np.atleast_2d(wrench)
    return np.stack([w[:, 4] / d_sc, -w[:, 3] / d_sc, w[:, 2]], axis=1)


def ref_resample(forces: np.ndarray, n_r: int) -> np.ndarray:
    n_s = len(forces)
    if n_s < n_r:
        return np.interp(np.linspace(0.0, n_s - 1.0, n_r), np.arange(n_s), forces)
    # DESIGN §7's equal bins: bin j averages samples floor(j·N_s/N_r) … floor((j+1)·N_s/N_r) − 1.
    edges = [int(np.floor(j * n_s / n_r)) for j in range(n_r + 1)]
    return np.array([float(np.mean(forces[edges[j] : edges[j + 1]])) for j in range(n_r)])


def ref_penalties(forces: np.ndarray, kind: str) -> np.ndarray:
    mu = forces.mean()
    if kind == "squared":
        return forces**2
    if kind == "variance":
        return (forces - mu) ** 2
    return forces.max() * mu * (forces - mu) ** 2


def ref_weights(p: np.ndarray, centres: np.ndarray, h: int) -> np.ndarray:
    return np.array([p[max(0, c - h) : min(len(p), c + h + 1)].sum() for c in centres])


@pytest.fixture
def rng() -> np.random.Generator:
    return np.random.default_rng(20240611)


@pytest.mark.parametrize("n", [1, 3, 50, 1000])
def test_contact_force_matches_numpy_for_arrays_and_single_wrenches(rng, n) -> None:
    w = rng.normal(0.0, 3.0, size=(n, 6))
    d_sc = rng.uniform(0.01, 0.2)
    expected = ref_contact_vector(w, d_sc)
    np.testing.assert_allclose(core.contact_force_vector(w, d_sc), expected, rtol=1e-14)
    np.testing.assert_allclose(
        core.contact_force(w, d_sc), np.linalg.norm(expected, axis=1), rtol=1e-14
    )
    single = core.contact_force(w[0], d_sc)
    assert isinstance(single, float)
    assert single == pytest.approx(np.linalg.norm(expected[0]), rel=1e-14)
    assert core.contact_force_vector(w[0], d_sc).shape == (3,)


def test_contact_force_accepts_lists_and_non_contiguous_arrays(rng) -> None:
    w = rng.normal(size=(10, 12))[:, ::2]  # a strided (10, 6) view
    np.testing.assert_allclose(core.contact_force(w, 0.09), core.contact_force(w.copy(), 0.09))
    assert core.contact_force([0, 0, 3.0, 0, 0.36, 0], 0.09) == pytest.approx(5.0)


@pytest.mark.parametrize(("wrench", "shape"), [(np.zeros(5), "(5,)"), (np.zeros((4, 7)), "(4, 7)")])
def test_contact_force_bad_shape_names_it(wrench, shape) -> None:
    with pytest.raises(ValueError, match=r"wrench must have shape .*got " + re.escape(shape)):
        core.contact_force(wrench, 0.09)
    with pytest.raises(ValueError, match="wrench must have shape"):
        core.contact_force_vector(wrench, 0.09)


@pytest.mark.parametrize("d_sc", [0.0, -0.09, float("nan")])
def test_contact_force_non_positive_distance_names_d_sc(d_sc) -> None:
    with pytest.raises(ValueError, match=r"d_sc must be a finite distance > 0 m, got"):
        core.contact_force(np.ones((2, 6)), d_sc)


@pytest.mark.parametrize("n_s", SIZES)
@pytest.mark.parametrize("n_r", [1, 10, 1000])
def test_resample_matches_numpy(rng, n_s, n_r) -> None:
    f = rng.uniform(0.0, 20.0, size=n_s)
    r = core.resample_forces(f, n_r)
    assert r.shape == (n_r,)
    np.testing.assert_allclose(r, ref_resample(f, n_r), rtol=1e-12, atol=1e-12)


@pytest.mark.parametrize(
    "n_s", [1000, 1001, 1500, 2300, 2999, 3000, 4321, 10_007, 33_333, 65_536, 99_999, 100_000]
)
def test_resample_uses_equal_bins_from_1000_to_100000_samples(rng, n_s) -> None:
    f = rng.uniform(0.0, 20.0, size=n_s)
    r = core.resample_forces(f, 1000)
    np.testing.assert_allclose(r, ref_resample(f, 1000), rtol=1e-12, atol=1e-12)
    # Bin sizes differ by at most one sample, so on a ramp every value sits within one sample
    # of the centre of its 1/N_r share of the path — the last bin too (no lumping at the end).
    ramp = core.resample_forces(np.arange(n_s, dtype=float), 1000)
    centres = (np.arange(1000) + 0.5) * n_s / 1000 - 0.5
    assert np.abs(ramp - centres).max() < 1.0


def test_resample_of_2999_samples_keeps_the_press_out_of_one_bin() -> None:
    # The earlier rule averaged samples 1998..2998 (a third of the path) into the last value.
    f = np.zeros(2999)
    f[2000:2600] = 10.0  # a press in the last third of the path
    r = core.resample_forces(f, 1000)
    assert r[-1] == 0.0
    assert np.count_nonzero(r == 10.0) >= 199
    assert r.mean() == pytest.approx(f.mean(), rel=2e-3)


def test_resample_of_n_r_samples_is_the_identity(rng) -> None:
    f = rng.uniform(0.0, 20.0, size=1000)
    np.testing.assert_array_equal(core.resample_forces(f, 1000), f)


def test_resample_default_is_1000_values_and_keeps_the_mean_of_equal_bins(rng) -> None:
    f = rng.uniform(size=5000)
    r = core.resample_forces(f)
    assert r.shape == (1000,)
    assert r.mean() == pytest.approx(f.mean(), rel=1e-12)


def test_resample_converts_other_dtypes() -> None:
    np.testing.assert_array_equal(core.resample_forces(np.arange(4, dtype=np.int32), 2), [0.5, 2.5])
    np.testing.assert_array_equal(core.resample_forces([1.0, 3.0], 3), [1.0, 2.0, 3.0])


def test_resample_errors_name_the_input() -> None:
    with pytest.raises(ValueError, match=r"N_s = 0"):
        core.resample_forces(np.zeros(0))
    with pytest.raises(ValueError, match=r"n_r must be > 0, got -5"):
        core.resample_forces(np.ones(10), -5)
    with pytest.raises(ValueError, match=r"forces must be a 1-D array, got shape \(2, 3\)"):
        core.resample_forces(np.ones((2, 3)))
    f = np.ones(3000)
    f[2017] = np.inf
    with pytest.raises(ValueError, match=r"forces\[2017\] is not finite: inf"):
        core.resample_forces(f)


@pytest.mark.parametrize("kind", KINDS)
@pytest.mark.parametrize("n", [1, 2, 100, 1000, 5000])
def test_penalties_and_score_match_numpy(rng, kind, n) -> None:
    f = rng.uniform(0.0, 30.0, size=n)
    p = core.penalties(f, kind)
    np.testing.assert_allclose(p, ref_penalties(f, kind), rtol=1e-9, atol=1e-9)
    assert core.score(f, kind) == pytest.approx(-ref_penalties(f, kind).mean(), rel=1e-9, abs=1e-9)


def test_peak_mean_variance_score_is_minus_peak_mean_variance(rng) -> None:
    f = rng.uniform(0.0, 10.0, size=1000)
    assert core.score(f, "peak_mean_variance") == pytest.approx(-f.max() * f.mean() * f.var())


def test_score_errors_name_the_input() -> None:
    with pytest.raises(ValueError, match=r"kind must be .*got 'sum'"):
        core.score(np.ones(3), "sum")
    with pytest.raises(ValueError, match=r"forces is empty"):
        core.penalties(np.zeros(0), "variance")
    with pytest.raises(ValueError, match=r"forces\[1\] is not finite: nan"):
        core.score(np.array([1.0, np.nan]), "squared")


@pytest.mark.parametrize(("n_r", "n_p"), [(1000, 10), (1000, 6), (37, 4)])
def test_mutation_weights_match_numpy(rng, n_r, n_p) -> None:
    p = rng.uniform(0.0, 5.0, size=n_r)
    h = core.mutation_half_width(n_r, n_p)
    assert h == n_r // (2 * n_p)
    times = np.linspace(0.0, 12.0, n_p)
    centres = np.array([core.waypoint_sample_index(t, 12.0, n_r) for t in times])
    # The equal bin (DESIGN §7) holding each time; the end time is in the last bin.
    np.testing.assert_array_equal(
        centres, np.minimum(np.floor(times / 12.0 * n_r + 1e-9), n_r - 1).astype(int)
    )
    w = core.mutation_weights(p, centres, h)
    np.testing.assert_allclose(w, ref_weights(p, centres, h), rtol=1e-12)
    np.testing.assert_allclose(core.mutation_probabilities(w), w / w.sum(), rtol=1e-12)


def test_equidistant_waypoints_are_at_the_thesis_samples() -> None:
    # Thesis (5.2): waypoint i of N_p at constant speed is centred on sample i·⌊N_r/N_p⌋.
    for n_p in (4, 5, 8, 10, 20):
        centres = [core.waypoint_sample_index(12.0 * i / n_p, 12.0, 1000) for i in range(n_p)]
        assert centres == [i * (1000 // n_p) for i in range(n_p)], n_p
    assert core.waypoint_sample_index(12.0, 12.0, 1000) == 999


def test_mutation_weights_accept_any_integer_centres() -> None:
    p = np.arange(10.0)
    for centres in ([0, 9], np.array([0, 9], dtype=np.uint16), np.array([0, 9], dtype=np.int64)):
        np.testing.assert_array_equal(core.mutation_weights(p, centres, 1), [1.0, 17.0])
    assert core.mutation_weights(p, [], 1).shape == (0,)


def test_mutation_errors_name_the_input() -> None:
    p = np.ones(10)
    with pytest.raises(ValueError, match=r"centres\[1\] = 10 is not a sample index in \[0, 10\)"):
        core.mutation_weights(p, [2, 10], 1)
    with pytest.raises(ValueError, match=r"centres\[0\] = 1099511627776"):
        core.mutation_weights(p, [2**40], 1)
    with pytest.raises(ValueError, match=r"centres must be integer sample indices, got dtype"):
        core.mutation_weights(p, [1.5], 1)
    with pytest.raises(ValueError, match=r"half_width must be >= 0 samples, got -2"):
        core.mutation_weights(p, [1], -2)
    with pytest.raises(ValueError, match=r"weights\[2\] must be finite and >= 0, got -1"):
        core.mutation_probabilities(np.array([1.0, 2.0, -1.0]))
    with pytest.raises(ValueError, match=r"weights is empty"):
        core.mutation_probabilities(np.zeros(0))
    with pytest.raises(ValueError, match=r"t_i = 13 s is outside"):
        core.waypoint_sample_index(13.0, 12.0, 1000)
    with pytest.raises(ValueError, match=r"n_points must be > 0, got 0"):
        core.mutation_half_width(1000, 0)


def test_all_zero_weights_give_uniform_probabilities() -> None:
    np.testing.assert_array_equal(core.mutation_probabilities(np.zeros(4)), np.full(4, 0.25))


def test_every_force_function_documents_units() -> None:
    for name in ["contact_force", "contact_force_vector", "resample_forces", "penalties", "score"]:
        assert "[N]" in getattr(core, name).__doc__, name
    assert "sensor frame" in core.contact_force.__doc__
    assert "[samples]" in core.mutation_weights.__doc__
