"""Categorical grid beliefs for the grid tasks (``metric == "chebyshev"``).

Every agent ``i`` keeps, for every entity ``e`` (all agents, itself included, then all
targets), a distribution ``prob[i, e]`` over the ``G * G`` cells (row-major, cell
``r * G + c``), *conditional on the entity still being in the game*, and ``caught[i, e]``
the probability that the target has been caught / cut (0 for agents).

One step (:func:`filter_step`), for agent ``i`` with component members ``C(i)``:

1. Predict (:func:`predict`): the exact random-walk kernel: each cell's mass is spread
   equally over the moves that stay on the grid (stay included): 1/9 inside, 1/6 on an
   edge, 1/4 in a corner for 9 king moves; 1/5, 1/4, 1/3 for 5 moves (Lumberjacks
   agents); static entities (trees) use the identity (1 move).
2. Pool the members' predictions counting shared information once: members that merged
   at the previous step hold one belief and count once; distinct groups are fused by
   log-linear pooling ``p ~ prod_g p_g^{w_g}`` with weights summing to one (the
   categorical analogue of covariance intersection; weights proportional to the
   information ``log(cells) - entropy``, so a uniform belief gets weight 0; see
   :mod:`swarm_bench.belief.fusion`). It keeps the intersection of the supports
   (a cell excluded by any group stays excluded) and is idempotent.
3. Multiply in this step's evidence of every member (exact, observations are
   deterministic): cells inside any member's view are zeroed for entities nobody sees,
   then renormalised; the removed mass ``1 - Z`` updates ``caught`` by Bayes
   (``caught' = caught / (caught + (1 - caught) Z)``); ``Z = 0`` deduces a target caught.
   An entity seen by a member becomes one-hot on its cell (``caught = 0``); a target seen
   becoming inactive sets ``caught = 1``.

For members that share their previous belief ``p`` (the usual case, agents in contact),
steps 2-3 compute exactly ``normalise(p * prod_j mask_j)``: the normalised product of the
shared prediction and every member's 0/1 likelihood mask, each counted once. Merging a
belief with itself is a no-op.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
from flax import struct

from swarm_bench.belief.fusion import member_weights, pool_weights
from swarm_bench.core.components import component_max, component_sum
from swarm_bench.core.locality import same_component, within_radius

_LOGIT_CLIP = 20.0


@struct.dataclass
class CategoricalBelief:
    """Per-agent categorical beliefs.

    Attributes:
        prob: ``[n_agents, n_entities, G * G]`` float32, sums to 1 over cells.
        caught: ``[n_agents, n_entities]`` float32 probability the target left the game.
        value_known: ``[n_agents, n_entities]`` bool, the entity's value (tree strength)
            has been observed by the agent or a member it merged with.
    """

    prob: jax.Array
    caught: jax.Array
    value_known: jax.Array


def move_offsets(n_moves: int) -> np.ndarray:
    """``[n_moves, 2]`` int (row, col) offsets: 1 = stay, 5 = stay + 4-neighbourhood,
    9 = stay + king moves."""
    if n_moves == 1:
        return np.zeros((1, 2), np.int32)
    if n_moves == 5:
        return np.array([[0, 0], [1, 0], [0, -1], [-1, 0], [0, 1]], np.int32)
    if n_moves == 9:
        return np.array([[dr, dc] for dr in (-1, 0, 1) for dc in (-1, 0, 1)], np.int32)
    raise ValueError(f"random-walk kernel needs n_moves in (1, 5, 9), got {n_moves}")


def valid_moves(grid_size: int, n_moves: int) -> np.ndarray:
    """``[G, G]`` number of moves (stay included) that keep an entity on the grid."""
    g = np.arange(grid_size)
    r, c = np.meshgrid(g, g, indexing="ij")
    cnt = np.zeros((grid_size, grid_size), np.int32)
    for dr, dc in move_offsets(n_moves):
        cnt += ((r + dr >= 0) & (r + dr < grid_size) & (c + dc >= 0) & (c + dc < grid_size))
    return cnt


def random_walk(prob: jax.Array, grid_size: int, n_moves: int) -> jax.Array:
    """One random-walk step of ``prob`` ``[..., G * G]``: mass conserved exactly.

    Each cell sends ``1 / valid_moves`` of its mass along each valid move (stay
    included). Implemented as a handful of shifted adds (one per move, static).
    """
    g = grid_size
    lead = prob.shape[:-1]
    p = prob.reshape(*lead, g, g) / jnp.asarray(valid_moves(g, n_moves), jnp.float32)
    pad = jnp.pad(p, [(0, 0)] * len(lead) + [(1, 1), (1, 1)])
    out = jnp.zeros_like(p)
    for dr, dc in move_offsets(n_moves):
        # mass arriving at (r, c) by move (dr, dc) came from (r - dr, c - dc)
        out = out + pad[..., 1 - dr:1 - dr + g, 1 - dc:1 - dc + g]
    return out.reshape(*lead, g * g)


def transition_matrix(grid_size: int, n_moves: int) -> np.ndarray:
    """Dense ``[G*G, G*G]`` kernel ``T[from, to]`` (for tests and documentation)."""
    g = grid_size
    cnt = valid_moves(g, n_moves)
    t = np.zeros((g * g, g * g), np.float64)
    for r in range(g):
        for c in range(g):
            for dr, dc in move_offsets(n_moves):
                if 0 <= r + dr < g and 0 <= c + dc < g:
                    t[r * g + c, (r + dr) * g + c + dc] += 1.0 / cnt[r, c]
    return t


def cell_coords(grid_size: int) -> jax.Array:
    """``[G*G, 2]`` float32 (row, col) of every cell, row-major."""
    g = np.arange(grid_size)
    r, c = np.meshgrid(g, g, indexing="ij")
    return jnp.asarray(np.stack([r.ravel(), c.ravel()], -1), jnp.float32)


def cell_index(pos: jax.Array, grid_size: int) -> jax.Array:
    """Row-major cell index ``[...]`` int32 of (row, col) positions ``[..., 2]``."""
    p = jnp.clip(jnp.round(pos).astype(jnp.int32), 0, grid_size - 1)
    return p[..., 0] * grid_size + p[..., 1]


def prior(n_agents: int, n_entities: int, grid_size: int) -> CategoricalBelief:
    """Uniform over cells, nothing caught, no value known."""
    c = grid_size * grid_size
    return CategoricalBelief(
        jnp.full((n_agents, n_entities, c), 1.0 / c, jnp.float32),
        jnp.zeros((n_agents, n_entities), jnp.float32),
        jnp.zeros((n_agents, n_entities), bool),
    )


def predict(b: CategoricalBelief, grid_size: int, n_agents: int, agent_moves: int,
            target_moves: int, hazard: float = 0.0) -> CategoricalBelief:
    """Random-walk prediction: agents (first ``n_agents`` entities) with ``agent_moves``,
    targets with ``target_moves`` (1 = static). ``hazard``: per-step unseen-catch prob."""
    ag = random_walk(b.prob[:, :n_agents], grid_size, agent_moves)
    tg = random_walk(b.prob[:, n_agents:], grid_size, target_moves)
    caught = b.caught + (1.0 - b.caught) * jnp.float32(hazard)
    caught = caught.at[:, :n_agents].set(0.0)
    return b.replace(prob=jnp.concatenate([ag, tg], axis=1), caught=caught)


def entropy(prob: jax.Array) -> jax.Array:
    """Shannon entropy in nats over the last axis (0 log 0 = 0)."""
    return -jnp.sum(jnp.where(prob > 0, prob * jnp.log(jnp.where(prob > 0, prob, 1.0)), 0.0), -1)


def pool(b: CategoricalBelief, components: jax.Array, prev_components: jax.Array) -> CategoricalBelief:
    """Count-once log-linear pooling inside each component (see module docstring).

    Falls back to the weighted arithmetic mean where the groups' supports do not
    intersect (contradictory beliefs, impossible under a correct motion model).
    """
    score = jnp.log(jnp.float32(b.prob.shape[-1])) - entropy(b.prob)      # [n, E] nats gained
    score = jnp.where(score < 1e-5, 0.0, score)  # float noise on a uniform belief is no information
    w = pool_weights(components, prev_components, score)                  # [i, j, E]
    pos = b.prob > 0
    logp = jnp.log(jnp.where(pos, b.prob, 1.0))
    pooled_log = jnp.einsum("ije,jec->iec", w, logp)
    excluded = jnp.einsum("ije,jec->iec", (w > 0).astype(jnp.float32), (~pos).astype(jnp.float32)) > 0.5
    pooled_log = jnp.where(excluded, -jnp.inf, pooled_log)
    top = jnp.max(pooled_log, axis=-1, keepdims=True)
    ok = jnp.isfinite(top)
    geo = jnp.where(excluded, 0.0, jnp.exp(pooled_log - jnp.where(ok, top, 0.0)))
    geo = geo / jnp.maximum(jnp.sum(geo, -1, keepdims=True), 1e-30)
    lin = jnp.einsum("ije,jec->iec", w, b.prob)
    prob = jnp.where(ok, geo, lin)
    p = jnp.clip(b.caught, 0.0, 1.0)
    logit = jnp.clip(jnp.log(p) - jnp.log1p(-p), -_LOGIT_CLIP, _LOGIT_CLIP)
    caught = jax.nn.sigmoid(jnp.einsum("ije,je->ie", w, logit))
    caught = jnp.where(caught < 1e-8, 0.0, jnp.where(caught > 1 - 1e-8, 1.0, caught))
    known = jnp.einsum("ije,je->ie", (w > 0).astype(jnp.float32), b.value_known.astype(jnp.float32)) > 0.5
    return CategoricalBelief(prob, caught, known)


def pool_segments(b: CategoricalBelief, components: jax.Array, prev_components: jax.Array
                  ) -> CategoricalBelief:
    """:func:`pool` by segment reductions over the component labels (no ``[n, n, E]`` weights):
    ``O(n E C log n)`` for ``C`` cells. Equal to :func:`pool` up to float rounding (tested)."""
    score = jnp.log(jnp.float32(b.prob.shape[-1])) - entropy(b.prob)      # [n, E] nats gained
    score = jnp.where(score < 1e-5, 0.0, score)
    w = member_weights(components, prev_components, score)                # [j, E]
    used = w > 0                                                          # j counts for e
    pos = b.prob > 0
    logp = jnp.log(jnp.where(pos, b.prob, 1.0))
    pooled_log = component_sum(w[..., None] * logp, components)
    excluded = component_max(used[..., None] & ~pos, components)
    pooled_log = jnp.where(excluded, -jnp.inf, pooled_log)
    top = jnp.max(pooled_log, axis=-1, keepdims=True)
    ok = jnp.isfinite(top)
    geo = jnp.where(excluded, 0.0, jnp.exp(pooled_log - jnp.where(ok, top, 0.0)))
    geo = geo / jnp.maximum(jnp.sum(geo, -1, keepdims=True), 1e-30)
    lin = component_sum(w[..., None] * b.prob, components)
    prob = jnp.where(ok, geo, lin)
    p = jnp.clip(b.caught, 0.0, 1.0)
    logit = jnp.clip(jnp.log(p) - jnp.log1p(-p), -_LOGIT_CLIP, _LOGIT_CLIP)
    caught = jax.nn.sigmoid(component_sum(w * logit, components))
    caught = jnp.where(caught < 1e-8, 0.0, jnp.where(caught > 1 - 1e-8, 1.0, caught))
    known = component_max(used & b.value_known, components)
    return CategoricalBelief(prob, caught, known)


def view_mask(agent_pos: jax.Array, grid_size: int, obs_radius: float) -> jax.Array:
    """``[n, G*G]`` bool: cells inside each agent's (2r+1)^2 Chebyshev window."""
    return within_radius(agent_pos, cell_coords(grid_size), obs_radius, "chebyshev")


