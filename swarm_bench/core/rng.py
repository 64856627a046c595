"""``jax.random.split`` and ``jax.random.bits``, the same values, faster on the CPU.

JAX's CPU lowering of the Threefry-2x32 hash is a rolled ``fori_loop`` of 5 trips (it
keeps compile times short), and every trip launches a handful of small kernels. A grid
step draws random numbers three times (a key split, the mice's bits, the reset's
bits), so those loops were a fifth of a whole catmouse-grid step (vmapped, batch 4096,
2-core CPU); the unrolled hash made the whole step 1.2-1.3x faster.

This module computes the very same hash unrolled, in plain ``jax.numpy``, for keys of
JAX's default ``threefry2x32`` implementation with ``jax_threefry_partitionable`` on
(JAX's default): each output word ``i`` is ``threefry2x32(key, (0, i))`` with the two
halves xor-ed (``bits``) or kept as a new key (``split``), exactly as
``jax._src.random.threefry2x32`` does. ``tests/test_rng.py`` pins the equality against
``jax.random``. For any other key implementation or setting, both functions simply call
``jax.random``, so results never depend on this module, only speed does.

Threefry-2x32 with 20 rounds: Salmon, Moraes, Dror and Shaw, "Parallel random numbers:
as easy as 1, 2, 3", SC 2011.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np

_ROTATIONS = ((13, 15, 26, 6), (17, 29, 16, 24))
_PARITY = np.uint32(0x1BD11BDA)


def _rotl(x: jax.Array, r: int) -> jax.Array:
    return (x << np.uint32(r)) | (x >> np.uint32(32 - r))


def threefry2x32(k0: jax.Array, k1: jax.Array, x0: jax.Array, x1: jax.Array) -> tuple[jax.Array, jax.Array]:
    """The Threefry-2x32 hash (20 rounds) of counter words ``(x0, x1)`` under key ``(k0, k1)``.

    All arguments are uint32 and broadcast together; returns two uint32 arrays.
    """
    ks = (k0, k1, k0 ^ k1 ^ _PARITY)
    x0 = x0 + ks[0]
    x1 = x1 + ks[1]
    for block in range(5):
        for r in _ROTATIONS[block % 2]:
            x0 = x0 + x1
            x1 = _rotl(x1, r) ^ x0
        x0 = x0 + ks[(block + 1) % 3]
        x1 = x1 + ks[(block + 2) % 3] + np.uint32(block + 1)
    return x0, x1


def _typed(key: jax.Array) -> bool:
    """A typed key (``jax.random.key``) rather than a legacy raw ``uint32[2]`` one."""
    return jax.dtypes.issubdtype(key.dtype, jax.dtypes.prng_key)


def _fast_path(key: jax.Array) -> bool:
    """Whether ``key`` is a threefry key whose ``jax.random`` stream this module reproduces."""
    if not jax.config.jax_threefry_partitionable:
        return False
    if _typed(key):
        return str(jax.random.key_impl(key)) == "threefry2x32"
    return key.dtype == jnp.uint32 and key.shape[-1:] == (2,)  # legacy raw uint32[2] key


def _hash_counters(key: jax.Array, n: int) -> tuple[jax.Array, jax.Array]:
    data = jax.random.key_data(key) if _typed(key) else key
    lo = jnp.arange(n, dtype=jnp.uint32)
    # XLA fuses the unrolled hash into its consumers (recomputing a word where two read
    # it); measured, that beat materialising the words through a one-trip loop.
    return threefry2x32(data[..., 0], data[..., 1], jnp.zeros_like(lo), lo)


def bits(key: jax.Array, shape: int | tuple[int, ...]) -> jax.Array:
    """``jax.random.bits(key, shape, jnp.uint32)``: uint32 random words of ``shape``.

    ``key`` is a single (unbatched) key; ``vmap`` for batches. With partitionable
    threefry the words of a multi-dimensional shape are those of the flat shape in
    row-major order, so they are hashed flat and reshaped: XLA's CPU backend lowers
    JAX's multi-dimensional counter iota 1.7-2.5x slower (vmapped, batch 4096, 2-core CPU).
    """
    shape = (shape,) if isinstance(shape, int) else tuple(shape)
    if not _fast_path(key):
        return jax.random.bits(key, shape, jnp.uint32)
    b0, b1 = _hash_counters(key, int(np.prod(shape)))
    return (b0 ^ b1).reshape(shape)


def split(key: jax.Array) -> tuple[jax.Array, jax.Array]:
    """``tuple(jax.random.split(key))``: two new keys of the same kind as ``key``."""
    if not _fast_path(key):
        a, b = jax.random.split(key)
        return a, b
    b0, b1 = _hash_counters(key, 2)
    data = jnp.stack([b0, b1], axis=-1)  # [2, 2]: row i is new key i
    if _typed(key):
        impl = jax.random.key_impl(key)
        return jax.random.wrap_key_data(data[0], impl=impl), jax.random.wrap_key_data(data[1], impl=impl)
    return data[0], data[1]
