"""Discrete Cat & Mouse (``catmouse-grid-v0``): cats catch evasive mice on a grid.

The paper's discrete task with the rules of its original code (see the task card
``docs/tasks/catmouse-grid.md``). One step:

1. every uncaught mouse moves (evasion rule below), each with its own random draw, so
   mice on one cell can split up;
2. every cat moves by its action (9 actions: stay + 8 king moves, clipped to the grid;
   an id outside 0..8 is a ``ValueError`` when concrete and a stay under ``jit``);
3. every cell holding at least one cat and one uncaught mouse catches all mice there;
   each cat is paid ``catch_reward`` per mouse caught on its cell, and every cat pays
   ``step_cost`` per step.

Mouse rule: a mouse scans the Chebyshev window of radius ``mouse_radius`` for cats.
None seen: one of the 9 moves uniformly at random, staying put if that move would leave
the grid. Otherwise it picks one seen cat uniformly at random and steps directly away
(sign of the offset per axis) if that cell is on the grid; else uniformly among the
king moves that stay on the grid and strictly increase the Manhattan distance to that
cat; else it stays.

``rules="paper-code"`` switches to the paper's original code (task card, "Rule sets"):
catches pay ``catch_reward * n_cats`` per mouse, mice on one cell share one draw (they
move together), a mouse flees from a seen cat-holding *cell* chosen uniformly (not from
a cat: two cats on one cell count once) and episodes last at most 50 steps. The default
``"swarm"`` rules and their random stream are unchanged by the switch.
"""

from __future__ import annotations

import dataclasses

import jax
import jax.numpy as jnp
from flax import struct
from gymnasium import spaces

from swarm_bench.core import locality, rng
from swarm_bench.core.config import param
from swarm_bench.core.spaces import layout_box
from swarm_bench.core.types import (
    Env,
    LocalityView,
    Timestep,
    hold_after_end,
    reward_terms_info,
    total_reward,
    zero_after_end,
)
from swarm_bench.envs.grid import reference
from swarm_bench.envs.grid.common import (
    KING_MOVES,
    cell_counts,
    check_rules,
    choice_from_bits,
    distinct_cells,
    first_on_cell,
    in_grid,
    index_from_bits,
    rules_param,
    valid_action_ids,
    window_hits,
)

#: Names of the action ids (``KING_MOVES`` order; rows grow downwards).
ACTION_NAMES = ("stay", "up-left", "up", "up-right", "left", "right", "down-left", "down", "down-right")


@dataclasses.dataclass(frozen=True)
class CatMouseGridConfig:
    """Parameters of discrete Cat & Mouse (units: cells and steps)."""

    grid_size: int = param(4, lo=2, hi=64, doc="side of the square grid, cells")
    n_cats: int = param(2, lo=1, hi=32, doc="number of cats (learning agents)")
    n_mice: int = param(6, lo=1, hi=256, doc="number of mice")
    obs_radius: int = param(1, lo=0, hi=64, doc="cats see the (2r+1)^2 Chebyshev window")
    comm_radius: int = param(1, lo=0, hi=128, allow=(-1,), doc="Chebyshev talk radius; -1 = none")
    mouse_radius: int = param(1, lo=0, hi=64, doc="mice sense cats within this Chebyshev radius")
    step_cost: float = param(-1.0, lo=-100.0, hi=0.0, doc="reward added to every cat every step")
    catch_reward: float = param(10.0, lo=0.0, hi=1000.0, doc="paid per caught mouse to each cat on its cell")
    max_steps: int = param(50, lo=1, hi=100_000, doc="episode limit (truncation), steps")
    rules: str = rules_param()

    def check(self) -> None:
        """Cross-field rules: all entities start on distinct cells; paper-code <= 50 steps."""
        check_rules("catmouse-grid", self.rules, self.max_steps)
        cells = self.grid_size**2
        if self.n_cats + self.n_mice > cells:
            raise ValueError(
                f"catmouse-grid: n_cats + n_mice = {self.n_cats + self.n_mice} exceeds the "
                f"{cells} cells of a {self.grid_size}x{self.grid_size} grid (entities start on "
                "distinct cells); lower n_mice/n_cats or raise grid_size."
            )


@struct.dataclass
class CatMouseGridState:
    """Full state. Positions are int32 ``(row, col)``."""

    key: jax.Array
    t: jax.Array  # int32 steps taken
    cat_pos: jax.Array  # [n_cats, 2]
    mouse_pos: jax.Array  # [n_mice, 2]
    caught: jax.Array  # [n_mice] bool


