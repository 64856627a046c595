"""Categorical grid beliefs: random-walk kernel, count-once pooling, evidence, features."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from swarm_bench.belief import categorical as C


@pytest.mark.parametrize("moves, inside, edge, corner", [(9, 1 / 9, 1 / 6, 1 / 4), (5, 1 / 5, 1 / 4, 1 / 3)])
def test_kernel_weights(moves, inside, edge, corner):
    g = 5
    for cell, w in (((2, 2), inside), ((0, 2), edge), ((4, 0), corner)):
        p = np.zeros(g * g, np.float32)
        p[cell[0] * g + cell[1]] = 1.0
        out = np.asarray(C.random_walk(jnp.asarray(p), g, moves)).reshape(g, g)
        nz = out[out > 0]
        np.testing.assert_allclose(nz, w, rtol=1e-6)
        assert out[cell] == pytest.approx(w)                       # stay is one of the moves
        assert np.isclose(out.sum(), 1.0)
    # Static kernel: identity.
    p = np.random.default_rng(0).dirichlet(np.ones(g * g)).astype(np.float32)
    np.testing.assert_allclose(np.asarray(C.random_walk(jnp.asarray(p), g, 1)), p, rtol=1e-6)


def test_kernel_matches_dense_matrix_and_conserves_mass():
    g = 4
    p = np.random.default_rng(1).dirichlet(np.ones(g * g), size=(3, 2)).astype(np.float32)
    for moves in (5, 9):
        t = C.transition_matrix(g, moves)
        np.testing.assert_allclose(t.sum(1), 1.0)
        out = np.asarray(C.random_walk(jnp.asarray(p), g, moves))
        np.testing.assert_allclose(out, p @ t, atol=1e-6)
        np.testing.assert_allclose(out.sum(-1), 1.0, atol=1e-6)


def _rand_belief(rng, n, e, g):
    prob = rng.dirichlet(np.ones(g * g) * 0.5, size=(n, e))
    prob[prob < 0.01] = 0.0
    prob /= prob.sum(-1, keepdims=True)
    return C.CategoricalBelief(jnp.asarray(prob, jnp.float32),
                               jnp.asarray(rng.uniform(0, 0.4, (n, e)), jnp.float32),
                               jnp.asarray(rng.uniform(size=(n, e)) < 0.5))


def test_self_merge_is_noop_and_uniform_merge_is_neutral():
    rng = np.random.default_rng(2)
    one = _rand_belief(rng, 1, 3, 4)
    both = jax.tree.map(lambda x: jnp.concatenate([x, x]), one)
    comps = jnp.zeros(2, jnp.int32)
    for prev in (jnp.array([0, 0], jnp.int32), jnp.array([0, 1], jnp.int32)):
        out = C.pool(both, comps, prev)
        np.testing.assert_allclose(np.asarray(out.prob), np.asarray(both.prob), atol=1e-5)
        np.testing.assert_allclose(np.asarray(out.caught), np.asarray(both.caught), atol=1e-5)
    # A distinct group holding only the uniform prior (no information) changes nothing.
    uni = C.prior(1, 3, 4)
    uni = uni.replace(caught=one.caught, value_known=one.value_known)
    mix = jax.tree.map(lambda a, b: jnp.concatenate([a, b]), one, uni)
    out = C.pool(mix, comps, jnp.array([0, 1], jnp.int32))
    np.testing.assert_allclose(np.asarray(out.prob[0]), np.asarray(one.prob[0]), atol=1e-5)


def test_pool_keeps_support_intersection_and_is_order_free():
    rng = np.random.default_rng(3)
    b = _rand_belief(rng, 3, 2, 4)
    comps, prev = jnp.zeros(3, jnp.int32), jnp.array([0, 1, 2], jnp.int32)
    out = C.pool(b, comps, prev)
    support = np.all(np.asarray(b.prob) > 0, axis=0)
    got = np.asarray(out.prob[0]) > 0
    np.testing.assert_array_equal(got, support)
    perm = np.array([2, 0, 1])
    outp = C.pool(jax.tree.map(lambda x: x[perm], b), comps, jnp.array([0, 1, 2], jnp.int32))
    np.testing.assert_allclose(np.asarray(outp.prob[0]), np.asarray(out.prob[0]), atol=1e-5)


def _step(pred, pos, comps, prev, entity, seen, g=5, r=1):
    n, e = seen.shape
    return C.filter_step(pred, components=comps, prev_components=prev, agent_pos=pos, entity_pos=entity,
                         seen=seen, witnessed_caught=jnp.zeros((n, e), bool),
                         is_target=jnp.array([False] * n + [True] * (e - n)), obs_radius=float(r),
                         grid_size=g)


def test_permanent_contact_equals_centralised_masks():
    """Two agents always in contact end with normalise(prediction * both view masks)."""
    g, steps = 6, 12
    rng = np.random.default_rng(4)
    b = C.prior(2, 3, g)
    prev = jnp.arange(2, dtype=jnp.int32)
    comps = jnp.zeros(2, jnp.int32)
    ref = np.full(g * g, 1.0 / (g * g))
    mouse = jnp.array([[5.0, 5.0]])
    step = jax.jit(_step, static_argnames=("g", "r"))
    for t in range(steps):
        pos = jnp.asarray(rng.integers(0, 3, size=(2, 2)), jnp.float32)   # mouse at (5,5) never seen
        if t:
            b = C.predict(b, g, 2, 9, 9)
            ref = ref @ C.transition_matrix(g, 9)
        seen = jnp.concatenate([jnp.eye(2, dtype=bool), jnp.zeros((2, 1), bool)], 1)
        b = step(b, pos, comps, prev, jnp.concatenate([pos, mouse]), seen, g=g)
        prev = comps
        mask = ~np.asarray(C.view_mask(pos, g, 1)).any(0)
        ref = ref * mask
        ref = ref / ref.sum()
        for i in range(2):
            np.testing.assert_allclose(np.asarray(b.prob[i, 2]), ref, atol=1e-5)
    assert C.entropy(jnp.asarray(ref)) > 2.0  # the team is not over-confident: mass still spread


def test_sighting_onehot_absence_zeroes_and_deduces_caught():
    g = 4
    b = C.prior(1, 3, g)
    b = b.replace(caught=jnp.array([[0.0, 0.5, 0.0]]))
    pos = jnp.array([[0.0, 0.0]])
    entity = jnp.array([[0.0, 0.0], [3.0, 3.0], [3.0, 3.0]])
    out = _step(b, pos, jnp.zeros(1, jnp.int32), jnp.zeros(1, jnp.int32), entity,
                jnp.array([[True, False, True]]), g=g)
    assert float(out.prob[0, 0, 0]) == pytest.approx(1.0)
    assert float(out.prob[0, 2, 15]) == pytest.approx(1.0) and bool(out.value_known[0, 2])
    view = np.asarray(C.view_mask(pos, g, 1))[0]
    np.testing.assert_allclose(np.asarray(out.prob[0, 1])[view], 0.0)
    np.testing.assert_allclose(np.asarray(out.prob[0, 1])[~view], 1.0 / 12, rtol=1e-5)
    z = 12 / 16
    assert float(out.caught[0, 1]) == pytest.approx(0.5 / (0.5 + 0.5 * z), rel=1e-5)
    # All remaining mass inside the view: the target must have been caught.
    onehot = jnp.zeros((1, 3, 16)).at[0, :, 1].set(1.0)
    out2 = _step(b.replace(prob=onehot), pos, jnp.zeros(1, jnp.int32), jnp.zeros(1, jnp.int32), entity,
                 jnp.array([[True, False, False]]), g=g)
    assert float(out2.caught[0, 1]) == 1.0


def test_crop_recentres_with_zero_padding():
    g = 4
    m = jnp.arange(16, dtype=jnp.float32).reshape(1, 1, 4, 4) + 1.0
    out = np.asarray(C.crop(m, jnp.array([[0.0, 3.0]]), g, 1))[0, 0]
    want = np.array([[0, 0, 0], [3, 4, 0], [7, 8, 0]], np.float32)
    np.testing.assert_array_equal(out, want)
    full = np.asarray(C.crop(m, jnp.array([[2.0, 1.0]]), g, 3))[0, 0]
    assert full[3, 3] == 10.0 and full.sum() == m.sum()


def test_features_sum_mouse_maps_and_metrics():
    g, n = 3, 2
    b = C.prior(n, n + 2, g)
    prob = np.zeros((n, n + 2, 9), np.float32)
    prob[:, 0, 0] = prob[:, 1, 8] = 1.0
    prob[:, 2, 4] = 1.0
    prob[:, 3, 4] = 0.5
    prob[:, 3, 5] = 0.5
    b = b.replace(prob=jnp.asarray(prob), caught=jnp.array([[0, 0, 0, 0.5]] * n, jnp.float32))
    pos = jnp.array([[1.0, 1.0], [0.0, 0.0]])
    others = jnp.array([[1], [0]], jnp.int32)
    f = np.asarray(C.features(b, pos, others, n, g, 1)).reshape(n, 2, 3, 3)
    assert f[0, 0, 2, 2] == 1.0                                   # agent 1 at (2,2), seen from (1,1)
    assert f[0, 1, 1, 1] == pytest.approx(1.25) and f[0, 1, 1, 2] == pytest.approx(0.25)
    truth = jnp.array([[0.0, 0.0], [2.0, 2.0], [1.0, 1.0], [1.0, 2.0]])
    tracked = jnp.array([[False, True, True, True], [True, False, True, True]])
    met = C.metrics(b, truth, tracked, g)
    # agent 0: errors 0 (agent 1), 0 (mouse 2), 0.5 (mouse 3) -> 1/6
    assert float(met["belief_error"][0]) == pytest.approx(0.5 / 3, rel=1e-5)
    assert float(met["belief_nll"][0]) == pytest.approx((np.log(2) + np.log(2)) / 3, rel=1e-5)
    assert float(met["belief_calibration"][0]) == pytest.approx(1.0)
