"""PettingZoo ``ParallelEnv`` adapter: NumPy in and out, dicts keyed by agent name.

    from swarm_bench.pettingzoo import parallel_env
    env = parallel_env("catmouse-grid-v0", n_mice=3)          # task overrides
    obs, infos = env.reset(seed=0)
    while env.agents:
        actions = {a: env.action_space(a).sample() for a in env.agents}
        obs, rewards, terminations, truncations, infos = env.step(actions)

Agents are named ``agent_0 .. agent_{n-1}`` (row ``i`` of the functional env's arrays).
Every swarm-bench episode ends for all agents at once, so after the last step
``terminations``/``truncations`` are True for every agent and ``env.agents`` is empty.

``infos[agent]`` holds plain Python values (so PettingZoo's checkers can compare them):

- ``comm_partners``: names of the agents within communication range (no self);
- ``component``: id of the agent's connected component of the communication graph
  (the smallest agent index in it, as in the functional env's ``info["components"]``);
- every scalar entry of the task's ``info`` (e.g. ``n_caught``), as a Python number.

The full NumPy info of the last step (all arrays) is in ``env.last_info``. ``state()``
returns ``env.global_state`` (``state_space``). The step runs the task's own functional
``reset``/``step`` through jitted functions shared by adapters of the same config; there
is no copy of task logic here.
"""

from __future__ import annotations

import copy
from typing import Any

import numpy as np
from gymnasium.utils import seeding
from pettingzoo import ParallelEnv

from swarm_bench.core.locality import comm_adjacency
from swarm_bench.gymnasium import (
    RENDER_MODES,
    adapter_render,
    available_render_modes,
    check_agent_values,
    check_render_mode,
    close_human,
    compiled,
    device_get,
    draw_seeds,
    global_state_space,
)


def parallel_env(task_id: str, render_mode: str | None = None, **overrides: Any) -> SwarmParallelEnv:
    """A PettingZoo ``ParallelEnv`` for ``task_id`` with validated task ``overrides``.

    ``render_mode``: ``None``, ``"ansi"`` (text), ``"rgb_array"`` (``[H, W, 3]`` uint8, see
    :func:`swarm_bench.rendering.render`) or ``"human"`` (a window; needs a display).
    """
    return SwarmParallelEnv(task_id, render_mode=render_mode, **overrides)


