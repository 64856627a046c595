"""K nearest targets within a radius, with static shapes and ``O(N K)`` cost per step.

The dense way (:func:`knn_dense`) measures every query against every target, ``[Q, T]``
distances: fine for tens of agents, quadratic for swarms. :func:`knn_grid` puts the targets
in a uniform grid of square cells whose side is at least the radius, so everything within
the radius of a query lies in the 3 x 3 cells around it:

1. cell id of every active target; a stable ``argsort`` by cell id groups each cell's
   targets (lower index first); per-cell counts by a segment sum, starts by a cumulative sum;
2. a table ``[n_cells, cell_capacity]`` of target indices (``-1`` = empty slot);
3. each query gathers its 9 cells' slots, ``[Q, 9 * cell_capacity]`` candidates, measures
   them with the same float arithmetic as :func:`swarm_bench.core.locality.pairwise_distance`
   and keeps the ``k`` nearest within the radius.

Memory and time are ``O(Q * cell_capacity + T log T + n_cells)``; ``n_cells`` is capped at
``4 T + 16`` (larger cells stay correct, only fuller). A cell holding more active targets
than ``cell_capacity`` cannot list them all: the targets left out are counted in
``Neighbours.overflow`` (put it in ``info``), never dropped silently. Without overflow the
result equals :func:`knn_dense` exactly (same indices, same distances, same order: nearest
first, ties to the lower index; tested on random and clustered states).

Distances are Euclidean, in the units of the positions; a target at exactly the radius is
inside (``<=``), and a negative radius means nobody, as in :mod:`swarm_bench.core.locality`.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import jax
import jax.numpy as jnp

from swarm_bench.core.locality import pairwise_distance

METHODS = ("auto", "dense", "grid")
#: ``method="auto"`` uses the grid from this many queries x targets on (the measured CPU
#: crossover, docs/performance.md "Neighbour search": dense is faster below).
GRID_FROM_PAIRS = 128 * 128


class Neighbours(NamedTuple):
    """Result of a neighbour search for ``Q`` queries.

    Attributes:
        index: ``[Q, k]`` int32 target indices, nearest first (ties: lower index); ``-1``
            pads the slots beyond the targets found.
        distance: ``[Q, k]`` float32 distances of those targets; ``inf`` on padding.
        count: ``[Q]`` int32 targets within the radius (may exceed ``k``: only the ``k``
            nearest are listed).
        overflow: scalar int32, active targets the cell table could not hold (grid search
            only, 0 for the dense one). Nonzero means some queries may miss neighbours.
    """

    index: jax.Array
    distance: jax.Array
    count: jax.Array
    overflow: jax.Array


def _select(d: jax.Array, idx: jax.Array, inside: jax.Array, k: int, overflow: jax.Array) -> Neighbours:
    """The ``k`` nearest of candidate rows ``d``/``idx`` ``[Q, C]`` where ``inside``."""
    q, c = d.shape
    big = jnp.iinfo(jnp.int32).max
    d = jnp.where(inside, d, jnp.inf)
    key = jnp.where(inside, idx, big)
    if c < k:   # fewer candidates than slots: pad so the output always has k columns
        d = jnp.concatenate([d, jnp.full((q, k - c), jnp.inf, d.dtype)], axis=1)
        key = jnp.concatenate([key, jnp.full((q, k - c), big, key.dtype)], axis=1)
    # Lexicographic (distance, index) order: equal distances go to the lower index, so the
    # result does not depend on the order in which candidates were gathered.
    d, key = jax.lax.sort((d, key), dimension=1, num_keys=2)
    d, key = d[:, :k], key[:, :k]
    found = jnp.isfinite(d)
    return Neighbours(jnp.where(found, key, -1).astype(jnp.int32), d,
                      jnp.sum(inside, axis=1).astype(jnp.int32), overflow)


def _inside(d, radius, valid):
    return valid & (d <= radius) & (radius >= 0)


def knn_dense(query: jax.Array, target: jax.Array, radius: float, k: int, *,
              target_active: jax.Array | None = None, exclude_self: bool = False) -> Neighbours:
    """The ``k`` nearest of ``target`` ``[T, 2]`` within ``radius`` of each ``query`` ``[Q, 2]``.

    ``O(Q T)``: the reference for :func:`knn_grid`, and the faster one for small sets.
    ``target_active`` ``[T]`` bool hides inactive targets; ``exclude_self`` (query and target
    are the same set, ``Q == T``) hides target ``i`` from query ``i``.
    """
    q, t = query.shape[0], target.shape[0]
    d = pairwise_distance(query, target, "euclidean")                       # [Q, T]
    valid = jnp.ones((q, t), bool)
    if target_active is not None:
        valid = valid & target_active[None, :]
    if exclude_self:
        valid = valid & ~jnp.eye(q, t, dtype=bool)
    idx = jnp.broadcast_to(jnp.arange(t, dtype=jnp.int32)[None], (q, t))
    return _select(d, idx, _inside(d, jnp.float32(radius), valid), k, jnp.int32(0))


def grid_shape(radius: float, world_size: float, n_targets: int) -> tuple[int, float]:
    """``(cells per side, cell side)`` of the grid for ``radius`` in a ``[0, world_size]^2``
    world: cells at least ``radius`` wide, at most ``4 n_targets + 16`` cells."""
    cap_side = max(1, math.isqrt(4 * n_targets + 16))
    side = cap_side if radius <= 0 else max(1, min(int(world_size // radius), cap_side))
    return side, float(world_size) / side


def knn_grid(query: jax.Array, target: jax.Array, radius: float, k: int, *, world_size: float,
             cell_capacity: int, target_active: jax.Array | None = None,
             exclude_self: bool = False) -> Neighbours:
    """:func:`knn_dense` through a cell grid, ``O(Q * cell_capacity)`` (module docstring).

    Args:
        query: ``[Q, 2]`` positions, normally inside ``[0, world_size]^2``; points outside go
            to the border cells, which stays exact (clipping cell coordinates never moves two
            points within one cell side more than one cell apart), only fuller.
        target: ``[T, 2]`` positions, same units.
        radius: static float; ``< 0`` finds nothing.
        k: neighbours listed per query (static).
        world_size: side of the square world, same units.
        cell_capacity: slots per cell (static); targets beyond it are counted in ``overflow``.
        target_active, exclude_self: as in :func:`knn_dense`.
    """
    q, t = query.shape[0], target.shape[0]
    if radius < 0 or t == 0:
        return _select(jnp.zeros((q, 0)), jnp.zeros((q, 0), jnp.int32), jnp.zeros((q, 0), bool), k,
                       jnp.int32(0))
    side, cell = grid_shape(radius, world_size, t)
    n_cells = side * side
    active = jnp.ones((t,), bool) if target_active is None else target_active

    def cell_xy(p):
        return jnp.clip(jnp.floor(p.astype(jnp.float32) / cell), 0, side - 1).astype(jnp.int32)

    txy = cell_xy(target)
    cid = jnp.where(active, txy[:, 1] * side + txy[:, 0], n_cells)           # inactive: no cell
    order = jnp.argsort(cid, stable=True).astype(jnp.int32)
    counts = jax.ops.segment_sum(jnp.ones((t,), jnp.int32), cid, num_segments=n_cells + 1)[:n_cells]
    start = jnp.cumsum(counts) - counts
    slot = jnp.arange(cell_capacity, dtype=jnp.int32)
    pos = jnp.minimum(start[:, None] + slot[None], t - 1)
    table = jnp.where(slot[None] < counts[:, None], order[pos], -1)           # [n_cells, cap]
    overflow = jnp.sum(jnp.maximum(counts - cell_capacity, 0)).astype(jnp.int32)

    qxy = cell_xy(query)
    off = jnp.array([(dx, dy) for dy in (-1, 0, 1) for dx in (-1, 0, 1)], jnp.int32)   # [9, 2]
    nxy = qxy[:, None, :] + off[None]                                          # [Q, 9, 2]
    ok = jnp.all((nxy >= 0) & (nxy < side), axis=-1)
    ncell = jnp.where(ok, nxy[..., 1] * side + nxy[..., 0], 0)
    cand = jnp.where(ok[..., None], table[ncell], -1).reshape(q, 9 * cell_capacity)   # [Q, C]
    valid = cand >= 0
    if exclude_self:
        valid = valid & (cand != jnp.arange(q, dtype=jnp.int32)[:, None])
    safe = jnp.maximum(cand, 0)
    # The arithmetic of locality.pairwise_distance (difference, then x*x + y*y, then sqrt),
    # so distances, and with them every "<= radius" decision, are bit-identical to dense.
    diff = query[:, None, :].astype(jnp.float32) - target[safe].astype(jnp.float32)
    d = jnp.sqrt(diff[..., 0] * diff[..., 0] + diff[..., 1] * diff[..., 1])
    return _select(d, safe, _inside(d, jnp.float32(radius), valid), k, overflow)


def knn(query: jax.Array, target: jax.Array, radius: float, k: int, *, world_size: float,
        cell_capacity: int, method: str = "auto", target_active: jax.Array | None = None,
        exclude_self: bool = False) -> Neighbours:
    """:func:`knn_dense` or :func:`knn_grid` by ``method``; ``"auto"`` picks the grid from
    :data:`GRID_FROM_PAIRS` query-target pairs on (static choice, same result without overflow)."""
    if method not in METHODS:
        raise ValueError(f"unknown neighbour search {method!r}; choose one of {METHODS}")
    if method == "auto":
        method = "grid" if query.shape[0] * target.shape[0] >= GRID_FROM_PAIRS else "dense"
    if method == "dense":
        return knn_dense(query, target, radius, k, target_active=target_active, exclude_self=exclude_self)
    return knn_grid(query, target, radius, k, world_size=world_size, cell_capacity=cell_capacity,
                    target_active=target_active, exclude_self=exclude_self)
