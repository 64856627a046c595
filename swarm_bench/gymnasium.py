"""Gymnasium adapters: registration, a single-agent joint view, and a batched VectorEnv.

``import swarm_bench`` calls :func:`register_all`, which registers one Gymnasium id per
task (the ``gym_id`` field of its TOML file, e.g. ``swarm_bench/CatMouseGrid-v0``). It
only records entry points; the task, JAX and the compiled step load on ``make``::

    import gymnasium, swarm_bench
    env = gymnasium.make("swarm_bench/CatMouseGrid-v0", n_mice=3)   # task overrides
    obs, info = env.reset(seed=0)          # obs: the global state, [global_state_size]
    obs, reward, terminated, truncated, info = env.step(env.action_space.sample())

    envs = gymnasium.make_vec("swarm_bench/CatMouseGrid-v0", num_envs=1024,
                              vectorization_mode="vector_entry_point")

The single-agent view (:class:`SwarmGymEnv`) controls all agents at once:

- action: the joint action. Discrete per agent -> ``MultiDiscrete([n] * n_agents)``;
  Box per agent of shape ``s`` -> flat ``Box`` of ``n_agents * prod(s)`` (agent-major).
- observation: ``env.global_state(state)`` as a float32 ``Box``.
- reward: the team reward, the SUM over agents of the per-agent rewards (the per-agent
  rewards are in ``info["agent_rewards"]``).

:class:`SwarmVectorEnv` runs ``Batched(AutoReset(env), num_envs)`` with one jitted step,
so each ``step`` is one device call and one device-to-host transfer for the whole batch.
It follows Gymnasium's three autoreset modes (``autoreset_mode=``, reported in
``metadata["autoreset_mode"]``) exactly as ``gymnasium.vector.SyncVectorEnv`` does:

- ``NEXT_STEP`` (the default, Gymnasium's): a step that ends an episode returns its last
  observation; the next step ignores that sub-environment's action and returns the first
  observation of a new episode with reward 0 and ``terminated = truncated = False``.
- ``SAME_STEP``: the step that ends an episode already returns the new episode's first
  observation; ``info["final_obs"]`` (``[num_envs, global_state_size]``, valid where
  ``info["_final_obs"]``) holds the last observation of the finished one.
- ``DISABLED``: finished sub-environments stay finished until
  ``reset(options={"reset_mask": mask})`` restarts them; stepping one before is an error.

The NumPy-edge helpers at the bottom (seeding, action validation, rendering, compiled
functions) are shared with :mod:`swarm_bench.pettingzoo`. This module must stay cheap to
import: JAX and the tasks are imported inside functions only.
"""

from __future__ import annotations

import math
import warnings
from collections import OrderedDict
from collections.abc import Callable
from typing import Any

import gymnasium
import numpy as np
from gymnasium import spaces
from gymnasium.vector import AutoresetMode
from gymnasium.vector.utils import batch_space

_ENTRY = "swarm_bench.gymnasium:SwarmGymEnv"
_VECTOR_ENTRY = "swarm_bench.gymnasium:SwarmVectorEnv"

#: Side of the character canvas used to draw continuous arenas as text.
_CONT_CELLS = 24
#: ``rgb_array`` frames come from :func:`swarm_bench.rendering.render` (MuJoCo for the
#: continuous arena, Pillow for grids); ``human`` opens a window (a display is required).
RENDER_MODES = ["ansi", "rgb_array", "human"]


def register_all() -> None:
    """Register every task that declares a ``gym_id`` with Gymnasium.

    Only entry points are recorded (no JAX import, no env construction). Calling it
    again is a no-op for ids already registered, so it never warns about overrides.
    """
    from swarm_bench.registry import _load_specs

    try:
        specs = _load_specs()
    except (OSError, RuntimeError) as exc:  # broken install: make() will say more
        warnings.warn(f"swarm-bench: tasks not registered with Gymnasium: {exc}", stacklevel=2)
        return
    for spec in specs.values():
        if not spec.gym_id or spec.gym_id in gymnasium.registry:
            continue
        gymnasium.register(
            id=spec.gym_id,
            entry_point=_ENTRY,
            vector_entry_point=_VECTOR_ENTRY,
            kwargs={"task_id": spec.task_id},
        )