class CatMouseGrid(Env):
    """Discrete Cat & Mouse; see the module docstring and the task card."""

    metric = "chebyshev"
    #: Belief wrapper hints: mice random-walk with the 9-move kernel; no per-target values.
    belief_target_moves = 9
    belief_track_values = False

    @staticmethod
    def default_config() -> CatMouseGridConfig:
        """The paper's experiment defaults: grid 4, 2 cats, 6 mice, radii 1."""
        return CatMouseGridConfig()

    def __init__(self, cfg: CatMouseGridConfig):
        self.cfg = cfg
        g, n, m = cfg.grid_size, cfg.n_cats, cfg.n_mice
        self.num_agents = n
        self.obs_radius = cfg.obs_radius
        self.comm_radius = cfg.comm_radius
        self.world_size = g
        self._window = (2 * cfg.obs_radius + 1) ** 2
        # Layout: cat window counts | mouse window counts | row, col (in [0,1]) | id one-hot | t/T
        w = self._window
        self.observation_space = layout_box([(w, 0, n), (w, 0, m), (2 + n + 1, 0, 1)])
        self.action_space = spaces.Discrete(len(KING_MOVES))
        # Global: cat counts grid | mouse counts grid | cat positions (in [0,1]) | t/T
        self.global_state_size = 2 * g * g + 2 * n + 1
        self.global_state_space = layout_box([(g * g, 0, n), (g * g, 0, m), (2 * n + 1, 0, 1)])
        self._moves = jnp.asarray(KING_MOVES)

    # ------------------------------------------------------------------ API
    def reset(self, key: jax.Array) -> tuple[CatMouseGridState, Timestep]:
        """Place cats and mice on distinct uniformly random cells."""
        key, k_place = rng.split(key)
        cfg = self.cfg
        cells = distinct_cells(k_place, cfg.grid_size, cfg.n_cats + cfg.n_mice)
        state = CatMouseGridState(
            key=key,
            t=jnp.int32(0),
            cat_pos=cells[: cfg.n_cats],
            mouse_pos=cells[cfg.n_cats:],
            caught=jnp.zeros((cfg.n_mice,), bool),
        )
        zeros = jnp.zeros((cfg.n_cats,), jnp.float32)
        terms = {"step_cost": zeros, "catch": zeros}
        return state, self._timestep(state, terms, jnp.bool_(False), jnp.int32(0))

    def step(self, state: CatMouseGridState, actions: jax.Array) -> tuple[CatMouseGridState, Timestep]:
        """Mice move, then cats move by ``actions`` ``[n_cats]`` int, then catches."""
        actions = self.check_actions(actions)
        key, k_mice = rng.split(state.key)
        mouse_pos = self._move_mice(k_mice, state)
        # Out-of-range ids are an error when concrete and a stay (action 0) under jit, as in
        # Lumberjacks; never clipped onto a real move. In-range ids index exactly as before.
        a = jnp.where(valid_action_ids(self.task_id, actions, ACTION_NAMES), actions, 0).astype(jnp.int32)
        cat_pos = jnp.clip(state.cat_pos + self._moves[a], 0, self.cfg.grid_size - 1)
        # Catch resolution: a mouse is caught when any cat shares its cell.
        same = jnp.all(cat_pos[:, None, :] == mouse_pos[None, :, :], axis=-1)  # [n, m]
        newly = jnp.any(same, axis=0) & ~state.caught
        per_cat = jnp.sum(same & newly[None, :], axis=1).astype(jnp.float32)
        # The paper's code multiplied each catch by the number of agents.
        pay = self.cfg.catch_reward * (self.cfg.n_cats if self.cfg.rules == "paper-code" else 1)
        # A step from an ended episode holds it (core/types.hold_after_end): no reward, flags kept.
        ended = (state.t >= self.cfg.max_steps) | jnp.all(state.caught)
        terms = zero_after_end(ended, {"step_cost": self.cfg.step_cost, "catch": pay * per_cat})
        caught = state.caught | newly
        new = CatMouseGridState(key=key, t=state.t + 1, cat_pos=cat_pos, mouse_pos=mouse_pos, caught=caught)
        new = hold_after_end(ended, state, new)
        terminated = jnp.all(new.caught)
        return new, self._timestep(new, terms, terminated, jnp.sum(newly & ~ended).astype(jnp.int32))

    def global_state(self, state: CatMouseGridState) -> jax.Array:
        """Cat and mouse count grids (row-major), cat positions in [0, 1], t / max_steps."""
        g = self.cfg.grid_size
        cats = cell_counts(state.cat_pos, jnp.ones((self.cfg.n_cats,)), g)
        mice = cell_counts(state.mouse_pos, (~state.caught).astype(jnp.float32), g)
        pos = (state.cat_pos.astype(jnp.float32) / max(g - 1, 1)).ravel()
        tfrac = jnp.reshape(state.t / self.cfg.max_steps, (1,)).astype(jnp.float32)
        return jnp.concatenate([cats, mice, pos, tfrac])

    def locality_view(self, state: CatMouseGridState) -> LocalityView:
        """Cats are the agents, mice the targets (active = not caught)."""
        return LocalityView(
            agent_pos=state.cat_pos.astype(jnp.float32),
            target_pos=state.mouse_pos.astype(jnp.float32),
            target_active=~state.caught,
            target_value=jnp.ones((self.cfg.n_mice,), jnp.float32),
        )

    def greedy_actions(self, state: CatMouseGridState, key: jax.Array) -> jax.Array:
        """The scripted reference ``[n_cats]`` int32: intercept the mice where they will be.

        Each cat moves to the reachable cell with the most expected catches under the exact
        mouse rule (reads the full state; :func:`swarm_bench.envs.grid.reference.catmouse_intercept`).
        """
        return reference.catmouse_intercept(self.cfg, state.cat_pos, state.mouse_pos, state.caught, key)

    # ------------------------------------------------------------------ internals
    def _move_mice(self, key: jax.Array, state: CatMouseGridState) -> jax.Array:
        """New ``[n_mice, 2]`` positions by the evasion rule (caught mice stay put)."""
        cfg = self.cfg
        m = cfg.n_mice
        pos = state.mouse_pos
        seen = locality.observation_mask(pos, state.cat_pos, cfg.mouse_radius, "chebyshev")  # [m, n]
        any_seen = jnp.any(seen, axis=1)
        if cfg.rules == "paper-code":
            # The paper's code cached one draw per cell: mice sharing a cell read the same
            # bits (so make the same choices), and a cell with several cats is one option.
            g = cfg.grid_size
            bits = rng.bits(key, (g * g, 3))[pos[:, 0] * g + pos[:, 1]]
            seen = seen & first_on_cell(state.cat_pos)[None, :]
        else:
            # One block of raw bits per step: columns = pick a cat, flee move, wander move.
            bits = rng.bits(key, (m, 3))
        # One seen cat per mouse, uniformly (swarm: independent draws per mouse).
        cat = choice_from_bits(bits[:, 0], seen)
        cat_pos = state.cat_pos[cat]  # [m, 2]
        away = pos + jnp.sign(pos - cat_pos)
        away_ok = in_grid(away, cfg.grid_size) & jnp.any(away != pos, axis=-1)
        # Fallback: king moves (indices 1..8) on the grid that increase Manhattan distance.
        cand = pos[:, None, :] + self._moves[None, 1:, :]  # [m, 8, 2]
        man = lambda a, b: jnp.sum(jnp.abs(a - b), axis=-1)
        better = in_grid(cand, cfg.grid_size) & (man(cand, cat_pos[:, None, :]) > man(pos, cat_pos)[:, None])
        pick = choice_from_bits(bits[:, 1], better)
        fallback = jnp.where(jnp.any(better, axis=1)[:, None], cand[jnp.arange(m), pick], pos)
        flee = jnp.where(away_ok[:, None], away, fallback)
        # Wander: one of the 9 moves, stay if it would leave the grid.
        w = pos + self._moves[index_from_bits(bits[:, 2], len(KING_MOVES))]
        wander = jnp.where(in_grid(w, cfg.grid_size)[:, None], w, pos)
        new = jnp.where(any_seen[:, None], flee, wander)
        return jnp.where(state.caught[:, None], pos, new).astype(jnp.int32)

    def _get_obs(self, state: CatMouseGridState) -> jax.Array:
        """``[n_cats, obs_dim]``: window counts of cats and uncaught mice, own cell, id, time."""
        cfg = self.cfg
        r = cfg.obs_radius
        # One window pass over cats and mice together, integer sums (as in lumberjacks):
        # the same counts as two window_counts calls, cheaper on CPUs.
        n = cfg.n_cats
        hit = window_hits(state.cat_pos, jnp.concatenate([state.cat_pos, state.mouse_pos], axis=0), r)
        cats = jnp.sum(hit[:, :n], axis=1, dtype=jnp.int32).astype(jnp.float32)
        mice = jnp.sum(hit[:, n:] & ~state.caught[None, :, None], axis=1, dtype=jnp.int32).astype(jnp.float32)
        own = state.cat_pos.astype(jnp.float32) / max(cfg.grid_size - 1, 1)
        ids = jnp.eye(cfg.n_cats, dtype=jnp.float32)
        tfrac = jnp.full((cfg.n_cats, 1), state.t / cfg.max_steps, jnp.float32)
        return jnp.concatenate([cats, mice, own, ids, tfrac], axis=1)

    def _timestep(self, state, terms, terminated, n_caught) -> Timestep:
        """``terms``: the reward terms (``step_cost``, ``catch``), also reported in ``info``."""
        n = self.cfg.n_cats
        truncated = (state.t >= self.cfg.max_steps) & ~terminated
        info = locality.locality_info(state.cat_pos, self.cfg.comm_radius, "chebyshev")
        info["caught"] = state.caught
        info["n_caught"] = n_caught
        info.update(reward_terms_info(terms, n))
        return Timestep(obs=self._get_obs(state), reward=total_reward(terms, n),
                        terminated=terminated, truncated=truncated, info=info)
