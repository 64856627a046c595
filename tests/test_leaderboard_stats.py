"""Suite-level statistics of swarm_bench.stats (leaderboard) against rliable and closed forms.

Point estimates must equal rliable's to floating-point precision. Bootstrap intervals use
different random streams (rliable draws from NumPy's global RandomState through arch; we
draw from ``default_rng``), so they are compared within a Monte-Carlo tolerance:

    The standard error of a bootstrap q-quantile estimated from B replicates is about
    sqrt(q (1 - q) / B) / f(x_q), f the density of the bootstrap distribution. For a
    near-normal bootstrap distribution with sd s, f(x_q) = phi(1.96) / s = 0.0584 / s at
    q = 0.025, and the 95% interval is 3.92 s wide, so the SE is
    0.0378 s = 0.0096 x width for B = 5000 (rliable side, kept small because arch calls the
    statistic once per replicate in Python) and 0.0030 x width for B = 50000 (our side).
    The difference of the two estimates has SE ~ 0.0101 x width; the tolerance
    ``0.06 x width`` is ~6 SE, leaving room for skewed (less dense) tails. Statistics that
    live on a lattice (the profile: multiples of 1 / (n_runs n_tasks)) can land on
    neighbouring atoms, so one lattice step is added there. The rliable side is seeded
    (``np.random.seed``), so the test is deterministic, not flaky.
"""

import numpy as np
import pytest
from rliable import library as rly
from rliable import metrics as rly_metrics
from scipy import stats as sps

from swarm_bench import stats

OURS_BOOT = 50_000
RLY_BOOT = 5_000
REL_TOL = 0.06  # of the interval width, see the module docstring


def _data(seed, n_runs=10, n_tasks=4, shift=0.0):
    rng = np.random.default_rng(seed)
    task_effect = rng.normal(size=(1, n_tasks))
    return task_effect + shift + rng.standard_t(df=5, size=(n_runs, n_tasks))


def _assert_close_interval(ours, theirs, lattice=0.0):
    ours, theirs = np.asarray(ours, float), np.asarray(theirs, float)
    width = np.maximum(theirs[..., 1] - theirs[..., 0], 1e-12)
    tol = REL_TOL * width + lattice
    np.testing.assert_array_less(np.abs(ours - theirs), np.broadcast_to(tol[..., None] + 1e-12, ours.shape))


# ----------------------------------------------------------------- point estimates


def test_normalise_affine_and_fixed_anchors():
    assert stats.normalise(-23.7, -23.7, 74.9) == 0.0
    assert stats.normalise(74.9, -23.7, 74.9) == pytest.approx(1.0, abs=1e-15)
    x = np.array([[0.0, 10.0], [20.0, 30.0]])
    np.testing.assert_allclose(stats.normalise(x, 10.0, 30.0), [[-0.5, 0.0], [0.5, 1.0]])
    # A reference below random flips the sign consistently (lower is then better).
    assert stats.normalise(5.0, 10.0, 0.0) == pytest.approx(0.5)
    with pytest.raises(ValueError, match="equals random_score"):
        stats.normalise(1.0, 2.0, 2.0)
    with pytest.raises(ValueError, match="finite"):
        stats.normalise(1.0, float("nan"), 2.0)


@pytest.mark.parametrize("shape", [(1, 1), (3, 1), (5, 3), (10, 4), (7, 13)])
def test_aggregate_iqm_equals_rliable(shape):
    x = np.random.default_rng(sum(shape)).normal(size=shape) ** 3
    assert stats.aggregate_iqm(x) == pytest.approx(rly_metrics.aggregate_iqm(x), rel=1e-12, abs=1e-12)
    np.testing.assert_allclose(stats.per_task_iqm(x), sps.trim_mean(x, 0.25, axis=0), rtol=1e-12, atol=1e-12)


def test_aggregate_iqm_closed_form():
    # 3 runs x 4 tasks = 12 values 0..11: drop 3 at each end -> mean(3..8) = 5.5.
    x = np.arange(12.0).reshape(3, 4)
    assert stats.aggregate_iqm(x) == 5.5
    # Outliers in the outer quartiles do not move the IQM.
    y = x.copy()
    y[0, 0], y[2, 3] = -1e9, 1e9
    assert stats.aggregate_iqm(y) == 5.5
    # Per task (3 runs): nothing trimmed (floor(0.75) = 0) -> column means.
    np.testing.assert_array_equal(stats.per_task_iqm(x), x.mean(axis=0))


