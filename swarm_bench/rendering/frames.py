"""``render(env, states)``: one state or a stacked trajectory to ``[T, H, W, 3]`` uint8 frames.

Every frame is ``[board | belief panel (belief-wrapped envs only) | side panel]``:

- board, ``size`` x ``size``: catmouse-continuous drawn by MuJoCo (:mod:`.arena`), grid
  tasks by Pillow (:mod:`.grid`);
- belief panel, ``size`` x ``size``: what agent ``agent`` believes (:mod:`.belief`);
- side panel, ``size`` x ``size // 2``: task, step, team return so far, legend.

So ``H = size`` and ``W = size + size // 2`` (``+ size`` with a belief panel). Positions,
communication graph and components of all frames are computed in one jitted, vmapped
call on the device; drawing is host-side, one frame at a time.
"""

from __future__ import annotations

import dataclasses
from typing import Any

import jax
import numpy as np

from swarm_bench.core.locality import locality_info
from swarm_bench.rendering.draw import (
    AGENT,
    CAUGHT,
    COMPONENT,
    LABELS_UP_TO,
    MOUSE,
    TEXT,
    TRAIL_STEPS,
    TREE,
    LegendItem,
    side_panel,
    status_lines,
    swarm_style,
)

#: Default board side in pixels.
DEFAULT_SIZE = 480


@dataclasses.dataclass
class HostTrajectory:
    """What the drawing needs, as NumPy arrays with a leading time axis ``T``.

    ``agent_pos [T, n, 2]``, ``target_pos [T, m, 2]``, ``target_active [T, m]``,
    ``target_value [T, m]``, ``comm [T, n, n]``, ``components [T, n]``, ``t [T]``,
    ``team_return [T]`` (NaN when no rewards were given), ``qpos [T, nq]`` (MuJoCo tasks)
    and ``belief`` (the belief pytree with a leading ``T``, belief-wrapped envs), and
    ``mocap_pos [T, nmocap, 3]`` for MuJoCo tasks whose env implements
    ``mocap_pos(state)`` (bodies placed per episode, e.g. obstacles), and ``obstacles
    [T, K, 3]`` (x, y, footprint radius; m) for tasks whose state has obstacles.
    """

    t: np.ndarray
    agent_pos: np.ndarray
    target_pos: np.ndarray
    target_active: np.ndarray
    target_value: np.ndarray
    comm: np.ndarray
    components: np.ndarray
    team_return: np.ndarray
    qpos: np.ndarray | None = None
    belief: Any = None
    mocap_pos: np.ndarray | None = None
    obstacles: np.ndarray | None = None


def is_belief_env(env) -> bool:
    """True for belief-wrapped envs (``swarm_bench.make(..., belief=True)``)."""
    from swarm_bench.belief.wrapper import BeliefEnv

    return isinstance(env, BeliefEnv)


def stack_states(env, states) -> tuple[Any, bool]:
    """``(trajectory, was_single)``: ``states`` with a leading time axis (added for one state).

    Raises ``ValueError`` for anything but one state or a ``[T]``-stacked trajectory.
    """
    t = getattr(states, "t", None)
    if t is None:
        raise ValueError(f"{getattr(env, 'task_id', env)}: render needs env states (the first value of "
                         f"env.reset/env.step), got {type(states).__name__}")
    nd = np.ndim(t)
    if nd == 0:
        return jax.tree.map(lambda x: x[None], states), True
    if nd != 1:
        raise ValueError(f"states have t of shape {np.shape(t)}: render takes one state or a trajectory "
                         "stacked on a leading time axis; for batched envs pick one, e.g. "
                         "jax.tree.map(lambda x: x[0], states)")
    return states, False


def _cache(env) -> dict:
    """Per-env cache of compiled functions and painters, kept on the env object itself so it
    lives exactly as long as the env (a module-level weak dict would be kept alive by its
    values, which reference the env, and leak GL contexts)."""
    return vars(env).setdefault("_render_cache", {})


def _prep_fn(env):
    """Jitted ``[T]``-vmapped locality view + communication graph of ``env`` (cached per env)."""
    fn = _cache(env).get("prep")
    if fn is None:
        inner = getattr(env, "unwrapped", env)
        mocap = getattr(inner, "mocap_pos", None)

        def one(state):
            v = env.locality_view(state)
            info = locality_info(v.agent_pos, env.comm_radius, env.metric)
            m = mocap(getattr(state, "inner", state)) if callable(mocap) else None
            return v, info["comm"], info["components"], m

        fn = jax.jit(jax.vmap(one))
        _cache(env)["prep"] = fn
    return fn


def episode_starts(t: np.ndarray) -> np.ndarray:
    """``[T]`` index of the first frame of each frame's episode (a new one starts where the
    step counter ``t`` does not increase: a reset, or the next of ``--episodes``)."""
    t = np.asarray(t)
    starts = np.zeros(len(t), np.int64)
    for k in range(1, len(t)):  # host-side, once per trajectory
        starts[k] = starts[k - 1] if t[k] > t[k - 1] else k
    return starts


