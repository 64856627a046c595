"""Gaussian beliefs: closed forms, count-once pooling, absence evidence, metrics."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from swarm_bench.belief import gaussian as G
from swarm_bench.belief import gaussian_product


def _spd(rng, k):
    a = rng.normal(size=(k, 2, 2))
    return a @ np.swapaxes(a, 1, 2) + 0.3 * np.eye(2)


def test_product_of_two_1d_closed_form():
    # Diagonal covariances: each axis is the textbook 1-D product.
    m, c = gaussian_product(jnp.array([[0.0, 1.0], [2.0, 5.0]]),
                            jnp.array([np.diag([1.0, 4.0]), np.diag([3.0, 4.0])]))
    # axis 0: var 1 and 3 -> 1/(1+1/3) = 0.75, mean 0.75*(0/1 + 2/3) = 0.5
    np.testing.assert_allclose(np.asarray(c), np.diag([0.75, 2.0]), atol=1e-6)
    np.testing.assert_allclose(np.asarray(m), [0.5, 3.0], atol=1e-6)


def test_product_of_many_matches_information_form_and_density():
    rng = np.random.default_rng(0)
    means, covs = rng.normal(size=(5, 2)), _spd(rng, 5)
    m, c = gaussian_product(jnp.asarray(means), jnp.asarray(covs))
    prec = np.linalg.inv(covs)
    want_c = np.linalg.inv(prec.sum(0))
    want_m = want_c @ np.einsum("kij,kj->i", prec, means)
    np.testing.assert_allclose(np.asarray(c), want_c, rtol=1e-4, atol=1e-6)
    np.testing.assert_allclose(np.asarray(m), want_m, rtol=1e-4, atol=1e-5)
    # The product of densities is proportional to N(m, c): log ratio constant in x.
    xs = rng.normal(size=(4, 2))
    ratio = [sum(float(G.log_pdf(jnp.asarray(x), jnp.asarray(mu), jnp.asarray(s)))
                 for mu, s in zip(means, covs, strict=True))
             - float(G.log_pdf(jnp.asarray(x), m, c)) for x in xs]
    np.testing.assert_allclose(ratio, ratio[0], atol=1e-3)


def test_product_order_free_and_uninformative_factor_is_neutral():
    rng = np.random.default_rng(1)
    means, covs = rng.normal(size=(4, 2)), _spd(rng, 4)
    m1, c1 = gaussian_product(jnp.asarray(means), jnp.asarray(covs))
    perm = [2, 0, 3, 1]
    m2, c2 = gaussian_product(jnp.asarray(means[perm]), jnp.asarray(covs[perm]))
    np.testing.assert_allclose(np.asarray(m1), np.asarray(m2), atol=1e-5)
    np.testing.assert_allclose(np.asarray(c1), np.asarray(c2), atol=1e-5)
    flat_m = np.concatenate([means, [[7.0, -3.0]]])
    flat_c = np.concatenate([covs, [np.eye(2) * 1e9]])
    m3, c3 = gaussian_product(jnp.asarray(flat_m), jnp.asarray(flat_c))
    np.testing.assert_allclose(np.asarray(m3), np.asarray(m1), atol=1e-4)
    np.testing.assert_allclose(np.asarray(c3), np.asarray(c1), atol=1e-4)


def test_weighted_product_is_idempotent_covariance_intersection():
    m, c = gaussian_product(jnp.array([[1.0, 2.0]] * 3), jnp.array([[[2.0, 0.5], [0.5, 1.0]]] * 3),
                            weights=jnp.array([0.2, 0.3, 0.5]))
    np.testing.assert_allclose(np.asarray(m), [1.0, 2.0], atol=1e-5)
    np.testing.assert_allclose(np.asarray(c), [[2.0, 0.5], [0.5, 1.0]], atol=1e-5)


def test_bad_shapes_raise():
    with pytest.raises(ValueError, match="means must be"):
        gaussian_product(jnp.zeros((3, 2)), jnp.zeros((2, 2, 2)))


def _belief(rng, n, e, w=10.0):
    mean = rng.uniform(1, w - 1, size=(n, e, 2))
    cov = np.stack([_spd(rng, e) for _ in range(n)])
    return G.GaussianBelief(jnp.asarray(mean, jnp.float32), jnp.asarray(cov, jnp.float32),
                            jnp.asarray(rng.uniform(0, 0.5, size=(n, e)), jnp.float32))


def test_pool_self_merge_is_noop():
    rng = np.random.default_rng(2)
    one = _belief(rng, 1, 3)
    both = jax.tree.map(lambda x: jnp.concatenate([x, x]), one)
    comps = jnp.array([0, 0], jnp.int32)
    for prev in (jnp.array([0, 0], jnp.int32), jnp.array([0, 1], jnp.int32)):  # shared or not
        out = G.pool(both, comps, prev)
        for a, b in ((out.mean, both.mean), (out.cov, both.cov), (out.caught, both.caught)):
            np.testing.assert_allclose(np.asarray(a), np.asarray(b), rtol=1e-4, atol=1e-5)


def test_pool_is_order_free_and_separate_agents_untouched():
    rng = np.random.default_rng(3)
    b = _belief(rng, 4, 2)
    comps, prev = jnp.array([0, 0, 2, 0], jnp.int32), jnp.array([0, 1, 2, 3], jnp.int32)
    out = G.pool(b, comps, prev)
    np.testing.assert_allclose(np.asarray(out.mean[2]), np.asarray(b.mean[2]), atol=1e-5)
    perm = np.array([3, 2, 0, 1])
    inv = np.argsort(perm)
    # Permuted agents, labels recomputed as "smallest member index" of the new order.
    def relabel(c):
        c = np.asarray(c)[perm]
        return jnp.asarray([int(np.flatnonzero(c == v)[0]) for v in c], jnp.int32)

    bp = jax.tree.map(lambda x: x[perm], b)
    outp = G.pool(bp, relabel(comps), relabel(prev))
    np.testing.assert_allclose(np.asarray(outp.mean)[inv], np.asarray(out.mean), atol=1e-4)
    np.testing.assert_allclose(np.asarray(outp.cov)[inv], np.asarray(out.cov), atol=1e-4)


def test_truncation_matches_monte_carlo():
    rng = np.random.default_rng(4)
    cov = np.array([[1.0, 0.3], [0.3, 0.5]])
    x = rng.multivariate_normal([50, 50], cov, size=200000)
    centre = np.array([50.8, 49.7])
    m, c, z = G.truncate_outside(jnp.array([50.0, 50.0]), jnp.asarray(cov, jnp.float32),
                                 jnp.asarray([centre], jnp.float32), jnp.array([True]), 1.0, 100.0)
    keep = np.linalg.norm(x - centre, axis=1) > 1.0
    assert abs(float(z) - keep.mean()) < 0.05
    np.testing.assert_allclose(np.asarray(m), x[keep].mean(0), atol=0.06)
    np.testing.assert_allclose(np.asarray(c), np.cov(x[keep].T), atol=0.08)
    # Unused disc: exact identity (mass 1, same moments up to the floor).
    m2, c2, z2 = G.truncate_outside(jnp.array([50.0, 50.0]), jnp.asarray(cov, jnp.float32),
                                    jnp.asarray([centre], jnp.float32), jnp.array([False]), 1.0, 100.0)
    assert float(z2) == pytest.approx(1.0)
    np.testing.assert_allclose(np.asarray(m2), [50, 50], atol=1e-4)
    np.testing.assert_allclose(np.asarray(c2), cov, atol=1e-4)


def test_predict_grows_variance_and_keeps_means_in_arena():
    b = G.GaussianBelief(jnp.array([[[-1.0, 12.0], [5.0, 5.0]]]), jnp.broadcast_to(jnp.eye(2), (1, 2, 2, 2)),
                         jnp.zeros((1, 2)))
    p = G.predict(b, jnp.array([0.5, 2.0]), 10.0, hazard=jnp.array([0.0, 0.1]))
    np.testing.assert_allclose(np.asarray(p.mean[0, 0]), [0.0, 10.0])
    # std 1 grows by v/2: (1 + 1)^2 = 4 and (1 + 0.25)^2 = 1.5625
    np.testing.assert_allclose(np.asarray(p.cov[0, 1]), np.eye(2) * 4.0, rtol=1e-6)
    np.testing.assert_allclose(np.asarray(p.cov[0, 0]), np.eye(2) * 1.5625, rtol=1e-6)
    # Anisotropic: growth follows the widest axis (std 2): (2 + 1)^2 - 4 = 5 on both axes.
    b2 = b.replace(cov=jnp.broadcast_to(jnp.diag(jnp.array([4.0, 1.0])), (1, 2, 2, 2)))
    np.testing.assert_allclose(np.asarray(G.predict(b2, jnp.array([2.0, 2.0]), 10.0).cov[0, 0]),
                               np.diag([9.0, 6.0]), rtol=1e-6)
    # k steps from a sighting: std ~ k v / 2 (the reachable disc of radius k v).
    b3 = b.replace(cov=jnp.broadcast_to(jnp.eye(2) * 1e-8, (1, 2, 2, 2)))
    for _ in range(10):
        b3 = G.predict(b3, jnp.array([0.3, 0.3]), 10.0)
    np.testing.assert_allclose(np.asarray(b3.cov[0, 0]), np.eye(2) * 1.5 ** 2, rtol=1e-3)
    np.testing.assert_allclose(np.asarray(p.caught[0]), [0.0, 0.1], atol=1e-7)


def _run_filter(steps, agent_paths, comps_fn, seed=0):
    """Two observers track one mouse that never comes into view; return beliefs per step."""
    n, w, r = agent_paths.shape[1], 20.0, 2.0
    b = G.prior(n, n + 1, w)
    prev = jnp.arange(n, dtype=jnp.int32)
    mouse = jnp.array([[18.0, 18.0]])
    out = []
    step = jax.jit(G.filter_step, static_argnames=("obs_radius", "world_size", "obs_var"))
    for t in range(steps):
        pos = jnp.asarray(agent_paths[t], jnp.float32)
        comps = comps_fn(t)
        b = G.predict(b, jnp.array([0.0] * n + [0.3]), w) if t else b
        seen = jnp.concatenate([jnp.eye(n, dtype=bool), jnp.zeros((n, 1), bool)], 1)
        b = step(b, components=comps, prev_components=prev, agent_pos=pos,
                          entity_pos=jnp.concatenate([pos, mouse]), seen=seen,
                          witnessed_caught=jnp.zeros((n, n + 1), bool),
                          is_target=jnp.array([False] * n + [True]), obs_radius=r, world_size=w,
                          obs_var=1e-4)
        prev = comps
        out.append(b)
    return out


def test_permanent_contact_equals_centralised_filter_and_does_not_collapse():
    rng = np.random.default_rng(5)
    steps = 25
    paths = np.cumsum(rng.normal(0, 0.5, size=(steps, 2, 2)), 0) + np.array([[4.0, 5.0], [6.0, 4.0]])
    paths = np.clip(paths, 1, 12)
    team = _run_filter(steps, paths, lambda t: jnp.array([0, 0], jnp.int32))
    # Centralised reference: one filter whose "agent" owns both discs every step.
    w, r = 20.0, 2.0
    mean, cov = jnp.full((2,), 10.0), jnp.eye(2) * (w * w / 12)
    grow = lambda c: G.predict(G.GaussianBelief(mean[None, None], c[None, None], jnp.zeros((1, 1))),
                               jnp.array([0.3]), w).cov[0, 0]
    trunc = jax.jit(G.truncate_outside, static_argnames=("radius", "world_size"))
    for t in range(steps):
        if t:
            cov = grow(cov)
        mean, cov, _ = trunc(mean, cov, jnp.asarray(paths[t], jnp.float32),
                                          jnp.array([True, True]), r, w)
    for i in range(2):
        np.testing.assert_allclose(np.asarray(team[-1].mean[i, 2]), np.asarray(mean), atol=1e-3)
        np.testing.assert_allclose(np.asarray(team[-1].cov[i, 2]), np.asarray(cov), rtol=1e-3, atol=1e-4)
    # The variance stays at the level the evidence justifies (never collapses by repetition).
    assert float(jnp.linalg.det(team[-1].cov[0, 2])) > 1.0
    # A naive product of the two members' posteriors every step would halve it each merge.
    naive = gaussian_product(team[-1].mean[:, 2], team[-1].cov[:, 2])[1]
    assert float(jnp.linalg.det(naive)) < 0.3 * float(jnp.linalg.det(team[-1].cov[0, 2]))


def test_filter_sighting_collapses_and_absence_raises_caught():
    n = 1
    b = G.GaussianBelief(jnp.array([[[5.0, 5.0], [5.0, 5.0]]]),
                         jnp.broadcast_to(jnp.eye(2) * 0.25, (1, 2, 2, 2)), jnp.array([[0.0, 0.5]]))
    pos = jnp.array([[5.0, 5.0]])
    out = G.filter_step(b, components=jnp.zeros(n, jnp.int32), prev_components=jnp.zeros(n, jnp.int32),
                        agent_pos=pos, entity_pos=jnp.array([[5.0, 5.0], [9.0, 9.0]]),
                        seen=jnp.array([[True, False]]), witnessed_caught=jnp.zeros((1, 2), bool),
                        is_target=jnp.array([False, True]), obs_radius=1.0, world_size=20.0, obs_var=1e-4)
    np.testing.assert_allclose(np.asarray(out.cov[0, 0]), np.eye(2) * 1e-4, atol=1e-7)
    # Mouse belief N(5, 0.25 I), disc of radius 1 = 2 sigma on its mean: the chance it is
    # outside is exp(-2), so Bayes gives caught = 0.5 / (0.5 + 0.5 exp(-2)) = 0.881.
    _, _, z = G.truncate_outside(b.mean[0, 1], b.cov[0, 1], pos, jnp.array([True]), 1.0, 20.0)
    assert float(out.caught[0, 1]) == pytest.approx(0.5 / (0.5 + 0.5 * float(z)), rel=1e-4)
    assert float(out.caught[0, 1]) == pytest.approx(1.0 / (1.0 + np.exp(-2.0)), abs=0.03)


def test_metrics_closed_form():
    b = G.GaussianBelief(jnp.array([[[0.0, 0.0], [3.0, 4.0]]]), jnp.broadcast_to(jnp.eye(2), (1, 2, 2, 2)),
                         jnp.zeros((1, 2)))
    truth = jnp.array([[0.0, 0.0], [0.0, 0.0]])
    met = G.metrics(b, truth, jnp.array([[True, True]]))
    assert float(met["belief_error"][0]) == pytest.approx(2.5)
    nll = [np.log(2 * np.pi), np.log(2 * np.pi) + 12.5]
    assert float(met["belief_nll"][0]) == pytest.approx(np.mean(nll), rel=1e-5)
    assert float(met["belief_calibration"][0]) == pytest.approx(0.5)



@pytest.mark.parametrize("scale", [1.0, 2.0, 3.0])
def test_inflated_ellipse_coverage_matches_the_chi2_closed_form(scale):
    """Truths drawn from N(m, S): the ellipse of N(m, k S) holds 1 - exp(-5.99 k / 2) of them."""
    rng = np.random.default_rng(0)
    n_e = 4000
    cov = _spd(rng, n_e).astype(np.float32)
    mean = rng.uniform(2, 8, size=(n_e, 2)).astype(np.float32)
    x = mean + np.einsum("eij,ej->ei", np.linalg.cholesky(cov), rng.normal(size=(n_e, 2))).astype(np.float32)
    b = G.GaussianBelief(jnp.asarray(mean)[None], jnp.asarray(cov)[None], jnp.zeros((1, n_e)))
    bi = G.inflate(b, scale)
    np.testing.assert_array_equal(np.asarray(bi.mean), np.asarray(b.mean))
    np.testing.assert_allclose(np.asarray(bi.cov), np.asarray(b.cov) * scale, rtol=1e-6)
    m = G.metrics(bi, jnp.asarray(x), jnp.ones((1, n_e), bool))
    want = 1.0 - np.exp(-G.CHI2_95_2D * scale / 2.0)  # 0.95, 0.9975, 0.99988
    assert abs(float(m["belief_calibration"][0]) - want) < 0.01  # 4000 draws: sd <= 0.0035