@pytest.mark.parametrize("seed", range(6))
def test_probability_of_improvement_equals_rliable(seed):
    rng = np.random.default_rng(seed)
    n_x, n_y, n_t = rng.integers(2, 9, size=3)
    x = rng.normal(size=(n_x, n_t))
    y = rng.normal(size=(n_y, n_t)) + 0.3
    if seed % 2:  # include ties (rounded scores) in half the cases
        x, y = np.round(x, 0), np.round(y, 0)
    ours = stats.average_probability_of_improvement(x, y)
    assert ours == pytest.approx(float(rly_metrics.probability_of_improvement(x, y)), rel=1e-12, abs=1e-12)
    # Symmetry of the Mann-Whitney formulation: P(X > Y) + P(Y > X) = 1.
    assert ours + stats.average_probability_of_improvement(y, x) == pytest.approx(1.0, abs=1e-12)


def test_probability_of_improvement_closed_forms():
    lo = np.zeros((5, 3))
    hi = np.ones((4, 3))
    assert stats.average_probability_of_improvement(hi, lo) == 1.0
    assert stats.average_probability_of_improvement(lo, hi) == 0.0
    assert stats.average_probability_of_improvement(lo, lo) == 0.5
    # Task 0 fully better, task 1 fully worse -> mean 0.5; task-wise hand value:
    x = np.array([[1.0, 0.0], [3.0, 2.0]])
    y = np.array([[0.0, 1.0], [2.0, 3.0]])
    # task 0: pairs (1>0, 1<2, 3>0, 3>2) -> 3/4; task 1: (0<1, 0<3, 2>1, 2<3) -> 1/4.
    assert stats.average_probability_of_improvement(x, y) == pytest.approx(0.5)
    assert stats.average_probability_of_improvement(x[:, :1], y[:, :1]) == pytest.approx(0.75)
    with pytest.raises(ValueError, match="tasks"):
        stats.average_probability_of_improvement(np.zeros((3, 2)), np.zeros((3, 3)))


def test_performance_profile_equals_rliable_and_step_function():
    x = _data(3)
    taus = np.linspace(-3, 3, 25)
    np.testing.assert_allclose(stats.performance_profile(x, taus),
                               rly.score_distributions(x, taus), rtol=0, atol=1e-15)
    # A constant score c: the profile is 1 for tau < c and 0 for tau >= c (strict ">").
    c = np.full((5, 3), 0.7)
    prof = stats.performance_profile(c, [0.0, 0.69, 0.7, 0.71, 2.0])
    np.testing.assert_array_equal(prof, [1.0, 1.0, 0.0, 0.0, 0.0])
    # Its bands collapse onto the step (every resample is the same constant).
    band = stats.performance_profile_ci(c, [0.69, 0.7], n_boot=50)
    assert band["low"] == band["high"] == band["profile"] == [1.0, 0.0]


# ----------------------------------------------------------------- intervals vs rliable


def test_aggregate_iqm_interval_matches_rliable():
    x = _data(11)
    ours = stats.aggregate_iqm_ci(x, n_boot=OURS_BOOT, seed=5)
    np.random.seed(1234)  # rliable/arch draw from the global RandomState
    point, ci = rly.get_interval_estimates(
        {"a": x}, lambda s: np.array([rly_metrics.aggregate_iqm(s)]), reps=RLY_BOOT)
    assert ours["iqm"] == pytest.approx(float(point["a"][0]), rel=1e-12)
    _assert_close_interval([ours["ci"]], [ci["a"][:, 0]])
    # Per-task intervals: the stratified bootstrap restricted to one task is the ordinary
    # run bootstrap of that column.
    for m in range(x.shape[1]):
        np.random.seed(100 + m)
        _, ci_m = rly.get_interval_estimates(
            {"a": x[:, m:m + 1]}, lambda s: np.array([stats.aggregate_iqm(s)]), reps=RLY_BOOT)
        _assert_close_interval([ours["task_ci"][m]], [ci_m["a"][:, 0]])
    assert ours["ci"][0] < ours["iqm"] < ours["ci"][1]