def team_returns(t: np.ndarray, rewards) -> np.ndarray:
    """``[T]`` team return so far at each frame; restarts where ``t`` drops (a new episode).

    ``rewards`` ``[T, n_agents]``: the reward received on arriving at each frame's state
    (0 for a reset state), or ``None`` (all NaN).
    """
    if rewards is None:
        return np.full(len(t), np.nan)
    r = np.asarray(rewards, np.float64)
    if r.ndim != 2 or r.shape[0] != len(t):
        raise ValueError(f"rewards must be [T, n_agents] with T = {len(t)} frames, got shape {r.shape}")
    team = r.sum(1)
    starts = episode_starts(t)
    out = np.empty(len(t))
    acc = 0.0
    for k in range(len(t)):  # host-side running sum with episode restarts
        if starts[k] == k:
            acc = 0.0
        acc += team[k]
        out[k] = acc
    return out


def trail_window(starts: np.ndarray, k: int, steps: int = TRAIL_STEPS) -> slice:
    """The frames a trail at frame ``k`` is drawn through: the last ``steps`` steps up to and
    including ``k``, never reaching back into an earlier episode."""
    return slice(max(int(starts[k]), k - int(steps)), k + 1)


def trails(h: HostTrajectory, starts: np.ndarray, k: int) -> tuple[np.ndarray, np.ndarray]:
    """``(agent_paths [L, n, 2], mouse_paths [L, m', 2])`` at frame ``k``: positions over
    :func:`trail_window`, in the trajectory's own units (metres or cells); mice only while
    still running at ``k`` (a caught mouse's trail would end in a cross that says enough)."""
    w = trail_window(starts, k)
    return h.agent_pos[w], h.target_pos[w][:, np.asarray(h.target_active[k], bool)]


def to_host(env, states, rewards=None) -> tuple[HostTrajectory, bool]:
    """Compute everything the frames show for ``states`` (one or ``[T]``-stacked)."""
    traj, single = stack_states(env, states)
    view, comm, comps, mocap = jax.device_get(_prep_fn(env)(traj))
    t = np.asarray(jax.device_get(traj.t)).astype(np.int64)
    inner = traj.inner if is_belief_env(env) else traj
    qpos = np.asarray(jax.device_get(inner.qpos)) if hasattr(inner, "qpos") else None
    belief = jax.device_get(traj.belief.b) if is_belief_env(env) else None
    obstacles = np.asarray(jax.device_get(inner.obstacles)) if hasattr(inner, "obstacles") else None
    host = HostTrajectory(t, np.asarray(view.agent_pos), np.asarray(view.target_pos),
                          np.asarray(view.target_active, bool), np.asarray(view.target_value),
                          np.asarray(comm, bool), np.asarray(comps), team_returns(t, rewards), qpos, belief,
                          None if mocap is None else np.asarray(mocap), obstacles)
    return host, single


def legend(env, size: int | None = None) -> list[LegendItem]:
    """The legend rows of ``env``'s frames; with the board's ``size`` in pixels, a continuous
    task's rows end with a scale bar in metres."""
    from swarm_bench.rendering.grid import has_trees

    inner = getattr(env, "unwrapped", env)
    word = "observation radius" if env.metric == "euclidean" else "observation window"
    # The continuous renderer's swarm style draws no ids, discs or rings (rendering.arena).
    swarm = env.metric == "euclidean" and swarm_style(env.num_agents)
    ids = env.metric != "euclidean" or env.num_agents <= LABELS_UP_TO
    items = [LegendItem("agent (id)" if ids else "agent", "circle", AGENT)]
    if has_trees(inner):
        items += [LegendItem("tree (strength)", "square", TREE), LegendItem("cut tree", "square", CAUGHT)]
    else:
        items += [LegendItem("mouse", "circle" if env.metric == "euclidean" else "triangle", MOUSE),
                  LegendItem("caught mouse", "circle" if swarm else "cross", CAUGHT)]
    comm_word = "comm radius" if env.metric == "euclidean" else "comm window"
    if not swarm:
        items += [LegendItem(word, "disc", COMPONENT[0]), LegendItem(comm_word, "dashed", COMPONENT[0])]
    items += [LegendItem("comm link", "line", COMPONENT[0]),
              LegendItem("colour = component", "none", COMPONENT[1])]
    if not swarm:
        items.append(LegendItem(f"trail ({TRAIL_STEPS} steps)", "trail", AGENT))
    if size is not None and env.metric == "euclidean" and hasattr(inner, "world_size"):
        from swarm_bench.rendering.draw import ArenaMap, scale_metres

        amap = ArenaMap(float(inner.world_size), int(size))
        metres = scale_metres(amap.extent)
        items.append(LegendItem(f"{metres:g} m", "scale", TEXT, amap.metres(metres)))
    return items