def filter_step(pred: CategoricalBelief, *, components: jax.Array, prev_components: jax.Array,
                agent_pos: jax.Array, entity_pos: jax.Array, seen: jax.Array,
                witnessed_caught: jax.Array, is_target: jax.Array, obs_radius: float,
                grid_size: int) -> CategoricalBelief:
    """Pool the members' predictions and apply every member's evidence of this step.

    Args:
        pred: predicted beliefs (:func:`predict`).
        components: ``[n]`` labels now.
        prev_components: ``[n]`` labels at the previous step.
        agent_pos: ``[n, 2]`` observer cells; entity_pos: ``[E, 2]`` true entity cells.
        seen: ``[n, E]`` bool agent ``j`` observes entity ``e`` (active) now.
        witnessed_caught: ``[n, E]`` bool agent ``j`` sees target ``e`` get caught/cut.
        is_target: ``[E]`` bool. obs_radius: cells. grid_size: G.
    """
    pooled = pool(pred, components, prev_components)
    member = same_component(components).astype(jnp.float32)
    seen_i = (member @ seen.astype(jnp.float32)) > 0.5                    # [i, E]
    caught_i = (member @ witnessed_caught.astype(jnp.float32)) > 0.5
    viewed = (member @ view_mask(agent_pos, grid_size, obs_radius).astype(jnp.float32)) > 0.5  # [i, C]
    kept = jnp.where(viewed[:, None, :], 0.0, pooled.prob)
    z = jnp.sum(kept, -1)                                                 # [i, E]
    empty = z <= 1e-12
    unviewed = (~viewed).astype(jnp.float32)
    fallback = jnp.where(is_target[None, :, None], pooled.prob,
                         (unviewed / jnp.maximum(jnp.sum(unviewed, -1, keepdims=True), 1.0))[:, None, :])
    prob = jnp.where(empty[..., None], fallback, kept / jnp.maximum(z, 1e-30)[..., None])
    c = pooled.caught
    c_abs = jnp.where(empty, jnp.where(is_target[None, :], 1.0, c), c / jnp.maximum(c + (1.0 - c) * z, 1e-30))
    onehot = jax.nn.one_hot(cell_index(entity_pos, grid_size), grid_size * grid_size, dtype=jnp.float32)
    prob = jnp.where(seen_i[..., None], onehot[None], prob)
    prob = jnp.where(caught_i[..., None], onehot[None], prob)
    caught = jnp.where(seen_i, 0.0, jnp.where(caught_i, 1.0, c_abs))
    caught = jnp.where(is_target[None, :], caught, 0.0)
    known = pooled.value_known | seen_i
    return CategoricalBelief(prob, caught, known)