class SwarmParallelEnv(ParallelEnv):
    """PettingZoo view of one swarm-bench task (see the module docstring)."""

    metadata = {"render_modes": RENDER_MODES, "render_fps": 10, "is_parallelizable": True,
                "name": "swarm_bench"}

    def __init__(self, task_id: str, render_mode: str | None = None, **overrides: Any):
        check_render_mode(render_mode, RENDER_MODES)
        self.render_mode = render_mode
        self._window = None
        self._c = compiled(task_id, overrides)
        env = self._c.env
        self.env = env
        self.task_id = env.task_id
        self.config_hash = env.config_hash
        self.metadata = {**self.metadata, "name": env.task_id, "render_modes": available_render_modes()}
        self.possible_agents = [f"agent_{i}" for i in range(env.num_agents)]
        self._index = {a: i for i, a in enumerate(self.possible_agents)}
        # One space object per agent (not shared) so seeding one agent's space leaves
        # the others alone; the same object is returned on every call.
        self._obs_spaces = {a: copy.deepcopy(env.observation_space) for a in self.possible_agents}
        self._act_spaces = {a: copy.deepcopy(env.action_space) for a in self.possible_agents}
        self.state_space = global_state_space(env)
        self.agents: list[str] = []
        self.last_info: dict[str, np.ndarray] = {}
        self._state = None
        self._global = None
        self._np_random, _ = seeding.np_random(None)

    # -------------------------------------------------------------------- spaces
    def observation_space(self, agent: str):
        """Observation space of one agent (a float32 ``Box``)."""
        return self._obs_spaces[self._check_name(agent)]

    def action_space(self, agent: str):
        """Action space of one agent (``Discrete`` or ``Box``)."""
        return self._act_spaces[self._check_name(agent)]

    @property
    def observation_spaces(self) -> dict[str, Any]:
        """Per-agent observation spaces."""
        return dict(self._obs_spaces)

    @property
    def action_spaces(self) -> dict[str, Any]:
        """Per-agent action spaces."""
        return dict(self._act_spaces)

    def _check_name(self, agent: str) -> str:
        if agent not in self._index:
            raise ValueError(f"{self.task_id}: unknown agent {agent!r}; agents are {self.possible_agents}")
        return agent

    # ------------------------------------------------------------------- episode
    def reset(self, seed: int | None = None, options: dict | None = None):
        """Start an episode; returns ``(observations, infos)`` for every agent.

        ``seed`` reseeds the adapter's generator (then the episode and every later
        unseeded reset are reproducible); ``options`` is accepted and unused.
        """
        if seed is not None:
            self._np_random, _ = seeding.np_random(seed)
        self._state, ts, gs = self._c.reset(draw_seeds(self._np_random))
        ts, gs = device_get((ts, gs))
        self.agents = list(self.possible_agents)
        self._global = gs
        obs, infos = self._split(ts)
        if self.render_mode == "human":
            self.render()
        return obs, infos

    def step(self, actions: dict[str, Any]):
        """Step every live agent; returns the five PettingZoo dicts.

        ``actions`` needs one entry per live agent: an integer in ``[0, n)`` for
        ``Discrete`` spaces, a finite float array of the space's shape for ``Box``
        spaces. Anything else raises ``ValueError`` naming the agent and the space.
        """
        if self._state is None:
            raise ValueError(f"{self.task_id}: call reset() before step()")
        if not self.agents:
            raise ValueError(f"{self.task_id}: the episode is over (no live agents); call reset()")
        stacked = self._stack(actions)
        self._state, ts, gs = self._c.step(self._state, stacked)
        ts, gs = device_get((ts, gs))
        self._global = gs
        obs, infos = self._split(ts)
        agents = self.agents
        term, trunc = bool(ts.terminated), bool(ts.truncated)
        rewards = {a: float(ts.reward[self._index[a]]) for a in agents}
        terminations = dict.fromkeys(agents, term)
        truncations = dict.fromkeys(agents, trunc)
        if term or trunc:
            self.agents = []
        if self.render_mode == "human":
            self.render()
        return obs, rewards, terminations, truncations, infos

    def _stack(self, actions: dict[str, Any]) -> np.ndarray:
        if not isinstance(actions, dict):
            raise ValueError(f"{self.task_id}: actions must be a dict keyed by agent name "
                             f"({self.agents}), got {type(actions).__name__}")
        missing = [a for a in self.agents if a not in actions]
        if missing:
            raise ValueError(f"{self.task_id}: no action for agent {missing[0]!r} (missing: {missing}); "
                             f"expected one {self.env.action_space} per live agent {self.agents}")
        extra = [a for a in actions if a not in self._index]
        if extra:
            raise ValueError(f"{self.task_id}: actions for unknown agent {extra[0]!r}; agents are "
                             f"{self.possible_agents}")
        shape = tuple(self.env.action_space.shape or ())
        rows = []
        for name in self.possible_agents:  # the dict API is per agent by nature
            a = np.asarray(actions[name])
            if a.shape != shape:
                raise ValueError(f"{self.task_id}: action of agent {name!r} has shape {a.shape}, expected "
                                 f"{shape} for {self.env.action_space}")
            rows.append(check_agent_values(self.env, a, lambda idx, name=name: f"agent {name!r}"))
        return np.stack(rows)

    def _split(self, ts) -> tuple[dict[str, np.ndarray], dict[str, dict[str, Any]]]:
        info = {k: np.asarray(v) for k, v in ts.info.items()}
        self.last_info = info
        comm = np.asarray(comm_adjacency(info)).astype(bool)
        comp = info["components"]
        scalars = {k: v.item() for k, v in info.items()
                   if v.ndim == 0 and k not in ("comm", "components")}
        obs, infos = {}, {}
        names = self.possible_agents
        for a in self.agents:
            i = self._index[a]
            obs[a] = np.array(ts.obs[i], dtype=np.float32)
            infos[a] = {"comm_partners": [names[j] for j in np.flatnonzero(comm[i])],
                        "component": int(comp[i]), **scalars}
        return obs, infos

    # ---------------------------------------------------------------- extras
    def state(self) -> np.ndarray:
        """Global state ``[global_state_size]`` float32 of the current step."""
        if self._global is None:
            raise ValueError(f"{self.task_id}: call reset() before state()")
        return np.array(self._global, np.float32)

    def render(self):
        """Text (``"ansi"``), ``[H, W, 3]`` uint8 (``"rgb_array"``, the frame of
        :func:`swarm_bench.rendering.render`) or a window (``"human"``, returns None);
        None without a mode."""
        return adapter_render(self)

    def close(self):
        """Close the window, if any (compiled functions are shared and cached)."""
        self._window = close_human(self._window)

    def __str__(self) -> str:
        return f"SwarmParallelEnv({self.task_id})"