def gym_id_of(task_id: str) -> str:
    """The Gymnasium id registered for ``task_id`` (e.g. ``swarm_bench/CatMouseGrid-v0``)."""
    from swarm_bench.registry import resolve

    spec = resolve(task_id)
    if not spec.gym_id:
        raise ValueError(f"task {spec.task_id} declares no gym_id in {spec.source}")
    return spec.gym_id


# ---------------------------------------------------------------------------- spaces
def joint_action_space(env) -> spaces.Space:
    """Joint action space of all agents: ``MultiDiscrete`` or a flat agent-major ``Box``."""
    n = env.num_agents
    act = env.action_space
    if env.discrete_actions:
        return spaces.MultiDiscrete(np.full((n,), act.n, dtype=np.int64))
    low = np.tile(np.asarray(act.low, np.float32).reshape(-1), n)
    high = np.tile(np.asarray(act.high, np.float32).reshape(-1), n)
    return spaces.Box(low, high, dtype=np.float32)


def global_state_space(env) -> spaces.Box:
    """float32 ``Box`` of ``env.global_state``: the task's own if declared, else unbounded.

    A declared space of another size than ``global_state_size`` (e.g. inherited from a
    parent task whose global state is shorter) is an error, not silently replaced.
    """
    declared = getattr(env, "global_state_space", None)
    if isinstance(declared, spaces.Box):
        if declared.shape != (env.global_state_size,):
            raise ValueError(
                f"{env.task_id}: global_state_space has shape {declared.shape} but global_state_size "
                f"is {env.global_state_size}; declare the task's own global_state_space (a subclass "
                "that extends the global state must replace its parent's)")
        return declared
    return spaces.Box(-np.inf, np.inf, (env.global_state_size,), np.float32)


# ----------------------------------------------------------------- single-agent view
class SwarmGymEnv(gymnasium.Env):
    """One task as a single-agent Gymnasium env over the joint action (module docstring).

    Args:
        task_id: registered task id (``"catmouse-grid-v0"``).
        render_mode: ``None``, ``"ansi"`` (text grid), ``"rgb_array"`` (``[H, W, 3]`` uint8
            frame of :func:`swarm_bench.rendering.render`) or ``"human"`` (a window, drawn
            on every reset and step; needs a display).
        **overrides: task parameters, validated like ``swarm_bench.make``.
    """

    metadata = {"render_modes": RENDER_MODES, "render_fps": 10}

    def __init__(self, task_id: str, render_mode: str | None = None, **overrides: Any):
        check_render_mode(render_mode, RENDER_MODES)
        self.render_mode = render_mode
        self._window = None
        self.metadata = {**type(self).metadata, "render_modes": available_render_modes()}
        self._c = compiled(task_id, overrides)
        self.env = self._c.env
        self.task_id = self.env.task_id
        self.config_hash = self.env.config_hash
        self.agent_names = [f"agent_{i}" for i in range(self.env.num_agents)]
        self.action_space = joint_action_space(self.env)
        self.observation_space = global_state_space(self.env)
        self._state = None
        self._done = False

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        """Start an episode; ``seed`` makes it (and later unseeded resets) reproducible."""
        super().reset(seed=seed)
        self._state, ts, gs = self._c.reset(draw_seeds(self.np_random))
        ts, gs = device_get((ts, gs))
        self._done = False
        if self.render_mode == "human":
            self.render()
        return np.array(gs, np.float32), self._info(ts)

    def step(self, action):
        """Apply the joint ``action``; returns ``(obs, team_reward, terminated, truncated, info)``."""
        if self._state is None:
            raise ValueError(f"{self.task_id}: call reset() before step()")
        if self._done:
            raise ValueError(f"{self.task_id}: the episode is over; call reset() before step()")
        actions = joint_to_agents(self.env, action, self.agent_names)
        self._state, ts, gs = self._c.step(self._state, actions)
        ts, gs = device_get((ts, gs))
        terminated, truncated = bool(ts.terminated), bool(ts.truncated)
        self._done = terminated or truncated
        reward = float(np.sum(ts.reward))
        if self.render_mode == "human":
            self.render()
        return np.array(gs, np.float32), reward, terminated, truncated, self._info(ts)

    def _info(self, ts) -> dict[str, Any]:
        info = {k: np.asarray(v) for k, v in ts.info.items()}
        info["agent_rewards"] = np.asarray(ts.reward, np.float32)
        return info

    def render(self):
        """The current state as text (``"ansi"``), an RGB image (``"rgb_array"``) or drawn in
        the window (``"human"``, returns None)."""
        return adapter_render(self)

    def close(self):
        """Close the window, if any (the compiled functions are shared and cached)."""
        self._state = None
        self._window = close_human(self._window)


