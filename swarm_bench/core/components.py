"""Connected components and per-component reductions without ``N x N`` matrices.

:func:`swarm_bench.core.locality.connected_components` squares the ``[n, n]`` adjacency
(``O(n^3 log n)`` beyond 32 agents). Here the graph is an edge list of static length ``E``
(``src``, ``dst``, ``valid``), typically the ``[n, K]`` neighbour table of
:mod:`swarm_bench.core.neighbours`, and the labels come from min-label hooking with pointer
jumping (Shiloach-Vishkin style) in ``O((n + E) log n)``:

- ``parent`` is a forest with ``parent[i] <= i`` (every pointer goes to a smaller index).
- Hook: for every valid edge ``(u, v)`` the larger of the roots' labels points to the smaller
  (a scatter-min, so concurrent hooks onto one root keep the smallest).
- Shortcut: ``parent = parent[parent]`` until every node points at its root (stars).
- Repeat until a round changes nothing. Every star with a neighbouring star either hooks or
  is hooked onto, so the number of stars per component at least halves per round.

At the fixed point every component is one star whose root is the smallest index in it (that
node can only point to itself), so the labels are exactly the canonical labels of
``connected_components``: the smallest agent index of the component.

Segment reductions (:func:`component_sum`, :func:`component_max`, :func:`group_sizes`) turn
"combine over my component" into ``jax.ops.segment_*`` over the labels, ``O(n)`` instead of
the ``[n, n]`` membership matrix. Everything has static shapes and works under ``jit``/``vmap``.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp


def edges_from_neighbours(neighbours: jax.Array) -> tuple[jax.Array, jax.Array, jax.Array]:
    """Edge list of a neighbour table ``[n, K]`` int32 (``-1`` = no neighbour in that slot).

    Returns ``(src [n*K], dst [n*K], valid [n*K] bool)``; edge ``(i, neighbours[i, k])``.
    The table need not be symmetric: components treat every edge as undirected.
    """
    n, k = neighbours.shape
    src = jnp.repeat(jnp.arange(n, dtype=jnp.int32), k)
    dst = neighbours.reshape(-1).astype(jnp.int32)
    return src, dst, dst >= 0


def edges_from_adjacency(adj: jax.Array) -> tuple[jax.Array, jax.Array, jax.Array]:
    """Edge list ``(src, dst, valid)`` of all ``n * n`` pairs of a dense ``[n, n]`` bool
    adjacency (for tests and small graphs; ``O(n^2)`` memory)."""
    n = adj.shape[-1]
    src = jnp.repeat(jnp.arange(n, dtype=jnp.int32), n)
    dst = jnp.tile(jnp.arange(n, dtype=jnp.int32), n)
    return src, dst, adj.reshape(-1).astype(bool)


def _shortcut(parent: jax.Array) -> jax.Array:
    """Pointer jumping until every node points at a root (``parent[parent] == parent``)."""
    def cond(p):
        return jnp.any(p[p] != p)

    return jax.lax.while_loop(cond, lambda p: p[p], parent)


def components_from_edges(src: jax.Array, dst: jax.Array, valid: jax.Array, n: int) -> jax.Array:
    """Canonical component labels ``[n]`` int32 of the undirected graph on ``n`` nodes.

    Args:
        src, dst: ``[E]`` int node indices of the edges (any value where not ``valid``).
        valid: ``[E]`` bool, the edge exists.
        n: number of nodes (static).

    Returns:
        ``labels[i]`` = smallest node index in ``i``'s component (isolated nodes: ``i``),
        equal to :func:`swarm_bench.core.locality.connected_components` of the same graph.
    """
    # Invalid edges become self loops on node 0, which never changes anything (0 is a root).
    src = jnp.where(valid, src, 0).astype(jnp.int32)
    dst = jnp.where(valid, dst, 0).astype(jnp.int32)
    parent0 = jnp.arange(n, dtype=jnp.int32)

    def body(carry):
        parent, _ = carry
        pu, pv = parent[src], parent[dst]
        lo, hi = jnp.minimum(pu, pv), jnp.maximum(pu, pv)
        # pu, pv are roots (the previous round ended with stars); hooking a root onto a
        # smaller root keeps parent[i] <= i, so no cycles can form.
        hooked = parent.at[hi].min(lo)
        new = _shortcut(hooked)
        return new, jnp.any(new != parent)

    labels, _ = jax.lax.while_loop(lambda c: c[1], body, (parent0, jnp.bool_(n > 0)))
    return labels


def components_from_neighbours(neighbours: jax.Array) -> jax.Array:
    """Canonical component labels ``[n]`` of the graph whose edges are the neighbour table
    ``[n, K]`` (``-1`` padding); see :func:`components_from_edges`."""
    return components_from_edges(*edges_from_neighbours(neighbours), neighbours.shape[0])


def components_dense(adj: jax.Array) -> jax.Array:
    """:func:`components_from_edges` on a dense ``[n, n]`` adjacency (tests, small ``n``)."""
    return components_from_edges(*edges_from_adjacency(adj), adj.shape[-1])


def component_sum(x: jax.Array, labels: jax.Array) -> jax.Array:
    """Sum of ``x`` ``[n, ...]`` over each agent's component, broadcast back: ``[n, ...]``.

    Labels are node indices in ``[0, n)`` (canonical labels), so they index ``n`` segments
    directly; ``O(n)`` work where ``same_component(labels) @ x`` is ``O(n^2)``.
    """
    n = labels.shape[0]
    return jax.ops.segment_sum(x, labels, num_segments=n)[labels]


def component_max(x: jax.Array, labels: jax.Array) -> jax.Array:
    """Maximum of ``x`` ``[n, ...]`` over each agent's component, broadcast back (bool: any)."""
    n = labels.shape[0]
    if x.dtype == jnp.bool_:
        return jax.ops.segment_max(x.astype(jnp.int32), labels, num_segments=n)[labels] > 0
    return jax.ops.segment_max(x, labels, num_segments=n)[labels]


def group_sizes(labels: jax.Array, prev_labels: jax.Array) -> jax.Array:
    """``[n]`` int32: how many agents share both agent ``i``'s label and its previous label.

    Sort-based (``O(n log n)``): the pair ``(labels, prev_labels)`` is sorted, equal runs
    are counted with a segment sum, and the counts are sent back to the agents. Equals
    ``sum(same_component(labels) & same_component(prev_labels), axis=1)``.
    """
    n = labels.shape[0]
    order = jnp.lexsort((prev_labels, labels))
    a, b = labels[order], prev_labels[order]
    new_run = jnp.concatenate([jnp.ones((1,), bool), (a[1:] != a[:-1]) | (b[1:] != b[:-1])])
    run = jnp.cumsum(new_run.astype(jnp.int32)) - 1                       # run id per sorted slot
    counts = jax.ops.segment_sum(jnp.ones((n,), jnp.int32), run, num_segments=n)
    return jnp.zeros((n,), jnp.int32).at[order].set(counts[run])
