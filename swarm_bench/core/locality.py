"""Locality of observation and communication (Definition 1 of the paper).

One module, shared by every task: who sees whom, who talks to whom, and the partition
C_t of agents into connected components of the communication graph. Everything has
static shapes and works inside ``jit``/``vmap``.

Distances: ``"chebyshev"`` (grid tasks: the (2r+1)x(2r+1) window) and ``"euclidean"``
(continuous tasks: a disc). An entity at exactly the radius is inside (``<=``).
A radius of ``-1`` (any negative value) means "nobody": no observation of others, no
communication; the paper's experiments use ``-1`` to switch communication off.
Communication is computed from positions and the communication radius only, independent
of observation (the original code let agents talk only to agents they also observed).
"""

from __future__ import annotations

import functools
import math

import jax
import jax.numpy as jnp

METRICS = ("chebyshev", "euclidean")


def pairwise_distance(a: jax.Array, b: jax.Array, metric: str) -> jax.Array:
    """Distances between every row of ``a`` ``[n, d]`` and every row of ``b`` ``[m, d]``.

    Returns ``[n, m]`` float32 (Chebyshev: max over axes of |a - b|; Euclidean: L2),
    in the units of the positions (cells or metres).
    """
    if metric not in METRICS:
        raise ValueError(f"unknown metric {metric!r}; choose one of {METRICS}")
    diff = a[:, None, :].astype(jnp.float32) - b[None, :, :].astype(jnp.float32)
    # The coordinate axis is tiny (2 in every task) and is folded by hand: XLA's CPU
    # backend hands a float reduction over it to YNNPACK, which took 8% of a whole
    # catmouse-grid step for this one max (vmapped, batch 4096, 2-core CPU); an unrolled
    # maximum/add fuses with its neighbours. Same values (a 2-term sum has one order).
    coords = [diff[..., k] for k in range(diff.shape[-1])]
    if metric == "chebyshev":
        return functools.reduce(jnp.maximum, [jnp.abs(c) for c in coords])
    # sqrt of a sum of squares; exact zeros on the diagonal are fine (no gradient use).
    return jnp.sqrt(functools.reduce(jnp.add, [c * c for c in coords]))


def within_radius(a: jax.Array, b: jax.Array, radius: float | jax.Array, metric: str) -> jax.Array:
    """``[n, m]`` bool: row i of ``a`` is within ``radius`` of row j of ``b``.

    A negative radius gives all False. Per entity: each pair is decided on its own.
    """
    radius = jnp.asarray(radius, jnp.float32)
    d = pairwise_distance(a, b, metric)
    return jnp.logical_and(radius >= 0, d <= radius)


def observation_mask(
    observer_pos: jax.Array,
    target_pos: jax.Array,
    radius: float | jax.Array,
    metric: str,
    target_active: jax.Array | None = None,
) -> jax.Array:
    """Which targets each observer sees: ``[n_observers, n_targets]`` bool.

    ``target_active`` (``[n_targets]`` bool, optional) removes inactive targets
    (e.g. caught mice) from every view.
    """
    mask = within_radius(observer_pos, target_pos, radius, metric)
    if target_active is not None:
        mask = jnp.logical_and(mask, target_active[None, :])
    return mask


def communication_graph(pos: jax.Array, radius: float | jax.Array, metric: str) -> jax.Array:
    """Communication adjacency ``[n, n]`` bool from agent positions ``[n, d]``.

    Symmetric, no self loops; ``radius < 0`` gives an empty graph.
    """
    n = pos.shape[0]
    adj = within_radius(pos, pos, radius, metric)
    return jnp.logical_and(adj, ~jnp.eye(n, dtype=bool))


def reachability(adj: jax.Array) -> jax.Array:
    """Transitive closure of ``adj`` ``[n, n]`` including self: ``[n, n]`` bool.

    Repeated squaring of (A + I), ceil(log2 n) boolean products. Up to 32 agents each
    row is one uint32 bit mask and a product is ``[n, n]`` shifts, selects and ors that
    XLA fuses into a single kernel (:func:`_reachability_bits`); beyond, a float matmul
    per product (:func:`_reachability_matmul`). The two agree exactly (tested).
    """
    if adj.shape[-1] <= 32:
        return _unpack_rows(_reachability_bits(adj), adj.shape[-1])
    return _reachability_matmul(adj)


def _reachability_matmul(adj: jax.Array) -> jax.Array:
    """:func:`reachability` by float matmuls (any n)."""
    n = adj.shape[-1]
    r = jnp.logical_or(adj, jnp.eye(n, dtype=bool))
    for _ in range(_squarings(n)):
        rf = r.astype(jnp.float32)
        r = (rf @ rf) > 0.5
    return r