# ------------------------------------------------------------------------ vector env
class SwarmVectorEnv(gymnasium.vector.VectorEnv):
    """``num_envs`` copies of a task stepped by one jitted, vmapped call (module docstring).

    Observation ``[num_envs, global_state_size]`` float32; action ``[num_envs, n_agents]``
    int (discrete) or ``[num_envs, n_agents * action_dim]`` float32; reward ``[num_envs]``
    float32 team sum. ``info`` holds ``agent_rewards`` ``[num_envs, n_agents]`` (zeros
    where a ``NEXT_STEP`` reset step ignored the action), ``final_obs``/``_final_obs``
    (``SAME_STEP`` only) and, valid where an episode ended, ``episode_return`` (team sum)
    and ``episode_length``.

    Args:
        task_id: registered task id.
        num_envs: number of sub-environments, >= 1.
        render_mode: must be ``None``.
        autoreset_mode: a :class:`gymnasium.vector.AutoresetMode` (or its name/value, e.g.
            ``"SAME_STEP"`` or ``"SameStep"``); default ``NEXT_STEP`` (module docstring).
        **overrides: task parameters, validated like ``swarm_bench.make``.
    """

    metadata = {"autoreset_mode": AutoresetMode.NEXT_STEP, "render_modes": []}

    def __init__(self, task_id: str, num_envs: int = 1, render_mode: str | None = None,
                 autoreset_mode: AutoresetMode | str = AutoresetMode.NEXT_STEP, **overrides: Any):
        import jax

        from swarm_bench import registry
        from swarm_bench.core.wrappers import AutoReset, Batched

        if isinstance(num_envs, bool) or not isinstance(num_envs, int) or num_envs < 1:
            raise ValueError(f"num_envs must be a positive int, got {num_envs!r}")
        if render_mode is not None:
            raise ValueError(f"SwarmVectorEnv does not render (render_mode={render_mode!r}); "
                             "use gymnasium.make(...) with render_mode for one env")
        self.render_mode = None
        env = registry.make(task_id, **overrides)
        self.env = env
        self.task_id = env.task_id
        self.config_hash = env.config_hash
        self.num_envs = num_envs
        self.agent_names = [f"agent_{i}" for i in range(env.num_agents)]
        self.single_observation_space = global_state_space(env)
        self.single_action_space = joint_action_space(env)
        self.observation_space = batch_space(self.single_observation_space, num_envs)
        self.action_space = batch_space(self.single_action_space, num_envs)
        self.autoreset_mode = autoreset_mode_of(autoreset_mode)
        # Per instance: the class default says NEXT_STEP, this env may run another mode.
        self.metadata = {**type(self).metadata, "autoreset_mode": self.autoreset_mode}
        benv = Batched(AutoReset(env), num_envs)
        next_step = self.autoreset_mode == AutoresetMode.NEXT_STEP
        same_step = self.autoreset_mode == AutoresetMode.SAME_STEP

        def reset_fn(seeds):
            state, _ = benv.reset(key_of(seeds))
            return state, benv.global_state(state)

        def reset_masked_fn(state, seeds, mask, pending, from_seed):
            if from_seed:  # the keys a full reset from these seeds gives each sub-env
                keys, restart = jax.random.split(key_of(seeds), num_envs), mask
            else:
                # The key in a sub-env's own state, the one AutoReset restarts a finished
                # episode from; sub-envs that ended (``pending``) already hold that restart.
                keys, restart = state.inner.key, mask & ~pending
            fresh, _ = jax.vmap(benv.env.reset)(keys)
            state = select_envs(restart, fresh, state)
            return state, benv.global_state(state)

        def step_fn(state, actions, pending):
            # The core always restarts in the step that ends an episode (SAME_STEP, with
            # Batched's compacted resets); the other modes are views of it.
            new, ts = benv.step(state, actions)
            if next_step:
                # Sub-envs that ended on the previous step already hold their next episode:
                # keep it as it is (the action is ignored) and report its first observation.
                new = select_envs(pending, state, new)
            live = ~pending  # pending is all False outside NEXT_STEP
            term, trunc = ts.terminated & live, ts.truncated & live
            gs = benv.global_state(new)
            final = ts.info["final_global_state"]
            obs = gs if same_step else jnp_where_env(term | trunc, final, gs)
            agent_rewards = jnp_where_env(live, ts.reward, 0.0)
            out = {
                "obs": obs,
                "reward": jnp_sum(agent_rewards),
                "terminated": term,
                "truncated": trunc,
                "final_obs": final,
                "agent_rewards": agent_rewards,
                "episode_return": jnp_sum(ts.info["episode_return"]),
                "episode_length": ts.info["episode_length"],
            }
            return new, out

        self._reset = jax.jit(reset_fn)
        self._reset_masked = jax.jit(reset_masked_fn, static_argnums=4)
        self._step = jax.jit(step_fn)
        self._state = None
        self._obs = None  # last observations returned (kept for masked resets)
        self._ended = np.zeros(num_envs, bool)  # sub-envs whose last step ended an episode

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        """Reset all sub-environments, or those of ``options["reset_mask"]``.

        ``reset_mask`` (bool ``[num_envs]``, as in Gymnasium) restarts only the masked
        sub-envs; the others keep their episode and their last observation. With ``seed``
        they start as a full ``reset(seed=seed)`` would start them; without, from each
        sub-env's own key stream. Returns ``(obs [num_envs, state_dim] float32, {})``.
        """
        mask = reset_mask_of(options, self.num_envs)
        super().reset(seed=seed)
        seeds = draw_seeds(self.np_random)
        if mask is None or self._state is None:
            self._state, gs = self._reset(seeds)
            self._ended = np.zeros(self.num_envs, bool)
            self._obs = np.array(gs, np.float32)
            return self._obs.copy(), {}
        self._state, gs = self._reset_masked(self._state, seeds, mask, self._ended, seed is not None)
        self._obs = np.where(mask[:, None], np.asarray(gs, np.float32), self._obs)
        self._ended = self._ended & ~mask
        return self._obs.copy(), {}

    def step(self, actions):
        """Step all sub-environments at once (one device call, one transfer back)."""
        if self._state is None:
            raise ValueError(f"{self.task_id}: call reset() before step()")
        if self.autoreset_mode == AutoresetMode.DISABLED and self._ended.any():
            raise ValueError(
                f"{self.task_id}: sub-envs {np.flatnonzero(self._ended).tolist()} ended and "
                "autoreset_mode is DISABLED; restart them with "
                "reset(options={'reset_mask': mask}) before step()")
        a = batched_joint_to_agents(self.env, actions, self.num_envs)
        pending = self._ended if self.autoreset_mode == AutoresetMode.NEXT_STEP else \
            np.zeros(self.num_envs, bool)
        self._state, out = self._step(self._state, a, pending)
        out = device_get(out)
        done = out["terminated"] | out["truncated"]
        # SAME_STEP sub-envs are already restarted: none is left waiting for a reset.
        self._ended = np.zeros_like(done) if self.autoreset_mode == AutoresetMode.SAME_STEP else done
        self._obs = np.array(out["obs"], np.float32)
        info = {
            "agent_rewards": out["agent_rewards"],
            "episode_return": out["episode_return"], "_episode_return": done,
            "episode_length": out["episode_length"], "_episode_length": done,
        }
        if self.autoreset_mode == AutoresetMode.SAME_STEP:
            info["final_obs"], info["_final_obs"] = out["final_obs"], done
        return (self._obs.copy(), np.array(out["reward"], np.float32),
                np.array(out["terminated"]), np.array(out["truncated"]), info)

    def close_extras(self, **kwargs: Any) -> None:
        """Drop the device state."""
        self._state = None


