"""Locality (Definition 1): per-entity masks, communication graph, components."""

import itertools

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from swarm_bench.core import locality


def test_chebyshev_and_euclidean_distances():
    a = jnp.array([[0.0, 0.0]])
    b = jnp.array([[3.0, 4.0], [1.0, -1.0]])
    np.testing.assert_allclose(locality.pairwise_distance(a, b, "euclidean"), [[5.0, np.sqrt(2)]], rtol=1e-6)
    np.testing.assert_allclose(locality.pairwise_distance(a, b, "chebyshev"), [[4.0, 1.0]])
    with pytest.raises(ValueError, match="unknown metric"):
        locality.pairwise_distance(a, b, "manhattan")


def test_observation_mask_is_per_entity_not_all_or_nothing():
    observers = jnp.array([[0, 0], [3, 3]])
    targets = jnp.array([[1, 1], [0, 2], [3, 2], [2, 2]])
    mask = locality.observation_mask(observers, targets, 1, "chebyshev")
    expected = np.array([[True, False, False, False], [False, False, True, True]])
    np.testing.assert_array_equal(mask, expected)
    # Boundary is inclusive and an inactive target is hidden from everybody.
    active = jnp.array([True, True, True, False])
    mask = locality.observation_mask(observers, targets, 1, "chebyshev", target_active=active)
    np.testing.assert_array_equal(mask, expected & np.array(active)[None])
    disc = locality.observation_mask(jnp.zeros((1, 2)), jnp.array([[0.6, 0.8], [0.8, 0.8]]), 1.0, "euclidean")
    np.testing.assert_array_equal(disc, [[True, False]])


def test_negative_radius_means_nobody():
    pos = jnp.array([[0, 0], [0, 0], [0, 1]])
    assert not np.any(locality.observation_mask(pos, pos, -1, "chebyshev"))
    comm = locality.communication_graph(pos, -1, "chebyshev")
    assert not np.any(comm)
    np.testing.assert_array_equal(locality.connected_components(comm), [0, 1, 2])


def test_chain_connects_through_intermediaries_and_isolated_agent():
    # 0 - 1 - 2 form a chain (0 and 2 are 2 apart, out of range of each other), 3 is alone.
    pos = jnp.array([[0, 0], [1, 0], [2, 0], [9, 9]])
    comm = locality.communication_graph(pos, 1, "chebyshev")
    assert comm[0, 1] and comm[1, 2] and not comm[0, 2]
    assert not np.any(np.diag(comm))
    np.testing.assert_array_equal(comm, comm.T)
    np.testing.assert_array_equal(locality.connected_components(comm), [0, 0, 0, 3])


def test_labels_are_smallest_member_index():
    pos = jnp.array([[5, 5], [0, 0], [5, 6], [0, 1]])
    labels = locality.connected_components(locality.communication_graph(pos, 1, "chebyshev"))
    np.testing.assert_array_equal(labels, [0, 1, 0, 1])


def test_communication_is_independent_of_observation():
    pos = jnp.array([[0, 0], [2, 0]])
    # Observation radius 1 would not see the other agent, but a comm radius of 2 connects.
    assert not locality.observation_mask(pos, pos, 1, "chebyshev")[0, 1]
    info = locality.locality_info(pos, 2, "chebyshev")
    assert info["comm"][0, 1]
    np.testing.assert_array_equal(info["components"], [0, 0])
    np.testing.assert_array_equal(locality.locality_info(pos, 1, "chebyshev")["components"], [0, 1])


@pytest.mark.parametrize("n", [1, 2, 5, 13, 32, 40])
def test_two_component_algorithms_agree_on_random_graphs(n):
    rng = np.random.default_rng(n)
    square = jax.jit(locality.connected_components)
    prop = jax.jit(locality.connected_components_propagation)
    for _ in range(20):
        upper = rng.random((n, n)) < rng.uniform(0.05, 0.5)
        adj = np.triu(upper, 1)
        adj = adj | adj.T
        a = np.asarray(square(jnp.asarray(adj)))
        b = np.asarray(prop(jnp.asarray(adj)))
        np.testing.assert_array_equal(a, b)
        # Brute force: i and j share a label iff a path connects them.
        reach = np.eye(n, dtype=bool) | adj
        for k, i, j in itertools.product(range(n), repeat=3):
            reach[i, j] |= reach[i, k] and reach[k, j]
        np.testing.assert_array_equal(a[:, None] == a[None, :], reach)
        # Bit-row and matmul closures agree (the bit rows serve n <= 32).
        np.testing.assert_array_equal(locality.reachability(jnp.asarray(adj)), reach)
        np.testing.assert_array_equal(locality._reachability_matmul(jnp.asarray(adj)), reach)


def test_locality_is_jit_and_vmap_able():
    pos = jnp.stack([jnp.array([[0.0, 0.0], [0.5, 0.0], [3.0, 3.0]])] * 4)
    f = jax.jit(jax.vmap(lambda p: locality.locality_info(p, 0.6, "euclidean")))
    out = f(pos)
    assert out["comm"].shape == (4, 3, 3)
    np.testing.assert_array_equal(out["components"], [[0, 0, 2]] * 4)
