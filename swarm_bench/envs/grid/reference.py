"""The grid tasks' scripted reference policies (what ``--policy greedy`` runs on them).

Both read the full state (every target's position, every agent's position, the task's
own rules), not only an agent's observation window: they are the scripted yardstick of
normalised scores (0 = the worse, 1 = the better of random and this policy), so they
must be a strong, simple baseline, not a decentralised learner's equal. The old
"chase the nearest seen target" rules scored far below random on catmouse-grid (the
mouse moves first, so a cat stepping onto the mouse's current cell always lands where
the mouse was) and let Lumberjacks agents wait forever on trees too strong to cut alone.

- :func:`catmouse_intercept`: every cat moves to the cell where the expected number of
  mice it catches this step is largest, computed exactly from the mouse rule
  (:func:`mouse_next_cell_probs`); cats choose in index order and a later cat does not
  count the mass an earlier cat already covers. When no reachable cell has any mass, a cat
  closes in on its nearest mouse not claimed by a lower-index cat (ties broken by a small
  random jitter drawn from ``key``).
- :func:`lumberjacks_gather`: all agents walk to one tree (the uncut tree with the least
  summed Manhattan distance to them), so every tree gets every agent, whatever its
  strength; under the ``"swarm"`` rules (only agents on the cell are paid) an agent next
  to the tree waits until every agent is at most one move away, so they step on together.

Static shapes throughout; the cats' sequential choice is a ``lax.scan`` over cats.
"""

from __future__ import annotations

from typing import Any

import jax
import jax.numpy as jnp

from swarm_bench.core import locality
from swarm_bench.envs.grid.common import KING_MOVES, first_on_cell, in_grid

#: Jitter added to the cats' move scores to break ties at random (far below 1/9, the
#: smallest nonzero catch probability of a move, and below one cell of distance).
_TIE_JITTER = 1e-3


def mouse_next_cell_probs(cfg: Any, cat_pos: jax.Array, mouse_pos: jax.Array,
                          caught: jax.Array) -> jax.Array:
    """``[n_mice, 9]`` probability that each mouse ends this step on ``pos + KING_MOVES[k]``.

    The exact marginal law of the catmouse-grid mouse rule (module docstring of
    :mod:`swarm_bench.envs.grid.catmouse`) given the cats' current cells: wander (9 moves
    uniformly, off-grid = stay) when no cat is within ``mouse_radius``; else one seen cat
    uniformly (``rules="paper-code"``: one seen cat-holding cell), then directly away if
    on the grid, else uniformly among the king moves that raise the Manhattan distance,
    else stay. Caught mice get all-zero rows. Rows of uncaught mice sum to 1.
    """
    moves = jnp.asarray(KING_MOVES)
    k_moves = moves.shape[0]
    seen = locality.observation_mask(mouse_pos, cat_pos, cfg.mouse_radius, "chebyshev")  # [m, n]
    if cfg.rules == "paper-code":
        seen = seen & first_on_cell(cat_pos)[None, :]
    n_seen = jnp.sum(seen, axis=1)
    cand = mouse_pos[:, None, :] + moves[None]                           # [m, 9, 2]
    on_grid = in_grid(cand, cfg.grid_size)                               # [m, 9]
    stay = jnp.zeros((k_moves,), jnp.float32).at[0].set(1.0)
    wander = on_grid.astype(jnp.float32) / k_moves
    wander = wander + stay * (1.0 - jnp.sum(wander, axis=1, keepdims=True))
    away = jnp.sign(mouse_pos[:, None, :] - cat_pos[None, :, :])         # [m, n, 2]
    away_idx = jnp.argmax(jnp.all(moves[None, None] == away[:, :, None, :], axis=-1), axis=-1)
    away_ok = jnp.take_along_axis(on_grid, away_idx, axis=1) & (away_idx != 0)  # [m, n]
    manhattan = lambda a, b: jnp.sum(jnp.abs(a - b), axis=-1)
    d_now = manhattan(mouse_pos[:, None, :], cat_pos[None])              # [m, n]
    d_new = manhattan(cand[:, None], cat_pos[None, :, None, :])          # [m, n, 9]
    better = on_grid[:, None] & (d_new > d_now[..., None]) & (jnp.arange(k_moves) > 0)
    n_better = jnp.sum(better, axis=-1, keepdims=True)
    fallback = jnp.where(n_better > 0, better / jnp.maximum(n_better, 1), stay)
    flee_from = jnp.where(away_ok[..., None], jax.nn.one_hot(away_idx, k_moves), fallback)  # [m, n, 9]
    flee = jnp.sum(flee_from * seen[..., None], axis=1) / jnp.maximum(n_seen, 1)[:, None]
    p = jnp.where((n_seen > 0)[:, None], flee, wander)
    return jnp.where(caught[:, None], 0.0, p)


