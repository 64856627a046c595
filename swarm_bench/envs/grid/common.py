"""Shared mechanics of the grid tasks: moves, Chebyshev windows, random placement.

Positions are int32 ``(row, col)`` cells in ``[0, grid_size)``. Every helper works on
whole arrays (no loops over agents or cells) and is ``jit``/``vmap``-able.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np

from swarm_bench.core import rng

#: Action index -> (d_row, d_col) for 9-move tasks: stay, then the 8 king moves in
#: reading order (up-left, up, up-right, left, right, down-left, down, down-right).
KING_MOVES = np.array(
    [(0, 0), (-1, -1), (-1, 0), (-1, 1), (0, -1), (0, 1), (1, -1), (1, 0), (1, 1)], np.int32
)

#: Action index -> (d_row, d_col) for 5-move tasks (Lumberjacks): noop, down, left, up, right.
CROSS_MOVES = np.array([(0, 0), (1, 0), (0, -1), (-1, 0), (0, 1)], np.int32)


#: Rule sets of the grid tasks: ``"swarm"`` (default, this suite's rules) and
#: ``"paper-code"`` (the rules of the paper's original code, to compare magnitudes with the
#: paper's tables; docs/tasks/*.md list what changes).
RULES = ("swarm", "paper-code")

#: The paper's training loop cut every episode at this many steps.
PAPER_CODE_MAX_STEPS = 50


def rules_param() -> str:
    """The ``rules`` config field shared by the grid tasks (default ``"swarm"``).

    Declared ``added=True``: at its default the task's config hash is the one it had
    before the field existed.
    """
    from swarm_bench.core.config import param

    return param("swarm", choices=RULES, added=True,
                 doc="rule set: 'swarm' (default) or 'paper-code' (the paper's original code)")


def check_rules(task: str, rules: str, max_steps: int) -> None:
    """Cross-field rule of ``rules="paper-code"``: episodes last at most 50 steps.

    Raises ``ValueError`` naming both keys and the fix (never silently caps, so
    ``cfg.max_steps`` is always the episode limit that evaluation and observations use).
    """
    if rules == "paper-code" and max_steps > PAPER_CODE_MAX_STEPS:
        raise ValueError(
            f"{task}: rules='paper-code' caps episodes at {PAPER_CODE_MAX_STEPS} steps as the paper's "
            f"code did, but max_steps={max_steps}; pass max_steps={PAPER_CODE_MAX_STEPS} (or less) too")


def first_on_cell(pos: jax.Array) -> jax.Array:
    """``[n]`` bool: entity ``i`` is the lowest-index entity on its cell (``pos`` ``[n, 2]``).

    Masking a per-entity choice with this makes it a choice among occupied cells.
    """
    same = jnp.all(pos[:, None, :] == pos[None, :, :], axis=-1)  # [n, n]
    earlier = jnp.tril(same, k=-1)  # j < i on the same cell
    return ~jnp.any(earlier, axis=1)


def valid_action_ids(task_id: str, actions: jax.Array, names: tuple[str, ...]) -> jax.Array:
    """``[n_agents]`` bool: which discrete ``actions`` are ids ``0 .. len(names) - 1``.

    Concrete (not traced) actions out of range raise ``ValueError`` listing the valid ids
    and their names; under ``jit`` the caller turns the invalid ones into a no-op.
    """
    n = len(names)
    if not isinstance(actions, jax.core.Tracer):
        bad = np.asarray(actions)
        if np.any((bad < 0) | (bad >= n)):
            raise ValueError(f"{task_id}: actions {bad.tolist()} contain values outside 0..{n - 1} "
                             f"({', '.join(f'{i} {a}' for i, a in enumerate(names))})")
    return (actions >= 0) & (actions < n)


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
        entity_weight: ``[m]`` weight per entity (1/0 for active flags, or a tree
            strength); zero removes an entity.
        radius: Chebyshev radius ``r``.

    Returns:
        ``[n, (2r+1)^2]`` float32, cell order as in :func:`window_offsets`. Cells off
        the grid hold 0 because no entity lies there (zero padding).
    """
    hits = window_hits(center, entity_pos, radius)  # [n, m, W]
    return jnp.sum(jnp.where(hits, entity_weight[None, :, None], 0), axis=1).astype(jnp.float32)


def window_hits(center: jax.Array, entity_pos: jax.Array, radius: int) -> jax.Array:
    """``[n, m, (2r+1)^2]`` bool: entity j lies in window cell k of centre i.

    ``center`` ``[n, 2]`` and ``entity_pos`` ``[m, 2]`` are int32 cells; window cells are
    ordered as in :func:`swarm_bench.envs.grid.common.window_offsets` (row-major).
    Summing over axis 1 (optionally weighted) gives the same window counts as
    :func:`swarm_bench.envs.grid.common.window_counts`, off-grid cells reading 0. Each
    (centre, entity) pair gets one window index from its relative offset, then one
    compare per window cell: ``[n, m, W]`` single int compares instead of
    ``[n, W, m, 2]`` compares plus an ``all``. With integer sums over the hits this made
    the whole step 2x faster vmapped at batch 4096 on a 2-core CPU.
    """
    w = 2 * radius + 1
    rel = entity_pos[None, :, :] - center[:, None, :]  # [n, m, 2]
    inside = jnp.max(jnp.abs(rel), axis=-1) <= radius  # [n, m]
    idx = jnp.where(inside, (rel[..., 0] + radius) * w + (rel[..., 1] + radius), -1)
    return idx[..., None] == jnp.arange(w * w, dtype=idx.dtype)


