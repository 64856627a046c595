"""Lumberjacks on a grid (``lumberjacks-grid-v0``), pure JAX.

Agents walk on a ``G x G`` grid (4-neighbour moves). Each tree has a strength in
``1..n_agents``; after all agents have moved, a tree is cut when the number of agents
standing on its cell is at least its strength. Every agent pays ``step_reward`` (-1) per
step, and each agent standing on a tree's cell when that tree is cut earns
``tree_reward`` (+10): the reward is per cutting agent, bystanders get nothing. The
episode terminates when every tree is cut and is truncated at ``max_steps``.

Differences from the original ma-gym code (see docs/tasks/lumberjacks-grid.md): agents
reach every cell (moves are clipped to ``[0, G-1]``), and only cutters are paid.
``rules="paper-code"`` restores the original's rules for comparing magnitudes with the
paper's tables (every agent is paid ``tree_reward`` for every cut, agents never start on
a tree, episodes last at most 50 steps); its reach bug is not reproduced.

Everything is computed with static shapes and without Python loops over agents, trees
or cells, using the shared grid helpers of :mod:`swarm_bench.envs.grid.common`
(window and cell counts by one-hot compares, no scatter), so ``reset``/``step`` jit
and vmap cheaply.
"""

from __future__ import annotations

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np
from flax import struct
from gymnasium import spaces

from swarm_bench.core.config import param
from swarm_bench.core.locality import locality_info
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
    CROSS_MOVES,
    cell_counts,
    check_rules,
    choice_from_bits,
    floyd_distinct_cells,
    index_from_bits,
    rules_param,
    valid_action_ids,
    window_hits,
)

#: Action index -> (d_row, d_col). Rows grow downwards (row 0 is the top row).
ACTION_NAMES = ("noop", "down", "left", "up", "right")
MOVES = CROSS_MOVES
NUM_ACTIONS = len(ACTION_NAMES)


@dataclasses.dataclass(frozen=True)
class LumberjacksConfig:
    """Parameters of ``lumberjacks-grid`` (defaults: the paper's experiments)."""

    grid_size: int = param(4, lo=2, hi=64, doc="side G of the G x G grid, in cells")
    n_agents: int = param(2, lo=1, hi=32, doc="number of lumberjacks")
    n_trees: int = param(6, lo=1, hi=4096, doc="number of trees, on distinct cells (<= G^2)")
    obs_radius: int = param(1, lo=0, hi=16, doc="Chebyshev observation radius r; window (2r+1)^2")
    comm_radius: int = param(1, lo=0, hi=64, allow=(-1,),
                             doc="Chebyshev communication radius; -1 switches communication off")
    max_steps: int = param(100, lo=1, hi=100_000, doc="time limit (truncation) in steps")
    step_reward: float = param(-1.0, lo=-100.0, hi=0.0, doc="reward of every agent on every step")
    tree_reward: float = param(10.0, lo=0.0, hi=1000.0, doc="reward of each agent on a cut tree's cell")
    rules: str = rules_param()

    def check(self) -> None:
        """Cross-field rules; raises ``ValueError`` naming the keys."""
        check_rules("lumberjacks-grid", self.rules, self.max_steps)
        cells = self.grid_size * self.grid_size
        if self.rules == "paper-code" and self.n_trees >= cells:
            raise ValueError(
                f"lumberjacks-grid: rules='paper-code' starts agents on tree-free cells, but "
                f"n_trees={self.n_trees} fills all {cells} cells; lower n_trees or raise grid_size"
            )
        if self.n_trees > cells:
            raise ValueError(
                f"lumberjacks-grid: n_trees={self.n_trees} exceeds the {cells} cells of a "
                f"grid_size={self.grid_size} grid (trees occupy distinct cells); lower n_trees "
                "or raise grid_size"
            )