def _squarings(n: int) -> int:
    return max(1, math.ceil(math.log2(max(n, 2))))


def _reachability_bits(adj: jax.Array) -> jax.Array:
    """``[n]`` uint32: bit j of row i is set iff j is reachable from i (self included), n <= 32.

    Why: at 16 agents the four batched 16 x 16 float matmuls of the squaring were 9% of a
    whole catmouse-continuous step on an H100 (batch 32768), memory-bound on their
    ``[B, 16, 16]`` float operands; bit rows keep the operand at ``[B, 16]``.
    """
    n = adj.shape[-1]
    bit = jnp.uint32(1) << jnp.arange(n, dtype=jnp.uint32)  # [n]
    closed = jnp.logical_or(adj, jnp.eye(n, dtype=bool))
    rows = _or_reduce(jnp.where(closed, bit[None, :], jnp.uint32(0)))
    for _ in range(_squarings(n)):
        # (R o R)[i] = OR of rows[j] over every j that row i reaches.
        has = (rows[:, None] & bit[None, :]) != 0  # [n, n]
        rows = _or_reduce(jnp.where(has, rows[None, :], jnp.uint32(0)))
    return rows


def _or_reduce(x: jax.Array) -> jax.Array:
    """Bitwise OR over the last axis of a uint32 array."""
    return jax.lax.reduce(x, jnp.uint32(0), jax.lax.bitwise_or, (x.ndim - 1,))


def _unpack_rows(rows: jax.Array, n: int) -> jax.Array:
    """``[n]`` uint32 bit rows -> ``[n, n]`` bool."""
    return (rows[:, None] >> jnp.arange(n, dtype=jnp.uint32)[None, :]) & 1 == 1


def connected_components(adj: jax.Array) -> jax.Array:
    """Component labels ``[n]`` int32 of the undirected graph ``adj`` ``[n, n]``.

    The label of an agent is the smallest agent index in its component, so labels are
    canonical (two partitions are equal iff their label arrays are equal).
    """
    n = adj.shape[-1]
    if n <= 32:
        rows = _reachability_bits(adj)
        # Lowest set bit = smallest reachable index (count trailing zeros of rows & -rows).
        low = rows & (~rows + jnp.uint32(1))
        return (31 - jax.lax.clz(low)).astype(jnp.int32)
    return jnp.argmax(_reachability_matmul(adj), axis=-1).astype(jnp.int32)


def connected_components_propagation(adj: jax.Array) -> jax.Array:
    """Same partition as :func:`connected_components`, by min-label propagation.

    Each round every agent takes the minimum label among itself and its neighbours;
    ``n - 1`` rounds always suffice (a path has at most n - 1 edges). O(n^2) per round,
    cheaper than repeated squaring for large n on the CPU. Kept as an independent
    implementation to cross-check the default one in tests.
    """
    n = adj.shape[-1]
    labels = jnp.arange(n, dtype=jnp.int32)
    big = jnp.int32(n)

    def body(_, lab):
        neigh = jnp.where(adj, lab[None, :], big)
        return jnp.minimum(lab, jnp.min(neigh, axis=-1))

    return jax.lax.fori_loop(0, max(n - 1, 0), body, labels)


def same_component(components: jax.Array) -> jax.Array:
    """``[n, n]`` bool: agents i and j share a component (includes i == j)."""
    return components[:, None] == components[None, :]


def locality_info(pos: jax.Array, comm_radius: float | jax.Array, metric: str) -> dict[str, jax.Array]:
    """The ``comm`` and ``components`` entries every task puts in ``Timestep.info``."""
    comm = communication_graph(pos, comm_radius, metric)
    return {"comm": comm, "components": connected_components(comm)}


def comm_adjacency(info: dict) -> jax.Array:
    """The ``[n, n]`` bool communication adjacency of a timestep's ``info``.

    Dense tasks store it as ``info["comm"]``; swarm tasks store a neighbour table
    ``info["comm_neighbours"]`` ``[n, K]`` int32 (``-1`` padding) instead, expanded here into
    the symmetric adjacency (an edge listed by either end). ``O(n^2)``: for adapters and
    rendering, not for hot paths.
    """
    if "comm" in info:
        return jnp.asarray(info["comm"])
    nb = jnp.asarray(info["comm_neighbours"])
    n = nb.shape[-2]
    rows = jnp.broadcast_to(jnp.arange(n)[:, None], nb.shape)
    adj = jnp.zeros((n, n), bool).at[rows, jnp.where(nb >= 0, nb, n)].set(True, mode="drop")
    return adj | adj.T
