"""Cell-grid neighbour search (core/neighbours.py) equals the dense one; overflow is counted."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from swarm_bench.core import neighbours as nb

L, R, K, CAP = 8.0, 1.0, 6, 24


def _both(q, t, active=None, exclude_self=False, radius=R, cap=CAP):
    """(grid, dense) results, each vmapped over the leading batch axis and jitted."""
    def grid(q, t, a):
        return nb.knn_grid(q, t, radius, K, world_size=L, cell_capacity=cap, target_active=a,
                           exclude_self=exclude_self)

    def dense(q, t, a):
        return nb.knn_dense(q, t, radius, K, target_active=a, exclude_self=exclude_self)

    if active is None:
        active = jnp.ones(t.shape[:2], bool)
    return jax.jit(jax.vmap(grid))(q, t, active), jax.jit(jax.vmap(dense))(q, t, active)


def _assert_same(g, d):
    np.testing.assert_array_equal(g.index, d.index)
    np.testing.assert_array_equal(g.distance, d.distance)
    np.testing.assert_array_equal(g.count, d.count)
    assert int(jnp.max(g.overflow)) == 0


def test_random_states_equal_dense():
    rng = np.random.default_rng(0)
    q = jnp.asarray(rng.uniform(0, L, (4, 60, 2)), jnp.float32)
    t = jnp.asarray(rng.uniform(0, L, (4, 90, 2)), jnp.float32)
    active = jnp.asarray(rng.uniform(size=(4, 90)) < 0.8)
    g, d = _both(q, t, active)
    _assert_same(g, d)
    assert int(jnp.sum(d.count > K)) > 0 and int(jnp.sum(d.count == 0)) > 0   # both ends exercised
    assert not np.any(np.isin(np.asarray(g.index), np.flatnonzero(~np.asarray(active[0])))[0])
    # Same set: self excluded, sorted nearest first, padding -1 / inf.
    g, d = _both(q, q, exclude_self=True)
    _assert_same(g, d)
    assert not np.any(np.asarray(g.index) == np.arange(60)[None, :, None])
    dist = np.asarray(g.distance)
    np.testing.assert_array_equal(np.sort(dist, axis=-1), dist)
    np.testing.assert_array_equal(np.asarray(g.index) < 0, np.isinf(dist))


def test_clustered_states_with_ties_and_boundaries_equal_dense():
    rng = np.random.default_rng(1)
    centres = rng.uniform(0, L, (3, 2))
    # Three tight clusters with exact duplicates (ties broken by index), points on cell
    # borders and the arena's corners, and pairs at exactly the radius.
    pts = np.concatenate([
        np.repeat(centres, 6, axis=0),
        centres[rng.integers(0, 3, 20)] + rng.normal(0, 0.05, (20, 2)),
        [[1.0, 1.0], [2.0, 1.0], [1.0, 2.0], [0.0, 0.0], [L, L], [L, 0.0], [3.0, 3.0], [3.0, 4.0]],
    ]).clip(0, L)
    p = jnp.asarray(pts[None], jnp.float32)
    g, d = _both(p, p, exclude_self=True)
    _assert_same(g, d)
    i = 18 + 20   # (1, 1) and (2, 1) are exactly one radius apart: inside
    assert i + 1 in np.asarray(g.index[0, i]).tolist()
    assert int(d.count.max()) > K


def test_overflow_is_counted_not_silent():
    # 10 targets in one cell (10 targets: 7 x 7 cells of 8/7 m), capacity 3: 7 cannot be
    # listed and say so.
    assert nb.grid_shape(R, L, 10) == (7, L / 7)
    t = jnp.asarray(np.full((1, 10, 2), 4.6) + np.linspace(0, 0.15, 10)[None, :, None], jnp.float32)
    q = jnp.asarray([[[4.6, 4.6]]], jnp.float32)
    g, d = _both(q, t, cap=3)
    assert int(g.overflow[0]) == 7
    assert int(d.count[0, 0]) == 10 and int(g.count[0, 0]) == 3
    # Inactive targets take no slot, so they cannot overflow.
    active = jnp.asarray(np.arange(10) < 3)[None]
    g, d = _both(q, t, active, cap=3)
    _assert_same(g, d)


def test_negative_radius_finds_nobody_and_auto_picks_by_size():
    p = jnp.zeros((5, 2))
    for fn in (lambda: nb.knn_grid(p, p, -1.0, 2, world_size=L, cell_capacity=4),
               lambda: nb.knn_dense(p, p, -1.0, 2)):
        res = fn()
        assert res.index.shape == (5, 2) and bool(jnp.all(res.index == -1)) and int(res.count.sum()) == 0
    with pytest.raises(ValueError, match="unknown neighbour search"):
        nb.knn(p, p, 1.0, 2, world_size=L, cell_capacity=4, method="kd")
    side, cell = nb.grid_shape(1.0, 8.0, 100)
    assert side == 8 and cell == 1.0
    side, cell = nb.grid_shape(0.01, 1000.0, 10)     # tiny radius, huge world: cells capped
    assert side * side <= 4 * 10 + 16 and cell >= 0.01
