"""Shared mechanics of the grid tasks: moves, Chebyshev windows, random placement.

Positions are int32 ``(row, col)`` cells in ``[0, grid_size)``. Every helper works on
whole arrays (no loops over agents or cells) and is ``jit``/``vmap``-able.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np

#: Action index -> (d_row, d_col) for 9-move tasks: stay, then the 8 king moves in
#: reading order (up-left, up, up-right, left, right, down-left, down, down-right).
KING_MOVES = np.array(
    [(0, 0), (-1, -1), (-1, 0), (-1, 1), (0, -1), (0, 1), (1, -1), (1, 0), (1, 1)], np.int32
)

#: Action index -> (d_row, d_col) for 5-move tasks (Lumberjacks): noop, down, left, up, right.
CROSS_MOVES = np.array([(0, 0), (1, 0), (0, -1), (-1, 0), (0, 1)], np.int32)


def window_offsets(radius: int) -> np.ndarray:
    """``[(2r+1)^2, 2]`` int32 cell offsets of a Chebyshev window, row-major.

    Index ``k`` of a window feature is the cell ``center + offsets[k]``.
    """
    r = np.arange(-radius, radius + 1, dtype=np.int32)
    rr, cc = np.meshgrid(r, r, indexing="ij")
    return np.stack([rr.ravel(), cc.ravel()], axis=-1)


def in_grid(pos: jax.Array, grid_size: int) -> jax.Array:
    """``[...]`` bool: ``pos`` ``[..., 2]`` lies on the grid."""
    return jnp.all((pos >= 0) & (pos < grid_size), axis=-1)


def window_counts(center: jax.Array, entity_pos: jax.Array, entity_weight: jax.Array,
                  radius: int) -> jax.Array:
    """Sum of ``entity_weight`` per window cell around each centre.

    Args:
        center: ``[n, 2]`` int32 window centres.
        entity_pos: ``[m, 2]`` int32 entity cells.
        entity_weight: ``[m]`` float32 weight per entity (1/0 for active flags, or a
            tree strength); zero removes an entity.
        radius: Chebyshev radius ``r``.

    Returns:
        ``[n, (2r+1)^2]`` float32, cell order as in :func:`window_offsets`. Cells off
        the grid hold 0 because no entity lies there (zero padding).
    """
    cells = center[:, None, :] + jnp.asarray(window_offsets(radius))[None]  # [n, W, 2]
    match = jnp.all(cells[:, :, None, :] == entity_pos[None, None, :, :], axis=-1)  # [n, W, m]
    return jnp.sum(match * entity_weight[None, None, :].astype(jnp.float32), axis=-1)


def cell_counts(pos: jax.Array, weight: jax.Array, grid_size: int) -> jax.Array:
    """``[grid_size * grid_size]`` float32 sum of ``weight`` per cell (row-major).

    A one-hot sum rather than a scatter: scatters serialise on CPUs and GPUs, while
    ``[m, G*G]`` compares fuse into one cheap kernel at grid sizes we use.
    """
    flat = pos[:, 0] * grid_size + pos[:, 1]
    onehot = flat[:, None] == jnp.arange(grid_size * grid_size)[None, :]
    return jnp.sum(onehot * weight[:, None].astype(jnp.float32), axis=0)


def distinct_cells(key: jax.Array, grid_size: int, n: int) -> jax.Array:
    """``[n, 2]`` int32 cells drawn uniformly without replacement (needs n <= G^2).

    The ``n`` cells with the largest of ``G^2`` random 32-bit keys: one ``top_k``,
    much cheaper than ``jax.random.choice(replace=False)`` (a full multi-round shuffle),
    which matters because auto-reset evaluates a reset on every step.
    """
    u = jax.random.bits(key, (grid_size * grid_size,), jnp.uint32)
    # 24-bit keys are exact in float32; ties (prob. ~G^4 / 2^25) still give distinct cells.
    flat = jax.lax.top_k((u >> 8).astype(jnp.float32), n)[1]
    return jnp.stack([flat // grid_size, flat % grid_size], axis=-1).astype(jnp.int32)


def uniform_choice(key: jax.Array, valid: jax.Array) -> jax.Array:
    """Index drawn uniformly among the True entries of each row of ``valid`` ``[k, n]``.

    Rows with no True entry return 0 (callers make index 0 the fallback, e.g. stay).
    """
    logits = jnp.where(valid, 0.0, -jnp.inf)
    logits = jnp.where(jnp.any(valid, axis=-1, keepdims=True), logits, 0.0)
    idx = jax.random.categorical(key, logits, axis=-1)
    return jnp.where(jnp.any(valid, axis=-1), idx, 0).astype(jnp.int32)


def choice_from_bits(bits: jax.Array, valid: jax.Array) -> jax.Array:
    """Like :func:`uniform_choice`, but from pre-drawn uint32 ``bits`` ``[k]``.

    Index = the ``(bits mod c)``-th True entry of each row, with ``c`` the row's number
    of True entries (modulo bias < 1e-8 for the row lengths we use). Drawing one block
    of raw bits per step and slicing it is several times cheaper on the CPU than
    separate Gumbel/categorical draws, which dominate the cost of small grid steps.
    Rows with no True entry return 0.
    """
    count = jnp.sum(valid, axis=-1).astype(jnp.uint32)
    r = (bits % jnp.maximum(count, 1)).astype(jnp.int32)
    csum = jnp.cumsum(valid.astype(jnp.int32), axis=-1)
    idx = jnp.argmax(valid & (csum == r[..., None] + 1), axis=-1)
    return jnp.where(count > 0, idx, 0).astype(jnp.int32)


def index_from_bits(bits: jax.Array, n: int) -> jax.Array:
    """Uniform int32 in ``[0, n)`` from uint32 ``bits`` (modulo bias < n / 2^32)."""
    return (bits % jnp.uint32(n)).astype(jnp.int32)