def autoreset_mode_of(mode: AutoresetMode | str) -> AutoresetMode:
    """``mode`` as an :class:`AutoresetMode`; also accepts its name or value as a string."""
    if isinstance(mode, AutoresetMode):
        return mode
    for m in AutoresetMode:
        if isinstance(mode, str) and mode.upper() in (m.name, m.value.upper()):
            return m
    choices = ", ".join(f"AutoresetMode.{m.name}" for m in AutoresetMode)
    raise ValueError(f"autoreset_mode={mode!r} is not an autoreset mode; use one of {choices} "
                     "(or the name as a string, e.g. 'SAME_STEP')")


def reset_mask_of(options: dict | None, num_envs: int) -> np.ndarray | None:
    """``options["reset_mask"]`` checked as Gymnasium's vector envs check it (or None)."""
    if not options or "reset_mask" not in options:
        return None
    mask = options["reset_mask"]
    if not isinstance(mask, np.ndarray) or mask.dtype != np.bool_ or mask.shape != (num_envs,):
        got = f"{type(mask).__name__} {getattr(mask, 'dtype', '')} {getattr(mask, 'shape', '')}"
        raise ValueError(f"options['reset_mask'] must be a NumPy bool array of shape ({num_envs},), "
                         f"got {got.strip()}")
    if not mask.any():
        raise ValueError("options['reset_mask'] selects no sub-env; set at least one True")
    return mask