@struct.dataclass
class LumberjacksState:
    """Dynamic state of one Lumberjacks episode.

    Attributes:
        key: PRNG key, split on every step (never reused).
        t: int32 steps taken in this episode.
        agent_pos: ``[n_agents, 2]`` int32 (row, col) cells.
        tree_pos: ``[n_trees, 2]`` int32 (row, col) cells, all distinct.
        tree_strength: ``[n_trees]`` int32 in ``1..n_agents``.
        tree_cut: ``[n_trees]`` bool, tree already cut.
    """

    key: jax.Array
    t: jax.Array
    agent_pos: jax.Array
    tree_pos: jax.Array
    tree_strength: jax.Array
    tree_cut: jax.Array


class LumberjacksGrid(Env):
    """The Lumberjacks task. Observation layout and rules: docs/tasks/lumberjacks-grid.md.

    Per-agent observation (float32, length ``n_agents + 3 + 2 (2r+1)^2``):

    - ``[0, n)``: one-hot agent id;
    - ``n``: row / (G-1); ``n+1``: col / (G-1); ``n+2``: t / max_steps;
    - next ``(2r+1)^2``: agents per window cell / n_agents (the agent itself included);
    - last ``(2r+1)^2``: strength of the uncut tree per window cell / n_agents.

    Window cells are row-major over (d_row, d_col) in ``[-r, r]^2``; off-grid cells are 0.
    """

    metric = "chebyshev"
    #: Belief wrapper hints: trees never move; their strengths are tracked per cell.
    belief_target_moves = 1
    belief_track_values = True

    @staticmethod
    def default_config() -> LumberjacksConfig:
        """The paper's experiment defaults (grid 4, 2 agents, 6 trees, radii 1, 100 steps)."""
        return LumberjacksConfig()

    def __init__(self, cfg: LumberjacksConfig | None = None):
        cfg = LumberjacksConfig() if cfg is None else cfg
        cfg.check()
        self.cfg = cfg
        self.grid_size = cfg.grid_size
        self.world_size = cfg.grid_size
        self.num_agents = cfg.n_agents
        self.n_trees = cfg.n_trees
        self.obs_radius = cfg.obs_radius
        self.comm_radius = cfg.comm_radius
        self.window_cells = (2 * cfg.obs_radius + 1) ** 2
        n, g, wc = cfg.n_agents, cfg.grid_size, self.window_cells
        # Observation slices (documented in the task card; the belief wrapper may use them).
        self.obs_slices = {
            "id": slice(0, n),
            "pos": slice(n, n + 2),
            "time": slice(n + 2, n + 3),
            "agents": slice(n + 3, n + 3 + wc),
            "trees": slice(n + 3 + wc, n + 3 + 2 * wc),
        }
        self.obs_dim = n + 3 + 2 * wc
        self.observation_space = spaces.Box(0.0, 1.0, (self.obs_dim,), np.float32)
        self.action_space = spaces.Discrete(NUM_ACTIONS)
        # agent-count grid + tree-strength grid + per-agent one-hot position grids + time.
        self.global_state_size = 2 * g * g + n * g * g + 1
        # Counts and strengths are divided by n (strengths are 1..n, one tree per cell).
        self.global_state_space = spaces.Box(0.0, 1.0, (self.global_state_size,), np.float32)
        self._moves = jnp.asarray(MOVES)
        self._eye = jnp.eye(n, dtype=jnp.float32)

    # ----------------------------------------------------------------- internals
    def _observe(self, state: LumberjacksState) -> jax.Array:
        cfg = self.cfg
        n = cfg.n_agents
        inv_n = 1.0 / n
        # One pass over agents and trees together; integer sums (cheaper than float
        # where-sums on CPUs), scaled once at the end.
        ent = jnp.concatenate([state.agent_pos, state.tree_pos], axis=0)
        hit = window_hits(state.agent_pos, ent, cfg.obs_radius)  # [n, n + m, W]
        strength = jnp.where(state.tree_cut, 0, state.tree_strength)
        agents = jnp.sum(hit[:, :n], axis=1).astype(jnp.float32) * inv_n
        trees = jnp.sum(jnp.where(hit[:, n:], strength[None, :, None], 0), axis=1).astype(jnp.float32) * inv_n
        pos = state.agent_pos.astype(jnp.float32) / float(cfg.grid_size - 1)
        time = jnp.broadcast_to(state.t.astype(jnp.float32) / cfg.max_steps, (n, 1))
        return jnp.concatenate([self._eye, pos, time, agents, trees], axis=-1)

    def _info(self, state: LumberjacksState, trees_cut: jax.Array, invalid: jax.Array,
              terms: dict) -> dict:
        """Locality info, counters and the reward ``terms`` (``step_cost``, ``cut``) as ``reward/*``."""
        info = locality_info(state.agent_pos, self.comm_radius, self.metric)
        info.update(reward_terms_info(terms, self.cfg.n_agents))
        info["trees_cut"] = trees_cut.astype(jnp.int32)
        info["trees_left"] = jnp.sum(~state.tree_cut).astype(jnp.int32)
        info["invalid_actions"] = invalid.astype(jnp.int32)
        return info

    # ------------------------------------------------------------------- the API
    def reset(self, key: jax.Array) -> tuple[LumberjacksState, Timestep]:
        """New episode from ``key``.

        Trees go to ``n_trees`` distinct cells drawn uniformly; strengths are uniform in
        ``1..n_agents``; agents start on independent uniform cells (they may share a cell
        or start on a tree; a tree is only cut after the first step's moves).
        """
        cfg = self.cfg
        g, n, m = cfg.grid_size, cfg.n_agents, cfg.n_trees
        # One split and one uniform draw for everything: reset runs on every step inside
        # AutoReset (its result is selected where an episode ended), so it must be cheap.
        key, sub = jax.random.split(key)
        bits = jax.random.bits(sub, (2 * m + 2 * n,), jnp.uint32)
        tree_pos = floyd_distinct_cells(bits[:m], g, m)
        strength = 1 + index_from_bits(bits[m:2 * m], n)
        if cfg.rules == "paper-code":
            # The paper's code never placed an agent on a tree: each agent's cell is uniform
            # among the tree-free cells (agents may share one).
            flat = tree_pos[:, 0] * g + tree_pos[:, 1]
            free = ~jnp.any(flat[:, None] == jnp.arange(g * g)[None, :], axis=0)  # [G^2]
            cell = choice_from_bits(bits[2 * m:2 * m + n], jnp.broadcast_to(free, (n, g * g)))
            agent_pos = jnp.stack([cell // g, cell % g], axis=-1).astype(jnp.int32)
        else:
            agent_pos = index_from_bits(bits[2 * m:], g).reshape(n, 2)
        state = LumberjacksState(key=key, t=jnp.int32(0), agent_pos=agent_pos, tree_pos=tree_pos,
                                 tree_strength=strength, tree_cut=jnp.zeros((m,), bool))
        ts = Timestep(obs=self._observe(state), reward=jnp.zeros((n,), jnp.float32),
                      terminated=jnp.bool_(False), truncated=jnp.bool_(False),
                      info=self._info(state, jnp.int32(0), jnp.int32(0), {"step_cost": 0.0, "cut": 0.0}))
        return state, ts

    def step(self, state: LumberjacksState, actions: jax.Array) -> tuple[LumberjacksState, Timestep]:
        """Move every agent, then cut every tree with enough agents on its cell.

        ``actions``: ``[n_agents]`` integers (0 noop, 1 down, 2 left, 3 up, 4 right).
        Values outside ``0..4`` raise ``ValueError`` when concrete; under ``jit`` they act
        as noop and are counted in ``info["invalid_actions"]``.
        """
        cfg = self.cfg
        actions = self.check_actions(actions)
        valid = valid_action_ids(self.task_id, actions, ACTION_NAMES)
        a = jnp.where(valid, actions, 0).astype(jnp.int32)
        # The dynamics are deterministic, so step draws nothing and carries the key
        # unchanged (no key is ever used twice: only reset consumes it, and each reset
        # splits off the key of the next episode). Skipping a split per step matters:
        # threefry dominates the cost of this tiny step on CPUs.
        pos = jnp.clip(state.agent_pos + self._moves[a], 0, cfg.grid_size - 1)
        # on[i, j]: agent i stands on uncut tree j (after all moves).
        on = jnp.all(pos[:, None, :] == state.tree_pos[None, :, :], axis=-1) & ~state.tree_cut[None, :]
        count = jnp.sum(on, axis=0, dtype=jnp.int32)
        cut_now = (count >= state.tree_strength) & ~state.tree_cut
        if cfg.rules == "paper-code":
            # ma-gym paid every agent for every tree cut, cutter or not.
            paid = jnp.broadcast_to(jnp.sum(cut_now).astype(jnp.float32), (cfg.n_agents,))
        else:
            paid = jnp.sum(on & cut_now[None, :], axis=1).astype(jnp.float32)  # 0 or 1 per agent
        # A step from an ended episode holds it (core/types.hold_after_end): no reward, flags kept.
        ended = (state.t >= cfg.max_steps) | jnp.all(state.tree_cut)
        terms = zero_after_end(ended, {"step_cost": cfg.step_reward, "cut": cfg.tree_reward * paid})
        new = hold_after_end(ended, state, state.replace(t=state.t + 1, agent_pos=pos,
                                                         tree_cut=state.tree_cut | cut_now))
        terminated = jnp.all(new.tree_cut)
        truncated = (new.t >= cfg.max_steps) & ~terminated
        ts = Timestep(obs=self._observe(new), reward=total_reward(terms, cfg.n_agents),
                      terminated=terminated, truncated=truncated,
                      info=self._info(new, jnp.sum(cut_now & ~ended), jnp.sum(~valid), terms))
        return new, ts

    def global_state(self, state: LumberjacksState) -> jax.Array:
        """``[global_state_size]`` float32 for centralised learners.

        Layout: agent count per cell / n (G^2, row-major), uncut tree strength per cell /
        n (G^2), one-hot cell of each agent (n x G^2, agent-major), t / max_steps (1).
        """
        cfg = self.cfg
        g, n = cfg.grid_size, cfg.n_agents
        a_flat = state.agent_pos[:, 0] * g + state.agent_pos[:, 1]
        agent_onehot = (a_flat[:, None] == jnp.arange(g * g)[None, :]).astype(jnp.float32)  # [n, G^2]
        strength = jnp.where(state.tree_cut, 0.0, state.tree_strength.astype(jnp.float32))
        tree_grid = cell_counts(state.tree_pos, strength, g)
        time = (state.t.astype(jnp.float32) / cfg.max_steps)[None]
        return jnp.concatenate([jnp.sum(agent_onehot, axis=0) / n, tree_grid / n,
                                agent_onehot.reshape(-1), time]).astype(jnp.float32)

    def locality_view(self, state: LumberjacksState) -> LocalityView:
        """Agents, trees (targets), which trees stand (``~cut``) and their strengths."""
        return LocalityView(agent_pos=state.agent_pos.astype(jnp.float32),
                            target_pos=state.tree_pos.astype(jnp.float32),
                            target_active=~state.tree_cut,
                            target_value=state.tree_strength.astype(jnp.float32))

    def greedy_actions(self, state: LumberjacksState, key: jax.Array) -> jax.Array:
        """The scripted reference ``[n_agents]`` int32: every agent walks to the same tree.

        The uncut tree nearest to the agents in summed Manhattan distance; under the swarm
        rules they step onto it together (reads the full state;
        :func:`swarm_bench.envs.grid.reference.lumberjacks_gather`). ``key`` is unused.
        """
        return reference.lumberjacks_gather(self.cfg, state.agent_pos, state.tree_pos, state.tree_cut)