def metrics(b: CategoricalBelief, entity_pos: jax.Array, tracked: jax.Array,
            grid_size: int, level: float = 0.95) -> dict[str, jax.Array]:
    """Belief-quality metrics per agent over its tracked entities (``tracked`` ``[n, E]``).

    ``belief_error``: Euclidean distance in cells between the expected position and the
    true cell; ``belief_nll``: ``-log((1 - caught) p(true cell))`` (probabilities floored
    at 1e-8, so a wrongly excluded truth costs 18.4 nats); ``belief_calibration``:
    fraction of truths inside the top-mass set (the fewest most-probable cells holding
    ``level`` of the mass: the true cell is inside iff the cells strictly more probable
    than it hold less than ``level``). Each ``[n]``.
    """
    coords = cell_coords(grid_size)
    expected = jnp.einsum("iec,cd->ied", b.prob, coords)
    x = jnp.round(entity_pos).astype(jnp.float32)
    err = jnp.sqrt(jnp.sum((expected - x[None]) ** 2, -1))
    idx = cell_index(entity_pos, grid_size)
    gather = jnp.broadcast_to(idx[None, :, None], b.prob.shape[:2] + (1,))
    pt = jnp.take_along_axis(b.prob, gather, -1)[..., 0]
    nll = -(jnp.log(jnp.maximum(pt, 1e-8)) + jnp.log(jnp.maximum(1.0 - b.caught, 1e-8)))
    above = jnp.sum(jnp.where(b.prob > pt[..., None], b.prob, 0.0), -1)
    inside = jnp.logical_and(above < level, pt > 0)
    t = tracked.astype(jnp.float32)
    cnt = jnp.maximum(jnp.sum(t, -1), 1.0)
    avg = lambda v: jnp.sum(v * t, -1) / cnt
    return {"belief_error": avg(err), "belief_nll": avg(nll), "belief_calibration": avg(inside)}