def key_of(seeds):
    """The JAX key of two uint32 seed words (see :func:`draw_seeds`; traced)."""
    import jax

    return jax.random.fold_in(jax.random.key(seeds[0]), seeds[1])


def select_envs(mask, new, old):
    """Per sub-env ``new`` where ``mask`` (bool ``[num_envs]``) else ``old`` (pytrees; traced)."""
    import jax

    return jax.tree.map(lambda x, y: jnp_where_env(mask, x, y), new, old)


def jnp_where_env(mask, x, y):
    """``jnp.where`` of ``mask [num_envs]`` over arrays ``[num_envs, ...]`` (traced)."""
    import jax.numpy as jnp

    nd = max(jnp.ndim(x), jnp.ndim(y))
    return jnp.where(mask.reshape(mask.shape + (1,) * (nd - 1)), x, y)


def jnp_sum(x):
    """Sum over the last (agent) axis, as float32 (traced inside the jitted step)."""
    import jax.numpy as jnp

    return jnp.sum(x, axis=-1).astype(jnp.float32)


# ---------------------------------------------------------- shared NumPy-edge helpers
class Compiled:
    """A task env with its jitted ``reset``/``step``/``locality_view`` (shared per config).

    ``reset(seeds uint32[2]) -> (state, ts, global_state)``;
    ``step(state, actions) -> (state, ts, global_state)``.
    """

    def __init__(self, env):
        import jax

        self.env = env

        def reset_fn(seeds):
            key = jax.random.fold_in(jax.random.key(seeds[0]), seeds[1])
            state, ts = env.reset(key)
            return state, ts, env.global_state(state)

        def step_fn(state, actions):
            state, ts = env.step(state, actions)
            return state, ts, env.global_state(state)

        self.reset = jax.jit(reset_fn)
        self.step = jax.jit(step_fn)
        self.view = jax.jit(env.locality_view) if hasattr(env, "locality_view") else None


_CACHE: OrderedDict[tuple, Compiled] = OrderedDict()
_CACHE_SIZE = 16


def compiled(task_id: str, overrides: dict[str, Any]) -> Compiled:
    """Build (or reuse) the env for ``task_id`` + ``overrides`` and its jitted functions.

    Adapter instances of the same config share one :class:`Compiled`, so creating many
    adapters (tests, seed checks) compiles the step once. Env objects hold only static
    configuration, so sharing them is safe.
    """
    from swarm_bench import registry

    try:
        key = (registry.resolve(task_id).task_id, tuple(sorted(overrides.items())))
        hash(key)
    except TypeError:  # unhashable override values: build without caching
        return Compiled(registry.make(task_id, **overrides))
    if key in _CACHE:
        _CACHE.move_to_end(key)
        return _CACHE[key]
    c = Compiled(registry.make(task_id, **overrides))
    _CACHE[key] = c
    while len(_CACHE) > _CACHE_SIZE:
        _CACHE.popitem(last=False)
    return c


