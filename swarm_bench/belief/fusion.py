"""Count-once fusion weights shared by the Gaussian and the categorical beliefs.

Inside a connected component of the communication graph, the members' *predicted*
beliefs fall into groups: members that were in one component at the previous step
merged there, so they hold the very same belief (the same information) and predict it
identically. Pooling must count each such group once, not once per member, or two agents
in permanent contact would multiply the same prior every step and collapse to zero
variance. :func:`pool_weights` gives each member ``j`` of agent ``i``'s component a weight
so that every distinct previous group gets one share, split equally among its members
(identical beliefs, so the split does not matter), and the shares of distinct groups are
proportional to a per-group information ``score`` (Gaussian: ``1 / trace(cov)``, the fast
covariance-intersection rule of Niehsen (2002); categorical: ``log(cells) - entropy``, the
information gained over the uniform prior, which gives an uninformative belief exactly
zero weight). Where every score is zero the groups get equal shares. Weights are
nonnegative and sum to one over the component, so pooling identical beliefs returns them
unchanged (idempotent), and the result does not depend on agent order.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp

from swarm_bench.core.components import component_sum, group_sizes
from swarm_bench.core.locality import same_component


def pool_weights(components: jax.Array, prev_components: jax.Array, score: jax.Array) -> jax.Array:
    """Pooling weights ``[n_agents(i), n_agents(j), n_entities]`` float32.

    Args:
        components: ``[n]`` int32 component labels now (``ts.info["components"]``).
        prev_components: ``[n]`` int32 labels at the previous step (members with equal
            labels there hold identical beliefs).
        score: ``[n, n_entities]`` nonnegative float32 information of member ``j``'s belief
            about entity ``e`` (larger = more weight).

    Returns:
        ``w[i, j, e]``: zero unless ``j`` is in ``i``'s component; sums to 1 over ``j``.
    """
    same_now = same_component(components)                                   # [n, n]
    same_group = jnp.logical_and(same_now, same_component(prev_components))   # [n, n]
    # Members of j's component that also share j's previous group (>= 1: j itself).
    group_size = jnp.sum(same_group, axis=1).astype(jnp.float32)             # [n]
    base = same_now.astype(jnp.float32) / group_size[None, :]                # [n, n]
    raw = base[:, :, None] * jnp.maximum(score, 0.0)[None, :, :]             # [n, n, E]
    tot = jnp.sum(raw, axis=1, keepdims=True)
    equal = jnp.broadcast_to(base[:, :, None], raw.shape)
    equal = equal / jnp.sum(equal, axis=1, keepdims=True)
    return jnp.where(tot > 0, raw / jnp.where(tot > 0, tot, 1.0), equal)


def member_weights(components: jax.Array, prev_components: jax.Array, score: jax.Array) -> jax.Array:
    """:func:`pool_weights` without the ``[n, n, E]`` tensor: ``[n, E]`` float32.

    ``pool_weights(...)[i, j, e]`` is zero outside ``i``'s component and, inside it, depends
    on ``j`` and the component only, so one weight per member suffices:
    ``pool_weights(...)[i, j, e] == member_weights(...)[j, e]`` whenever ``j`` is in ``i``'s
    component. Pooling is then ``component_sum(w * x, components)``
    (:func:`swarm_bench.core.components.component_sum`): ``O(n E log n)`` work (group sizes by
    sorting, totals by segment sums) instead of ``O(n^2 E)``. Equal to :func:`pool_weights`
    up to float rounding (the sums run in another order; tested).
    """
    gs = group_sizes(components, prev_components).astype(jnp.float32)             # [n]
    a = jnp.maximum(score, 0.0) / gs[:, None]                                      # [n, E]
    tot = component_sum(a, components)                                             # [n, E]
    b = 1.0 / gs
    equal = b / component_sum(b, components)                                       # [n]
    return jnp.where(tot > 0, a / jnp.where(tot > 0, tot, 1.0), equal[:, None])