def test_probability_of_improvement_interval_matches_rliable():
    x, y = _data(21, n_runs=8), _data(22, n_runs=6, shift=0.5)
    ours = stats.average_probability_of_improvement_ci(x, y, n_boot=OURS_BOOT, seed=2)
    np.random.seed(4321)
    # rliable's StratifiedIndependentBootstrap with the statistic proven equal to rliable's
    # metric above (rliable's own metric calls scipy per task per replicate: ~20 s here).
    point, ci = rly.get_interval_estimates(
        {"a": [x, y]}, lambda a, b: np.array([stats.average_probability_of_improvement(a, b)]),
        reps=2 * RLY_BOOT)
    assert ours["p"] == pytest.approx(float(rly_metrics.probability_of_improvement(x, y)), rel=1e-12)
    assert ours["p"] == pytest.approx(float(point["a"][0]), rel=1e-12)
    _assert_close_interval([ours["ci"]], [ci["a"][:, 0]], lattice=1.0 / (8 * 6 * 4))


def test_performance_profile_bands_match_rliable():
    x = _data(31, n_runs=20, n_tasks=5)
    taus = np.linspace(-2.0, 2.0, 9)
    ours = stats.performance_profile_ci(x, taus, n_boot=OURS_BOOT, seed=3)
    np.random.seed(999)
    prof, bands = rly.create_performance_profile({"a": x}, taus, reps=RLY_BOOT)
    np.testing.assert_allclose(ours["profile"], prof["a"], atol=1e-15)
    theirs = np.stack([bands["a"][0], bands["a"][1]], axis=-1)
    mine = np.stack([ours["low"], ours["high"]], axis=-1)
    _assert_close_interval(mine, theirs, lattice=1.0 / x.size)


# ----------------------------------------------------------------- determinism, errors


def test_intervals_deterministic_for_seed():
    x, y = _data(41), _data(42, n_runs=7)
    taus = [-1.0, 0.0, 1.0]
    assert stats.aggregate_iqm_ci(x, n_boot=500, seed=7) == stats.aggregate_iqm_ci(x, n_boot=500, seed=7)
    assert (stats.average_probability_of_improvement_ci(x, y, n_boot=500, seed=7)
            == stats.average_probability_of_improvement_ci(x, y, n_boot=500, seed=7))
    assert (stats.performance_profile_ci(x, taus, n_boot=500, seed=7)
            == stats.performance_profile_ci(x, taus, n_boot=500, seed=7))
    other_seed = stats.aggregate_iqm_ci(x, n_boot=500, seed=8)
    assert stats.aggregate_iqm_ci(x, n_boot=500, seed=7)["ci"] != other_seed["ci"]


def test_interval_independent_of_chunking(monkeypatch):
    # The chunked replicate loop must draw the same stream as one big batch.
    x = _data(51)
    whole = stats.aggregate_iqm_ci(x, n_boot=999, seed=1)
    monkeypatch.setattr(stats, "_CHUNK_ELEMENTS", 40 * 7)  # 7 replicates per chunk
    assert stats.aggregate_iqm_ci(x, n_boot=999, seed=1) == whole


def test_stratified_indices_stay_within_task():
    # Every resampled value of column m must come from column m of the original.
    x = np.arange(12.0).reshape(4, 3) * 10 + np.arange(3)  # column m values end in digit m
    idx = stats.stratified_bootstrap_indices(np.random.default_rng(0), 4, 3, 200)
    sample = x[idx, np.arange(3)]
    np.testing.assert_array_equal(sample % 10, np.broadcast_to(np.arange(3), sample.shape))


def test_bad_inputs_raise_clear_errors():
    with pytest.raises(ValueError, match="2-D"):
        stats.aggregate_iqm(np.zeros(5))
    with pytest.raises(ValueError, match="NaN"):
        stats.aggregate_iqm([[1.0, np.nan]])
    with pytest.raises(ValueError, match="alpha"):
        stats.aggregate_iqm_ci(np.zeros((3, 2)), alpha=1.5)
    with pytest.raises(ValueError, match="n_boot"):
        stats.performance_profile_ci(np.zeros((3, 2)), [0.0], n_boot=0)
    with pytest.raises(ValueError, match="taus"):
        stats.performance_profile(np.zeros((3, 2)), [])
