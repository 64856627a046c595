"""Components without N x N squaring (core/components.py) equal today's canonical labels, and
the segment-reduction belief merge equals the dense one."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from swarm_bench.belief import categorical as C
from swarm_bench.belief import gaussian as G
from swarm_bench.belief.fusion import member_weights, pool_weights
from swarm_bench.core import components as comp
from swarm_bench.core.locality import connected_components, same_component

# One compiled program per shape, vmapped over a batch of graphs.
_dense_new = jax.jit(jax.vmap(comp.components_dense))
_dense_old = jax.jit(jax.vmap(connected_components))


def _random_graphs(rng, batch, n, p):
    a = rng.uniform(size=(batch, n, n)) < p
    a = np.triu(a, 1)
    return a | np.transpose(a, (0, 2, 1))


def _reference_labels(adj):
    """Breadth-first search in numpy: smallest index of each component."""
    n = adj.shape[0]
    lab = -np.ones(n, int)
    for s in range(n):
        if lab[s] >= 0:
            continue
        lab[s], todo = s, [s]
        while todo:
            u = todo.pop()
            for v in np.flatnonzero(adj[u]):
                if lab[v] < 0:
                    lab[v] = s
                    todo.append(v)
    return lab


@pytest.mark.parametrize("n", [20, 40])   # both paths of connected_components (bits <= 32, matmul)
def test_random_graphs_give_todays_labels(n):
    rng = np.random.default_rng(n)
    # Densities from almost empty to one giant component, 8 graphs each.
    adj = np.concatenate([_random_graphs(rng, 8, n, p) for p in (0.0, 0.02, 0.05, 0.1, 0.5)])
    new, old = np.asarray(_dense_new(jnp.asarray(adj))), np.asarray(_dense_old(jnp.asarray(adj)))
    np.testing.assert_array_equal(new, old)
    for a, lab in zip(adj[::7], new[::7], strict=True):
        np.testing.assert_array_equal(lab, _reference_labels(a))
    assert len({len(set(r)) for r in new}) > 3     # the batch really spans many partitions


def _chain(perm, n=None):
    """Path graph visiting ``perm`` in order, on ``n`` nodes (default len(perm))."""
    n = len(perm) if n is None else n
    adj = np.zeros((n, n), bool)
    adj[perm[:-1], perm[1:]] = True
    return adj | adj.T


def test_long_chains_and_cliques():
    n = 40
    rng = np.random.default_rng(0)
    graphs = [_chain(np.arange(n)), _chain(np.arange(n)[::-1]),          # plain path
              _chain(rng.permutation(n)), _chain(rng.permutation(n))]     # shuffled: worst case
    # Path whose labels must travel far: odd indices first, then even ones, reversed.
    graphs.append(_chain(np.r_[np.arange(1, n, 2), np.arange(0, n, 2)[::-1]]))
    # Cliques over shuffled members, one clique of everybody, and two chains side by side.
    for sizes in ((5, 10, 25), (n,), (1,) * n):
        members = np.split(rng.permutation(n), np.cumsum(sizes)[:-1])
        adj = np.zeros((n, n), bool)
        for m in members:
            adj[np.ix_(m, m)] = True
        graphs.append(adj & ~np.eye(n, dtype=bool))
    p = rng.permutation(n)
    graphs.append(_chain(p[:20], n) | _chain(p[20:], n))
    adj = np.stack(graphs)
    new, old = np.asarray(_dense_new(jnp.asarray(adj))), np.asarray(_dense_old(jnp.asarray(adj)))
    np.testing.assert_array_equal(new, old)
    np.testing.assert_array_equal(new[0], 0)        # a chain is one component labelled 0
    np.testing.assert_array_equal(new[-3], 0)       # so is the clique of everybody
    np.testing.assert_array_equal(new[-2], np.arange(n))   # and singletons keep their index
    assert sorted(set(new[-1])) == sorted({p[:20].min(), p[20:].min()})   # two chains, two labels


def test_neighbour_table_edges_equal_the_dense_graph():
    """A table listing each edge from one side only (asymmetric) gives the same labels."""
    rng = np.random.default_rng(5)
    n, k = 40, 4
    nb = np.where(rng.uniform(size=(6, n, k)) < 0.5, rng.integers(0, n, (6, n, k)), -1)
    adj = np.zeros((6, n, n), bool)
    for b in range(6):
        for i in range(n):
            for j in nb[b, i][nb[b, i] >= 0]:
                adj[b, i, j] = adj[b, j, i] = True
    adj &= ~np.eye(n, dtype=bool)
    got = jax.jit(jax.vmap(comp.components_from_neighbours))(jnp.asarray(nb, jnp.int32))
    np.testing.assert_array_equal(got, _dense_old(jnp.asarray(adj)))


def test_segment_helpers_equal_membership_products():
    rng = np.random.default_rng(1)
    adj = _random_graphs(rng, 1, 30, 0.06)[0]
    lab = _dense_old(jnp.asarray(adj[None]))[0]
    prev = jnp.asarray(np.arange(30) // 7 * 7, jnp.int32)          # groups of 7 (canonical labels)
    x = jnp.asarray(rng.normal(size=(30, 3)), jnp.float32)
    member = same_component(lab)
    np.testing.assert_allclose(comp.component_sum(x, lab), member.astype(jnp.float32) @ x,
                               rtol=1e-5, atol=1e-6)
    flag = jnp.asarray(rng.uniform(size=(30, 3)) < 0.1)
    np.testing.assert_array_equal(comp.component_max(flag, lab), (member.astype(jnp.int32) @ flag) > 0)
    want = jnp.sum(member & same_component(prev), axis=1)
    np.testing.assert_array_equal(comp.group_sizes(lab, prev), want)


def _partitions(rng, n):
    """Component labels now and before, canonical, with groups that merge and split."""
    now = _reference_labels(_random_graphs(rng, 1, n, 0.12)[0])
    prev = _reference_labels(_random_graphs(rng, 1, n, 0.08)[0])
    return jnp.asarray(now, jnp.int32), jnp.asarray(prev, jnp.int32)


def test_member_weights_are_the_dense_pool_weights():
    rng = np.random.default_rng(2)
    now, prev = _partitions(rng, 12)
    score = np.where(rng.uniform(size=(12, 3)) < 0.3, 0.0, rng.uniform(size=(12, 3)))
    score = jnp.asarray(score, jnp.float32)
    score = score.at[:, 2].set(0.0)        # an entity nobody knows anything about: equal shares
    dense, w = jax.jit(lambda *a: (pool_weights(*a), member_weights(*a)))(now, prev, score)  # [i,j,E], [j,E]
    member = np.asarray(same_component(now))
    want = np.where(member[:, :, None], np.asarray(w)[None], 0.0)
    np.testing.assert_allclose(dense, want, rtol=1e-5, atol=1e-7)


def test_segment_pools_equal_todays_pools():
    rng = np.random.default_rng(3)
    n, e = 10, 3
    now, prev = _partitions(rng, n)
    mean = rng.uniform(1, 9, size=(n, e, 2))
    a = rng.normal(size=(n, e, 2, 2))
    cov = a @ np.swapaxes(a, -1, -2) + 0.2 * np.eye(2)
    gb = G.GaussianBelief(jnp.asarray(mean, jnp.float32), jnp.asarray(cov, jnp.float32),
                          jnp.asarray(rng.uniform(0, 0.6, (n, e)), jnp.float32))
    pools = jax.jit(lambda b, c, p: (G.pool_segments(b, c, p), G.pool(b, c, p)))
    got, want = pools(gb, now, prev)
    for g, w in zip(jax.tree.leaves(got), jax.tree.leaves(want), strict=True):
        np.testing.assert_allclose(g, w, rtol=2e-4, atol=1e-5)
    prob = rng.uniform(size=(n, e, 9)) ** 3
    prob[prob < 0.05] = 0.0
    prob[0, 0] = 1.0 / 9                          # an uninformed member (zero score)
    prob /= prob.sum(-1, keepdims=True)
    cb = C.CategoricalBelief(jnp.asarray(prob, jnp.float32),
                             jnp.asarray(rng.uniform(0, 0.4, (n, e)), jnp.float32),
                             jnp.asarray(rng.uniform(size=(n, e)) < 0.5))
    got, want = jax.jit(lambda b, c, p: (C.pool_segments(b, c, p), C.pool(b, c, p)))(cb, now, prev)
    np.testing.assert_allclose(got.prob, want.prob, rtol=2e-4, atol=1e-6)
    np.testing.assert_allclose(got.caught, want.caught, rtol=2e-4, atol=1e-6)
    np.testing.assert_array_equal(got.value_known, want.value_known)