def device_get(tree):
    """Copy a pytree of device arrays to NumPy in one call."""
    import jax

    return jax.device_get(tree)


def draw_seeds(rng: np.random.Generator) -> np.ndarray:
    """Two uint32 words from the adapter's NumPy RNG; they seed the JAX key of a reset."""
    return rng.integers(0, 2**32, size=2, dtype=np.uint32)


def check_render_mode(mode: str | None, allowed: list[str]) -> None:
    """Raise ``ValueError`` unless ``mode`` is ``None`` or one of ``allowed`` (and, for
    ``"human"``, a display is present)."""
    if mode is not None and mode not in allowed:
        raise ValueError(f"render_mode={mode!r} is not supported; use None or one of {allowed}")
    if mode == "human":
        from swarm_bench.rendering.human import check_display

        check_display()


def available_render_modes() -> list[str]:
    """The render modes that work here: ``"human"`` only when a display is present, so
    Gymnasium's and PettingZoo's checkers, which open every listed mode, pass headless
    (asking for ``"human"`` without a display still gets the clear error)."""
    from swarm_bench.rendering.gl import has_display

    return [m for m in RENDER_MODES if m != "human" or has_display()]


def adapter_render(adapter):
    """``render()`` of both adapters: ``None`` without a mode or before ``reset``; text,
    an ``[H, W, 3]`` uint8 frame, or (``"human"``) the state drawn in the adapter's window
    (:class:`swarm_bench.rendering.human.Window`, opened on first use), returning None."""
    if adapter.render_mode is None or adapter._state is None:
        return None
    if adapter.render_mode == "human":
        from swarm_bench.rendering.human import Window

        adapter._window = adapter._window or Window(adapter.env)
        adapter._window.show(adapter._state)
        return None
    return render_state(adapter._c, adapter._state, adapter.render_mode)


def close_human(window) -> None:
    """Close ``window`` if there is one; returns ``None`` (the adapters' new window)."""
    if window is not None:
        window.close()


def _space_text(env) -> str:
    act = env.action_space
    if env.discrete_actions:
        return f"Discrete({act.n}) (an integer in [0, {act.n}))"
    return f"Box(low={act.low.min()}, high={act.high.max()}, shape={act.shape}, float32)"


def check_agent_values(env, a: np.ndarray, where: Callable[[tuple[int, ...]], str]) -> np.ndarray:
    """Check dtype and values of stacked actions ``[..., n_agents, *action_shape]``.

    ``where(index)`` names the culprit (e.g. ``"agent 'agent_1'"``) from the index of
    the first bad entry. Discrete actions must be integers in ``[0, n)``; continuous ones
    real and finite (out-of-bounds values are clipped by the task). Returns int32 or
    float32 arrays ready for the jitted step.
    """
    if env.discrete_actions:
        n = env.action_space.n
        if a.dtype == np.bool_ or not np.issubdtype(a.dtype, np.integer):
            raise ValueError(f"{env.task_id}: {where(())}: discrete actions must be integers, got "
                             f"dtype {a.dtype}; expected {_space_text(env)}")
        bad = (a < 0) | (a >= n)
        if bad.any():
            idx = tuple(int(i) for i in np.argwhere(bad)[0])
            raise ValueError(f"{env.task_id}: {where(idx)}: action {a[idx]} is out of range; "
                             f"expected {_space_text(env)}")
        return a.astype(np.int32)
    if a.dtype == np.bool_ or not (np.issubdtype(a.dtype, np.floating) or np.issubdtype(a.dtype, np.integer)):
        raise ValueError(f"{env.task_id}: {where(())}: continuous actions must be real numbers, got "
                         f"dtype {a.dtype}; expected {_space_text(env)}")
    a = a.astype(np.float32)
    bad = ~np.isfinite(a)
    if bad.any():
        idx = tuple(int(i) for i in np.argwhere(bad)[0])
        raise ValueError(f"{env.task_id}: {where(idx)}: action contains {a[idx]} (NaN or inf); "
                         f"expected {_space_text(env)}")
    return a


def _agent_at(names: list[str], idx: tuple[int, ...], agent_axis: int) -> str:
    if len(idx) <= agent_axis:
        return "actions"
    return f"agent {names[idx[agent_axis]]!r}"