def crop(maps: jax.Array, agent_pos: jax.Array, grid_size: int, radius: int) -> jax.Array:
    """Re-centre ``maps`` ``[n, k, G, G]`` on each agent and crop to ``(2R+1)^2``.

    Returns ``[n, k, 2R+1, 2R+1]``; cells off the grid read 0. Agent ``i`` gets the
    window of its own maps ``maps[i]`` centred on its cell ``agent_pos[i]``.
    """
    r = int(radius)
    pad = jnp.pad(maps, [(0, 0), (0, 0), (r, r), (r, r)])
    cell = jnp.clip(jnp.round(agent_pos).astype(jnp.int32), 0, grid_size - 1)
    size = 2 * r + 1

    def one(m, rc):
        return jax.lax.dynamic_slice(m, (0, rc[0], rc[1]), (m.shape[0], size, size))

    return jax.vmap(one)(pad, cell)


def features(b: CategoricalBelief, agent_pos: jax.Array, others: jax.Array, n_agents: int,
             grid_size: int, radius: int, values: jax.Array | None = None,
             value_prior: float = 0.0, value_scale: float = 1.0) -> jax.Array:
    """Policy features ``[n, n_maps * (2R+1)^2]`` float32, maps re-centred and cropped.

    Maps, in order: one per other agent (``others`` ``[n, n-1]`` indices, index order),
    the summed map of all targets weighted by ``1 - caught`` (expected number of active
    targets per cell) and, when ``values`` ``[M]`` is given (Lumberjacks tree strengths),
    the expected value per cell ``sum_m (1 - caught_m) p_m v_m / value_scale`` with
    ``v_m`` the true value where known to the agent and ``value_prior`` elsewhere.
    """
    g = grid_size
    n = b.prob.shape[0]
    maps = b.prob.reshape(n, -1, g, g)
    ag = jnp.take_along_axis(maps[:, :n_agents], others[:, :, None, None], axis=1)
    alive = (1.0 - b.caught[:, n_agents:])[..., None, None] * maps[:, n_agents:]
    out = [ag, jnp.sum(alive, axis=1, keepdims=True)]
    if values is not None:
        v = jnp.where(b.value_known[:, n_agents:], values[None, :], value_prior) / value_scale
        out.append(jnp.sum(alive * v[..., None, None], axis=1, keepdims=True))
    stacked = jnp.concatenate(out, axis=1)
    return crop(stacked, agent_pos, g, radius).reshape(n, -1).astype(jnp.float32)


def feature_size(n_agents: int, radius: int, with_values: bool) -> int:
    """Length of :func:`features` per agent."""
    n_maps = (n_agents - 1) + 1 + int(with_values)
    return n_maps * (2 * radius + 1) ** 2