def catmouse_intercept(cfg: Any, cat_pos: jax.Array, mouse_pos: jax.Array, caught: jax.Array,
                       key: jax.Array) -> jax.Array:
    """``[n_cats]`` int32 king-move ids of the intercepting reference (module docstring)."""
    g = cfg.grid_size
    moves = jnp.asarray(KING_MOVES)
    p = mouse_next_cell_probs(cfg, cat_pos, mouse_pos, caught)            # [m, 9]
    cand = mouse_pos[:, None, :] + moves[None]
    cell = jnp.where(in_grid(cand, g), cand[..., 0] * g + cand[..., 1], g * g)  # off-grid -> spare
    mass = jnp.sum(jax.nn.one_hot(cell, g * g + 1) * p[..., None], axis=1)[:, : g * g]  # [m, G^2]
    dest = jnp.clip(cat_pos[:, None, :] + moves[None], 0, g - 1)         # [n, 9, 2]
    dest_cell = dest[..., 0] * g + dest[..., 1]
    jitter = _TIE_JITTER * jax.random.uniform(key, dest_cell.shape)
    alive = ~caught

    def choose(carry, i):
        mass, claimed = carry
        gain = jnp.sum(mass[:, dest_cell[i]], axis=0)                    # [9] expected catches
        free = alive & ~claimed
        pool = jnp.where(jnp.any(free), free, alive)
        d = jnp.max(jnp.abs(mouse_pos - cat_pos[i]), axis=-1)
        target = jnp.argmin(jnp.where(pool, d, jnp.iinfo(jnp.int32).max))
        closer = -jnp.max(jnp.abs(dest[i] - mouse_pos[target]), axis=-1).astype(jnp.float32)
        score = jnp.where(jnp.max(gain) > 0, gain, closer) + jitter[i]
        a = jnp.argmax(score)
        # Mass on the chosen cell is caught by this cat if it is caught at all.
        return (mass.at[:, dest_cell[i, a]].set(0.0), claimed.at[target].set(True)), a

    _, actions = jax.lax.scan(choose, (mass, jnp.zeros_like(alive)), jnp.arange(cat_pos.shape[0]))
    return actions.astype(jnp.int32)


def lumberjacks_gather(cfg: Any, agent_pos: jax.Array, tree_pos: jax.Array,
                       tree_cut: jax.Array) -> jax.Array:
    """``[n_agents]`` int32 action ids (noop, down, left, up, right) of the gathering reference."""
    rel = tree_pos[None] - agent_pos[:, None]                             # [n, m, 2]
    manhattan = jnp.sum(jnp.abs(rel), axis=-1)                           # [n, m]
    total = jnp.where(tree_cut, jnp.iinfo(jnp.int32).max, jnp.sum(manhattan, axis=0))
    target = jnp.argmin(total)                                           # ties -> lowest index
    d = rel[:, target]
    dist = manhattan[:, target]
    vertical = jnp.abs(d[:, 0]) >= jnp.abs(d[:, 1])
    # Action ids (lumberjacks ACTION_NAMES / CROSS_MOVES): 1 down (+row), 2 left, 3 up, 4 right (+col).
    toward = jnp.where(vertical, jnp.where(d[:, 0] > 0, 1, 3), jnp.where(d[:, 1] > 0, 4, 2))
    toward = jnp.where(dist == 0, 0, toward)
    if cfg.rules != "paper-code":
        # Only agents on the cell are paid: step on together.
        toward = jnp.where((dist == 1) & ~jnp.all(dist <= 1), 0, toward)
    return toward.astype(jnp.int32)
