"""Tests of swarm_bench.stats against closed forms, scipy and simulation."""

import numpy as np
import pytest
from scipy import stats as sps

from swarm_bench import stats


@pytest.mark.parametrize("n", [1, 2, 3, 4, 5, 7, 8, 10, 13, 100, 101])
def test_iqm_equals_scipy_trim_mean(n):
    x = np.random.default_rng(n).normal(size=n) ** 3  # skewed, heavy tails
    assert stats.iqm(x) == pytest.approx(sps.trim_mean(x, 0.25), rel=1e-12, abs=1e-12)


def test_iqm_hand_values_and_axis():
    # n = 8: drop 2 at each end -> mean of the middle four.
    assert stats.iqm([100, 1, 2, 3, 4, 5, 6, -100]) == pytest.approx(3.5)
    # n = 3: floor(0.75) = 0 dropped -> plain mean.
    assert stats.iqm([0.0, 0.0, 9.0]) == pytest.approx(3.0)
    m = np.random.default_rng(0).normal(size=(6, 9))
    np.testing.assert_allclose(stats.iqm(m, axis=-1), sps.trim_mean(m, 0.25, axis=-1))
    with pytest.raises(ValueError, match="empty"):
        stats.iqm([])


def test_bootstrap_deterministic_for_seed_and_changes_with_seed():
    data = np.random.default_rng(1).normal(size=(4, 30))
    a = stats.bootstrap_ci(data, seed=3)
    b = stats.bootstrap_ci(data, seed=3)
    c = stats.bootstrap_ci(data, seed=4)
    assert a == b
    assert a != c
    assert a[0] < data.mean() < a[1]


def test_ci_shrinks_with_more_data():
    rng = np.random.default_rng(2)
    # Seed effect + episode noise; 4x the seeds and episodes -> about half the width.
    def sample(n_seeds, n_ep):
        return rng.normal(size=(n_seeds, 1)) + rng.normal(size=(n_seeds, n_ep))

    small = stats.bootstrap_ci(sample(4, 20), n_boot=1000)
    large = stats.bootstrap_ci(sample(64, 80), n_boot=1000)
    w_small, w_large = small[1] - small[0], large[1] - large[0]
    assert w_large < 0.5 * w_small


def _coverage(n_exp, n_seeds, n_ep, seed_sd, seed):
    rng = np.random.default_rng(seed)
    hits = 0
    for k in range(n_exp):
        data = 5.0 + seed_sd * rng.normal(size=(n_seeds, 1)) + rng.normal(size=(n_seeds, n_ep))
        lo, hi = stats.bootstrap_ci(data, n_boot=500, seed=k)
        hits += lo <= 5.0 <= hi
    return hits / n_exp


def test_coverage_single_seed_is_nominal():
    # One seed: the two-level bootstrap is the ordinary episode bootstrap.
    cov = _coverage(400, 1, 60, 0.0, seed=10)
    assert 0.9 <= cov <= 0.99


def test_coverage_with_seed_effects_is_nominal():
    # Seed-to-seed variation dominates (the usual RL case): close to 95%. With few seeds
    # the percentile interval is too narrow (factor (S-1)/S and normal-vs-t quantiles), so
    # 30 seeds keep the check away from the 0.9 edge.
    cov = _coverage(400, 30, 10, 1.0, seed=11)
    assert 0.9 <= cov <= 0.99


def test_coverage_iid_is_conservative():
    # No seed effect: episode noise is counted at both levels -> wider than nominal.
    cov = _coverage(400, 8, 20, 0.0, seed=12)
    assert cov >= 0.95


def test_ragged_seeds_and_resample_seeds_only():
    rng = np.random.default_rng(5)
    ragged = [rng.normal(size=10), rng.normal(size=25) + 1.0, rng.normal(size=17)]
    lo, hi = stats.bootstrap_ci(ragged, n_boot=300, seed=0)
    pooled = np.concatenate(ragged)
    assert lo < pooled.mean() < hi
    assert stats.bootstrap_ci(ragged, n_boot=300, seed=0) == (lo, hi)
    # Only seeds resampled and all seeds identical -> zero-width interval.
    same = np.tile(rng.normal(size=12), (5, 1))
    lo2, hi2 = stats.bootstrap_ci(same, resample_episodes=False, n_boot=200)
    assert lo2 == pytest.approx(same.mean()) and hi2 == pytest.approx(same.mean())


def test_iqm_interval_and_summarise():
    rng = np.random.default_rng(6)
    data = {2: rng.normal(size=40), 0: rng.normal(size=40) + 0.5, 1: rng.normal(size=40)}
    s = stats.summarise(data, n_boot=400, seed=1)
    pooled = np.concatenate([data[0], data[1], data[2]])
    assert s["mean"] == pytest.approx(pooled.mean())
    assert s["iqm"] == pytest.approx(sps.trim_mean(pooled, 0.25))
    assert s["std"] == pytest.approx(pooled.std())
    assert s["seed_std"] == pytest.approx(np.std([data[k].mean() for k in range(3)], ddof=1))
    assert s["n_seeds"] == 3 and s["n_episodes"] == 120
    assert s["ci95"][0] < s["mean"] < s["ci95"][1]
    assert s["iqm_ci95"][0] < s["iqm"] < s["iqm_ci95"][1]
    assert s == stats.summarise(data, n_boot=400, seed=1)


def test_probability_of_improvement_closed_form():
    # Scores per seed: x = {1, 3}, y = {2, 2, 0}: pairs with x > y: (1,0), (3,2), (3,2), (3,0) = 4/6.
    assert stats.probability_of_improvement([1.0, 3.0], [2.0, 2.0, 0.0]) == pytest.approx(4 / 6)
    # Ties count one half; per-seed arrays are reduced to their means.
    assert stats.probability_of_improvement([np.array([0.0, 2.0])], [[1.0]]) == pytest.approx(0.5)
    x, y = [5.0, 6.0, 7.0], [1.0, 2.0]
    assert stats.probability_of_improvement(x, y) == 1.0
    assert stats.probability_of_improvement(y, x) == 0.0
    # Agrees with the Mann-Whitney U statistic.
    rng = np.random.default_rng(0)
    a, b = rng.normal(size=9), rng.normal(size=7) + 0.3
    u = sps.mannwhitneyu(a, b).statistic
    assert stats.probability_of_improvement(list(a), list(b)) == pytest.approx(u / (9 * 7))


def test_bad_input():
    with pytest.raises(ValueError, match="one array per seed"):
        stats.bootstrap_ci(np.zeros(5))
    with pytest.raises(ValueError, match="empty"):
        stats.summarise([])
    with pytest.raises(ValueError, match="no episodes"):
        stats.summarise([np.zeros(3), np.zeros(0)])
    with pytest.raises(ValueError, match="NaN"):
        stats.summarise([np.array([1.0, np.nan])])
    with pytest.raises(ValueError, match="unknown statistic"):
        stats.bootstrap_ci([np.zeros(3)], stat="median")
    with pytest.raises(ValueError, match="alpha"):
        stats.bootstrap_ci([np.zeros(3)], alpha=1.5)