def floyd_distinct_cells(bits: jax.Array, grid_size: int, n: int) -> jax.Array:
    """``[n, 2]`` int32 distinct cells, a uniformly random n-subset of the grid.

    Robert Floyd's sampling algorithm driven by ``n`` uint32 ``bits``: for
    ``j = 0..n-1`` draw ``t`` uniform in ``[0, G^2 - n + j]`` (modulo bias < G^2 / 2^32)
    and take ``t`` unless it was taken already, else take ``G^2 - n + j`` (never taken
    before). O(n^2) compares in a ``fori_loop``; vmapped at batch 4096 on a 2-core CPU
    this was ~8x faster than ``lax.top_k`` over G^2 random keys and ~18x faster than
    ``jax.random.choice(replace=False)``. The set is uniform; the order of its elements
    is not (late slots lean to high cell indices), which only matters for index
    tie-breaks.
    """
    cells_total = grid_size * grid_size
    slots = jnp.arange(n)

    def body(j, chosen):
        hi = cells_total - n + j
        t = (bits[j] % (hi + 1).astype(jnp.uint32)).astype(jnp.int32)
        pick = jnp.where(jnp.any(chosen == t), hi, t)
        return jnp.where(slots == j, pick, chosen)

    flat = jax.lax.fori_loop(0, n, body, jnp.full((n,), -1, jnp.int32))
    return jnp.stack([flat // grid_size, flat % grid_size], axis=-1)


def cell_counts(pos: jax.Array, weight: jax.Array, grid_size: int) -> jax.Array:
    """``[grid_size * grid_size]`` float32 sum of ``weight`` per cell (row-major).

    A one-hot sum rather than a scatter: scatters serialise on CPUs and GPUs, while
    ``[m, G*G]`` compares fuse into one cheap kernel at grid sizes we use.
    """
    flat = pos[:, 0] * grid_size + pos[:, 1]
    onehot = flat[:, None] == jnp.arange(grid_size * grid_size)[None, :]
    return jnp.sum(onehot * weight[:, None].astype(jnp.float32), axis=0)


def distinct_cells(key: jax.Array, grid_size: int, n: int) -> jax.Array:
    """``[n, 2]`` int32 cells drawn uniformly without replacement, in random order.

    Floyd's algorithm picks the set (see :func:`floyd_distinct_cells`); an argsort of
    ``n`` random keys then shuffles its order, because Floyd's slots are not
    exchangeable (early slots lean to low cell indices) and callers give the first
    slots to cats and the rest to mice. Needs ``n <= grid_size^2``.
    """
    bits = rng.bits(key, (2, n))
    cells = floyd_distinct_cells(bits[0], grid_size, n)
    return cells[stable_argsort(bits[1])]


#: Up to this length :func:`stable_argsort` ranks by pairwise compares instead of sorting.
_RANK_SORT_MAX = 64


def stable_argsort(keys: jax.Array) -> jax.Array:
    """``jnp.argsort(keys, stable=True)`` for a 1-D ``keys`` ``[n]``, the same permutation.

    For ``n <= 64`` each element's rank is counted from ``[n, n]`` compares (ties go to
    the lower index, as in a stable sort) and the permutation is read off the ranks:
    XLA's CPU sort is a serial comparator loop per vmapped row, which made a reset 4x
    slower than everything else in it (vmapped, batch 512, 2-core CPU).
    """
    n = keys.shape[0]
    if n > _RANK_SORT_MAX:
        return jnp.argsort(keys, stable=True)
    i = jnp.arange(n)
    before = (keys[None, :] < keys[:, None]) | ((keys[None, :] == keys[:, None]) & (i[None, :] < i[:, None]))
    rank = jnp.sum(before, axis=1, dtype=jnp.int32)  # rank[i] = final position of element i
    return jnp.sum(jnp.where(rank[None, :] == i[:, None], i[None, :], 0), axis=1, dtype=jnp.int32)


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
    csum = _small_cumsum(valid.astype(jnp.int32))
    idx = jnp.argmax(valid & (csum == r[..., None] + 1), axis=-1)
    return jnp.where(count > 0, idx, 0).astype(jnp.int32)


def _small_cumsum(x: jax.Array) -> jax.Array:
    """``jnp.cumsum(x, axis=-1)`` of an int array; unrolled for a last axis of <= 16.

    XLA's CPU backend lowers a cumsum to a reduce-window that took 7% of a whole
    catmouse-grid step for an ``[6, 8]`` cumsum (vmapped, batch 4096, 2-core CPU); a
    chain of adds over static slices fuses into one elementwise loop.
    """
    n = x.shape[-1]
    if n > 16:
        return jnp.cumsum(x, axis=-1)
    parts = [x[..., 0]]
    for k in range(1, n):
        parts.append(parts[-1] + x[..., k])
    return jnp.stack(parts, axis=-1)


def index_from_bits(bits: jax.Array, n: int) -> jax.Array:
    """Uniform int32 in ``[0, n)`` from uint32 ``bits`` (modulo bias < n / 2^32)."""
    return (bits % jnp.uint32(n)).astype(jnp.int32)
