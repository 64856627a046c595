"""The public inference API: ``policy = load_policy(RUN_DIR); actions = policy(obs, key)``.

:class:`Policy` wraps a trained run's deterministic actor for one training seed. Shapes
(one environment; add leading batch axes and they are mapped over)::

    obs:          [n_agents, obs_dim] float32        (ts.obs of env.reset / env.step)
    key:          a PRNG key (used only when sampling, deterministic=False)
    global_state: [global_state_size] float32        (needed only by ppo's centralised actor)
    actions:      [n_agents] int32 (discrete tasks) or [n_agents, act_dim] float32 in the Box

``policy.env`` is the task the run trained on (belief-wrapped for ippo-belief), so::

    policy = load_policy("runs/my-run")
    state, ts = policy.env.reset(jax.random.key(0))
    state, ts = policy.env.step(state, policy(ts.obs, jax.random.key(1)))

For the evaluation code that predates this class, a :class:`Policy` also unpacks as the
old 4-tuple ``env, act_fn, params_by_seed, step = load_policy(run_dir)``.
"""

from __future__ import annotations

import os
from typing import Any

import jax


class Policy:
    """A trained policy of one seed of a run directory (see the module docstring).

    Attributes:
        env: the task env of the run (not auto-reset).
        act_fn: ``act_fn(params, obs, global_state, key) -> actions`` (deterministic),
            the form :mod:`swarm_bench.evaluation` and :mod:`swarm_bench.rendering` take.
        params_by_seed: ``{seed: params}`` of every trained seed.
        seed: the seed this policy acts with (``params = params_by_seed[seed]``).
        step: env steps per seed the checkpoint was trained for.
        algo: algorithm name (``ippo``, ...).
        needs_global_state: True when the actor reads the global state (``ppo``).
    """

    def __init__(self, env, act_fn, params_by_seed: dict[int, Any], step: int, setup,
                 seed: int | None = None):
        if not params_by_seed:
            raise ValueError("the run holds no trained parameters (no seeds)")
        self.env = env
        self.act_fn = act_fn
        self.params_by_seed = params_by_seed
        self.step = int(step)
        self.algo = setup.policy.algo
        self._ac = setup.policy
        self.needs_global_state = self._ac.actor_scope == "global"
        seeds = sorted(params_by_seed)
        self.seed = seeds[0] if seed is None else int(seed)
        if self.seed not in params_by_seed:
            raise ValueError(f"seed {self.seed} was not trained in this run; it has seeds {seeds}")
        self.params = params_by_seed[self.seed]
        self._act = jax.jit(self._one, static_argnames=("deterministic",))

    def _one(self, params, obs, key, gs, deterministic: bool):
        if deterministic:
            return self._ac.act(params, obs, gs, key)
        raw, _ = self._ac.sample(params, obs, gs, key)
        return self._ac.to_env(raw)

    def __call__(self, obs, key: jax.Array, global_state=None, deterministic: bool = True) -> jax.Array:
        """Actions for observations ``obs`` ``[..., n_agents, obs_dim]`` (module docstring).

        ``deterministic=True`` (default) takes the mode of the action distribution, as
        evaluation does; ``False`` samples with ``key``.
        """
        import jax.numpy as jnp

        obs = jnp.asarray(obs, jnp.float32)
        want = (self.env.num_agents, int(self.env.observation_space.shape[0]))
        if obs.ndim < 2 or tuple(obs.shape[-2:]) != want:
            raise ValueError(f"obs has shape {tuple(obs.shape)}, expected [..., {want[0]}, {want[1]}] "
                             f"(n_agents, obs_dim) of {self.env.task_id}; pass ts.obs")
        if global_state is None:
            if self.needs_global_state:
                raise ValueError(f"the {self.algo} actor reads the global state: call "
                                 "policy(obs, key, global_state=env.global_state(state))")
            global_state = jnp.zeros(obs.shape[:-2] + (self.env.global_state_size,), jnp.float32)
        fn = lambda o, k, g: self._act(self.params, o, k, g, deterministic=deterministic)
        batch = obs.shape[:-2]
        if not batch:
            return fn(obs, key, global_state)
        flat = obs.reshape((-1,) + want)
        keys = jax.random.split(key, flat.shape[0])
        gs = jnp.asarray(global_state).reshape((flat.shape[0], -1))
        out = jax.vmap(fn)(flat, keys, gs)
        return out.reshape(batch + out.shape[1:])

    def __iter__(self):
        """Unpack as ``(env, act_fn, params_by_seed, step)`` (the older return value)."""
        return iter((self.env, self.act_fn, self.params_by_seed, self.step))

    def __repr__(self) -> str:
        return f"<Policy {self.algo} on {self.env.task_id}, seed {self.seed}, {self.step} steps>"


def load_policy(run_dir: str | os.PathLike, seed: int | None = None) -> Policy:
    """The trained :class:`Policy` of ``run_dir`` (latest checkpoint), acting with ``seed``
    (default: the run's first seed). ``ValueError`` for a missing or broken run."""
    from swarm_bench.baselines.loading import load_run, make_act_fn

    env, setup, params, step = load_run(run_dir)
    return Policy(env, make_act_fn(setup), params, step, setup, seed)