class Painter:
    """Draws the frames of one env at one size; holds the MuJoCo renderer when needed.

    :func:`painter` caches one per ``(env, size)`` so repeated calls (adapters, videos)
    reuse the GL context.
    """

    def __init__(self, env, size: int):
        if size < 32:
            raise ValueError(f"size must be >= 32 pixels, got {size}")
        self.env = env
        self.inner = getattr(env, "unwrapped", env)
        self.size = int(size)
        self.legend = legend(env, self.size)
        self._arena = None
        if hasattr(self.inner, "mj_model"):
            from swarm_bench.rendering.arena import ArenaRenderer

            self._arena = ArenaRenderer(self.inner, self.size)

    def board(self, h: HostTrajectory, k: int, starts: np.ndarray | None = None) -> np.ndarray:
        """``[size, size, 3]``: the task drawn at frame ``k``, with the bodies' trails through
        the earlier frames of its episode (``starts``: :func:`episode_starts` of ``h.t``)."""
        paths = trails(h, episode_starts(h.t) if starts is None else starts, k)
        if self._arena is not None:
            return self._arena.frame(h.qpos[k], h.agent_pos[k], h.target_active[k], h.comm[k],
                                     h.components[k], None if h.mocap_pos is None else h.mocap_pos[k],
                                     h.target_pos[k], trails=paths)
        from swarm_bench.rendering.grid import draw_board

        return draw_board(self.inner, self.size, h.agent_pos[k], h.target_pos[k], h.target_active[k],
                          h.target_value[k], h.comm[k], h.components[k], trails=paths)

    def belief(self, h: HostTrajectory, k: int, agent: int) -> np.ndarray:
        """``[size, size, 3]``: agent ``agent``'s belief at frame ``k``."""
        from swarm_bench.rendering import belief as bp

        b = h.belief
        if self.env.kind == "gaussian":
            return bp.gaussian_panel(self.inner, self.size, agent, b.mean[k, agent], b.cov[k, agent],
                                     b.caught[k, agent], h.agent_pos[k])
        return bp.categorical_panel(self.inner, self.size, agent, b.prob[k, agent], b.caught[k, agent],
                                    h.agent_pos[k])

    def frames(self, h: HostTrajectory, agent: int | None) -> np.ndarray:
        """``[T, H, W, 3]`` uint8 frames of a host trajectory (module docstring for the layout)."""
        out = []
        starts = episode_starts(h.t)
        for k in range(len(h.t)):  # host-side drawing, frame by frame
            ret = None if np.isnan(h.team_return[k]) else float(h.team_return[k])
            n_left = int(h.target_active[k].sum())
            extra = f"{n_left}/{h.target_active.shape[1]} targets left"
            parts = [self.board(h, k, starts)]
            if agent is not None:
                parts.append(self.belief(h, k, agent))
            parts.append(side_panel(self.size, self.size // 2, status_lines(self.env.task_id, int(h.t[k]),
                                                                             ret, extra), self.legend))
            out.append(np.concatenate(parts, axis=1))
        return np.stack(out)

    def close(self) -> None:
        """Release the GL context (MuJoCo tasks)."""
        if self._arena is not None:
            self._arena.close()


def painter(env, size: int = DEFAULT_SIZE) -> Painter:
    """The cached :class:`Painter` of ``env`` at ``size`` (built on first use)."""
    cache = _cache(env)
    if ("painter", size) not in cache:
        cache[("painter", size)] = Painter(env, size)
    return cache[("painter", size)]


def render(env: Any, states: Any, *, rewards: Any = None, agent: int | None = None,
           size: int = DEFAULT_SIZE) -> np.ndarray:
    """Frames ``[T, H, W, 3]`` uint8 of ``states``: one env state (``T = 1``) or a trajectory
    stacked on a leading time axis (``jax.tree.map(lambda *x: jnp.stack(x), *states)``).

    Args:
        env: the task (``swarm_bench.make(...)``), belief-wrapped or not.
        states: env state(s) as returned by ``env.reset``/``env.step``.
        rewards: optional ``[T, n_agents]`` rewards received on arriving at each state (0 at
            a reset); shown as the team return so far, restarting at each new episode.
        agent: belief-wrapped envs: whose belief is drawn beside the truth (default 0).
            ``ValueError`` for other envs.
        size: board side in pixels; ``H = size``, ``W = size + size // 2`` (``+ size`` with
            a belief panel).

    Raises :class:`~swarm_bench.rendering.gl.NoGLBackend` when MuJoCo cannot render here and
    :class:`~swarm_bench.rendering.deps.MissingRenderDependency` without Pillow, each with
    a one-line fix.
    """
    belief = is_belief_env(env)
    if agent is not None and not belief:
        raise ValueError(f"{env.task_id}: agent={agent} selects whose belief to draw, but this env has no "
                         "beliefs; use swarm_bench.make(task, belief=True) or an ippo-belief run")
    if belief:
        agent = 0 if agent is None else int(agent)
        if not 0 <= agent < env.num_agents:
            raise ValueError(f"agent={agent} is out of range: {env.task_id} has agents "
                             f"0..{env.num_agents - 1}")
    host, _ = to_host(env, states, rewards)
    return painter(env, int(size)).frames(host, agent)