def joint_to_agents(env, action, names: list[str]) -> np.ndarray:
    """Joint Gymnasium action (``[n]`` or flat ``[n * dim]``) -> ``[n, *action_shape]``."""
    a = np.asarray(action)
    n = env.num_agents
    per = int(math.prod(env.action_space.shape or ()))
    want = (n,) if env.discrete_actions else (n * per,)
    if a.shape != want:
        raise ValueError(f"{env.task_id}: joint action has shape {a.shape}, expected {want} "
                         f"(one {_space_text(env)} per agent, agent-major)")
    if not env.discrete_actions:
        a = a.reshape(env.action_shape)
    return check_agent_values(env, a, lambda idx: _agent_at(names, idx, 0))


def batched_joint_to_agents(env, actions, num_envs: int) -> np.ndarray:
    """Batched joint actions ``[num_envs, n(*dim)]`` -> ``[num_envs, n, *action_shape]``."""
    a = np.asarray(actions)
    n = env.num_agents
    per = int(math.prod(env.action_space.shape or ()))
    want = (num_envs, n) if env.discrete_actions else (num_envs, n * per)
    if a.shape != want:
        raise ValueError(f"{env.task_id}: batched actions have shape {a.shape}, expected {want} "
                         f"(num_envs, joint action); each agent takes {_space_text(env)}")
    if not env.discrete_actions:
        a = a.reshape(num_envs, *env.action_shape)

    def where(idx):
        return "actions" if len(idx) < 2 else f"env {idx[0]}, agent 'agent_{idx[1]}'"

    return check_agent_values(env, a, where)


# ------------------------------------------------------------------------- rendering
def _cells(env, pos: np.ndarray) -> tuple[int, np.ndarray]:
    """Canvas side and ``[k, 2]`` (row, col) canvas cells of positions in task units."""
    if env.metric == "chebyshev":  # grid tasks: positions are (row, col) cells
        side = int(env.world_size)
        return side, np.clip(np.rint(pos).astype(np.int64), 0, side - 1)
    side = _CONT_CELLS  # continuous arena: (x, y) in [0, world_size], y up
    frac = np.clip(pos / float(env.world_size), 0.0, 1.0 - 1e-6)
    col = (frac[:, 0] * side).astype(np.int64)
    row = side - 1 - (frac[:, 1] * side).astype(np.int64)
    return side, np.stack([row, col], axis=-1)


def render_state(c: Compiled, state, mode: str):
    """Draw ``state``: text from the task's ``locality_view`` (``"ansi"``) or the
    ``[H, W, 3]`` uint8 frame of :func:`swarm_bench.rendering.render` (``"rgb_array"``)."""
    env = c.env
    if c.view is None:
        raise ValueError(f"{env.task_id}: the task has no locality_view(); it cannot be rendered")
    if mode == "rgb_array":
        from swarm_bench.rendering import render

        return render(env, state)[0]
    view, t = device_get((c.view(state), state.t))
    side, agents = _cells(env, np.asarray(view.agent_pos, np.float64))
    _, targets = _cells(env, np.asarray(view.target_pos, np.float64))
    targets = targets[np.asarray(view.target_active, bool)]
    return _ansi(env, side, agents, targets, int(t))


def _ansi(env, side: int, agents: np.ndarray, targets: np.ndarray, t: int) -> str:
    grid = np.full((side, side), ".", dtype="<U1")
    has_target = np.zeros((side, side), bool)
    has_target[targets[:, 0], targets[:, 1]] = True
    grid[has_target] = "*"
    count = np.zeros((side, side), np.int64)
    np.add.at(count, (agents[:, 0], agents[:, 1]), 1)
    for i, (r, col) in enumerate(agents):  # text output only: a loop over agents is fine
        label = str(i) if env.num_agents <= 10 else "A"
        grid[r, col] = "@" if has_target[r, col] else ("#" if count[r, col] > 1 else label)
    lines = [f"{env.task_id} t={t}"] + [" ".join(row) for row in grid]
    lines.append("digits: agents, *: target, @: agent on a target, #: several agents")
    return "\n".join(lines) + "\n"
