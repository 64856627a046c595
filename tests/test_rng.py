"""The fast CPU paths draw exactly what ``jax.random`` draws (the tasks' pinned random
streams are in tests/test_rollout_digests.py)."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from swarm_bench.core import rng
from swarm_bench.envs.grid.common import _small_cumsum, stable_argsort


def _data(k):
    return np.asarray(jax.random.key_data(k) if jax.dtypes.issubdtype(k.dtype, jax.dtypes.prng_key) else k)


@pytest.mark.parametrize("make_key", [jax.random.key, jax.random.PRNGKey], ids=["typed", "raw"])
@pytest.mark.parametrize("n", [1, 2, 7, 18, 33])
def test_bits_equal_jax_random_bits(make_key, n):
    for seed in (0, 1, 12345, 2**31 - 1):
        key = make_key(seed)
        np.testing.assert_array_equal(rng.bits(key, n), jax.random.bits(key, (n,), jnp.uint32))


@pytest.mark.parametrize("make_key", [jax.random.key, jax.random.PRNGKey], ids=["typed", "raw"])
def test_split_equals_jax_random_split_and_keeps_the_key_kind(make_key):
    key = make_key(7)
    for _ in range(5):  # a chain of splits, as a rollout carries its key
        a, b = rng.split(key)
        want_a, want_b = jax.random.split(key)
        assert a.dtype == want_a.dtype and a.shape == want_a.shape
        np.testing.assert_array_equal(_data(a), _data(want_a))
        np.testing.assert_array_equal(_data(b), _data(want_b))
        key = a


def test_vmapped_and_jitted_match_too():
    keys = jax.random.split(jax.random.key(3), 64)
    got = jax.jit(jax.vmap(lambda k: rng.bits(k, 18)))(keys)
    np.testing.assert_array_equal(got, jax.vmap(lambda k: jax.random.bits(k, (18,), jnp.uint32))(keys))
    # Multi-dimensional shapes are the flat draw in row-major order.
    np.testing.assert_array_equal(jax.vmap(lambda k: rng.bits(k, (6, 3)))(keys),
                                  jax.vmap(lambda k: jax.random.bits(k, (6, 3), jnp.uint32))(keys))


def test_other_key_implementations_fall_back_to_jax_random():
    key = jax.random.key(5, impl="rbg")
    assert not rng._fast_path(key)
    np.testing.assert_array_equal(rng.bits(key, 9), jax.random.bits(key, (9,), jnp.uint32))
    a, _ = rng.split(key)
    np.testing.assert_array_equal(_data(a), _data(jax.random.split(key)[0]))


def test_threefry_known_answer():
    # Known-answer vector of the Threefry-2x32 (20 rounds) reference: key = counter = 0.
    x0, x1 = rng.threefry2x32(*(jnp.uint32(0),) * 4)
    assert (int(x0), int(x1)) == (0x6B200159, 0x99BA4EFE)


@pytest.mark.parametrize("n", [1, 2, 8, 40, 80])
def test_stable_argsort_matches_a_stable_sort_with_ties(n):
    keys = jax.random.randint(jax.random.key(n), (200, n), 0, 4)  # many ties
    np.testing.assert_array_equal(jax.vmap(stable_argsort)(keys), jnp.argsort(keys, axis=-1, stable=True))


@pytest.mark.parametrize("n", [1, 3, 8, 16, 20])
def test_small_cumsum_matches_cumsum(n):
    x = jax.random.randint(jax.random.key(n), (5, 4, n), 0, 3)
    np.testing.assert_array_equal(_small_cumsum(x), jnp.cumsum(x, axis=-1))
