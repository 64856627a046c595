"""The belief wrapper: IPPO with Belief is IPPO on ``make_belief_env(env)``.

``make_belief_env(env)`` (what ``swarm_bench.make(task_id, belief=True)`` calls) returns
an :class:`~swarm_bench.core.types.Env` whose per-agent observation is the task's local
observation followed by the agent's belief features, flat::

    obs[i] = concat(inner_obs[i], belief_features[i])

and whose state carries every agent's belief (``BeliefEnvState.belief``). Actions, the
action space, ``global_state`` and ``locality_view`` are the inner task's. The belief
uses only what the agents could know: ``env.locality_view(state)`` filtered through
:func:`swarm_bench.core.locality.observation_mask` with the task's own radius and metric
(exactly what the task shows the agents), and the communication components
``ts.info["components"]``. Euclidean tasks get Gaussian beliefs
(:mod:`swarm_bench.belief.gaussian`), Chebyshev (grid) tasks categorical ones
(:mod:`swarm_bench.belief.categorical`); ``docs/beliefs.md`` has the maths and the feature
layouts. Each step adds to ``ts.info`` ``belief_error``, ``belief_nll`` and
``belief_calibration`` (``[n_agents]`` each; see the metric functions).

Wrap the belief first and auto-reset outside it (``AutoReset(make_belief_env(env))``),
so that a new episode also starts a new belief.
"""

from __future__ import annotations

from typing import Any

import jax
import jax.numpy as jnp
import numpy as np
from flax import struct
from gymnasium import spaces

from swarm_bench.belief import categorical, gaussian
from swarm_bench.core.locality import observation_mask
from swarm_bench.core.types import Env, Timestep
from swarm_bench.core.wrappers import InnerStateWrapper


@struct.dataclass
class BeliefCarry:
    """Belief bookkeeping carried between steps.

    Attributes:
        b: :class:`~swarm_bench.belief.gaussian.GaussianBelief` or
            :class:`~swarm_bench.belief.categorical.CategoricalBelief`.
        prev_components: ``[n_agents]`` int32 component labels of the last merge.
        prev_active: ``[n_targets]`` bool, targets active at the last step (to detect
            catches/cuts seen as they happen).
    """

    b: Any
    prev_components: jax.Array
    prev_active: jax.Array


@struct.dataclass
class BeliefEnvState:
    """State of :class:`BeliefEnv`: ``key`` and ``t`` mirror the inner state's."""

    key: jax.Array
    t: jax.Array
    inner: Any
    belief: BeliefCarry


class BeliefEnv(InnerStateWrapper):
    """A task whose observations carry per-agent belief features (see module docstring).

    Args:
        env: the task (must implement ``locality_view`` and the locality attributes).
        belief_radius: grid tasks: half-width in cells of the re-centred belief maps
            (default ``grid_size - 1``: the whole grid is visible from any cell).
        obs_std: continuous tasks: standard deviation (metres) of a sighting
            (default ``0.01 * world_size``).
        caught_hazard: per-step prior probability that a target unseen by the agent was
            caught (default 0: catches are learnt from sightings and absence only).
        agent_moves: grid tasks: moves of the agents' random-walk kernel (1, 5 or 9).
            Default ``env.action_space.n``.
        target_moves: grid tasks: moves of the targets' random-walk kernel. Default
            ``env.belief_target_moves`` if the task declares it, else 9.
        track_values: grid tasks: add the expected target-value map (tree strengths).
            Default: ``env.belief_track_values`` if declared, else False.
        calibrated: continuous tasks: the agents see the filter's Gaussians with their
            covariances times ``gaussian.CALIBRATED_COV_SCALE`` (features and metrics; the
            filter itself runs unchanged), so the 95% ellipse holds about 95% of the true
            positions (docs/beliefs.md); default False (the original belief, unchanged).
    """

    def __init__(self, env: Env, *, belief_radius: int | None = None, obs_std: float | None = None,
                 caught_hazard: float = 0.0, agent_moves: int | None = None,
                 target_moves: int | None = None, track_values: bool | None = None,
                 calibrated: bool = False):
        for attr in ("locality_view", "obs_radius", "world_size", "metric"):
            if not hasattr(env, attr):
                raise ValueError(f"{getattr(env, 'task_id', env)}: the belief wrapper needs "
                                 f"env.{attr}; implement the locality contract of swarm_bench.core.types")
        if isinstance(env, BeliefEnv):
            raise ValueError("make_belief_env: env is already belief-wrapped")
        if not 0.0 <= caught_hazard < 1.0:
            raise ValueError(f"caught_hazard must be in [0, 1), got {caught_hazard}")
        super().__init__(env)  # static attributes; observation_space is replaced below
        self.metric = env.metric
        self.obs_radius = env.obs_radius
        self.comm_radius = getattr(env, "comm_radius", None)
        self.world_size = env.world_size
        self.caught_hazard = float(caught_hazard)
        if calibrated and env.metric != "euclidean":
            raise ValueError(f"{getattr(env, 'task_id', env)}: calibrated=True is an option of the "
                             "Gaussian belief (continuous tasks); grid beliefs are already "
                             "conservative (docs/beliefs.md); drop calibrated")
        self.calibrated = bool(calibrated)
        self.cov_scale = gaussian.CALIBRATED_COV_SCALE if self.calibrated else 1.0
        shapes = jax.eval_shape(lambda k: env.locality_view(env.reset(k)[0]), jax.random.key(0))
        self.n_targets = int(shapes.target_pos.shape[0])
        n = self.num_agents
        self._others = jnp.asarray(np.array([[j for j in range(n) if j != i] for i in range(n)],
                                            np.int32).reshape(n, max(n - 1, 0)))
        if env.metric == "euclidean":
            self.kind = "gaussian"
            for attr in ("cat_max_speed", "mouse_max_speed"):
                if not hasattr(env, attr):
                    raise ValueError(f"{env.task_id}: Gaussian beliefs need env.{attr} (metres per step)")
            w = float(env.world_size)
            self.obs_std = float(obs_std) if obs_std is not None else 0.01 * w
            if self.obs_std <= 0:
                raise ValueError(f"obs_std must be > 0 metres, got {self.obs_std}")
            self._max_step = jnp.concatenate([
                jnp.full((n,), float(env.cat_max_speed), jnp.float32),
                jnp.full((self.n_targets,), float(env.mouse_max_speed), jnp.float32)])
            n_feat = gaussian.feature_size(n, self.n_targets)
        elif env.metric == "chebyshev":
            self.kind = "categorical"
            g = int(env.world_size)
            self.grid_size = g
            self.agent_moves = int(agent_moves if agent_moves is not None else env.action_space.n)
            default_t = getattr(env, "belief_target_moves", 9)
            self.target_moves = int(target_moves if target_moves is not None else default_t)
            for name, v in (("agent_moves", self.agent_moves), ("target_moves", self.target_moves)):
                if v not in (1, 5, 9):
                    raise ValueError(f"{name} must be 1, 5 or 9 (random-walk kernel moves), got {v}")
            default_v = getattr(env, "belief_track_values", False)
            self.track_values = bool(default_v if track_values is None else track_values)
            self.belief_radius = int(g - 1 if belief_radius is None else belief_radius)
            if self.belief_radius < 0:
                raise ValueError(f"belief_radius must be >= 0 cells, got {self.belief_radius}")
            self.value_scale = float(max(n, 1))
            self.value_prior = 0.5 * (1.0 + n)
            n_feat = categorical.feature_size(n, self.belief_radius, self.track_values)
        else:
            raise ValueError(f"{env.task_id}: unknown metric {env.metric!r}")
        self.feature_size = int(n_feat)
        self.inner_obs_size = int(env.observation_space.shape[0])
        inner = env.observation_space
        low = np.concatenate([np.broadcast_to(inner.low, inner.shape),
                              np.full((n_feat,), -np.inf if self.kind == "gaussian" else 0.0)])
        high = np.concatenate([np.broadcast_to(inner.high, inner.shape), np.full((n_feat,), np.inf)])
        self.observation_space = spaces.Box(low.astype(np.float32), high.astype(np.float32),
                                            (self.inner_obs_size + n_feat,), np.float32)

    # ------------------------------------------------------------------ API
    def reset(self, key: jax.Array) -> tuple[BeliefEnvState, Timestep]:
        """Reset the task; every agent starts from the prior and its first observation."""
        inner, ts = self.env.reset(key)
        view = self.env.locality_view(inner)
        n, m = self.num_agents, self.n_targets
        if self.kind == "gaussian":
            b0 = gaussian.prior(n, n + m, float(self.world_size))
        else:
            b0 = categorical.prior(n, n + m, self.grid_size)
        carry = BeliefCarry(b0, jnp.arange(n, dtype=jnp.int32), view.target_active)
        return self._finish(inner, ts, view, carry, predict=False)

    def step(self, state: BeliefEnvState, actions: jax.Array) -> tuple[BeliefEnvState, Timestep]:
        """Step the task, then predict, pool and update every agent's belief."""
        inner, ts = self.env.step(state.inner, actions)
        return self._finish(inner, ts, self.env.locality_view(inner), state.belief, predict=True)

    # global_state (critics see the truth, not beliefs), locality_view and greedy_actions
    # (which ignore beliefs) are the task's, from InnerStateWrapper.

    def belief_features(self, state: BeliefEnvState) -> jax.Array:
        """``[n_agents, feature_size]`` belief features of ``state`` (the obs tail)."""
        return self._features(self.exposed(state.belief.b), self.env.locality_view(state.inner))

    def exposed(self, b: Any) -> Any:
        """The belief the agents see: the filter's, covariances inflated when ``calibrated``."""
        return gaussian.inflate(b, self.cov_scale) if self.calibrated else b

    # ------------------------------------------------------------------ internals
    def _masks(self, view, prev_active):
        n = self.num_agents
        r, metric = self.obs_radius, self.metric
        seen_ag = jnp.logical_or(observation_mask(view.agent_pos, view.agent_pos, r, metric),
                                 jnp.eye(n, dtype=bool))
        seen_tg = observation_mask(view.agent_pos, view.target_pos, r, metric, view.target_active)
        near_tg = observation_mask(view.agent_pos, view.target_pos, r, metric)
        newly = jnp.logical_and(~view.target_active, prev_active)
        seen = jnp.concatenate([seen_ag, seen_tg], axis=1)
        witnessed = jnp.concatenate([jnp.zeros((n, n), bool), near_tg & newly[None, :]], axis=1)
        is_target = jnp.concatenate([jnp.zeros((n,), bool), jnp.ones((self.n_targets,), bool)])
        tracked = jnp.concatenate([~jnp.eye(n, dtype=bool),
                                   jnp.broadcast_to(view.target_active[None, :], (n, self.n_targets))], 1)
        entity_pos = jnp.concatenate([view.agent_pos, view.target_pos], 0).astype(jnp.float32)
        return seen, witnessed, is_target, tracked, entity_pos

    def _features(self, b, view) -> jax.Array:
        n = self.num_agents
        if self.kind == "gaussian":
            return gaussian.features(b, view.agent_pos, self._others, n, float(self.world_size))
        values = view.target_value.astype(jnp.float32) if self.track_values else None
        return categorical.features(b, view.agent_pos, self._others, n, self.grid_size,
                                    self.belief_radius, values, self.value_prior, self.value_scale)

    def _finish(self, inner, ts: Timestep, view, carry: BeliefCarry, predict: bool):
        n = self.num_agents
        comps = ts.info["components"].astype(jnp.int32)
        seen, witnessed, is_target, tracked, entity_pos = self._masks(view, carry.prev_active)
        kw = dict(components=comps, prev_components=carry.prev_components, agent_pos=view.agent_pos,
                  entity_pos=entity_pos, seen=seen, witnessed_caught=witnessed, is_target=is_target,
                  obs_radius=float(self.obs_radius))
        hazard = jnp.where(is_target, self.caught_hazard, 0.0)
        if self.kind == "gaussian":
            w = float(self.world_size)
            b = carry.b
            if predict:
                b = gaussian.predict(b, self._max_step, w, hazard)
            b = gaussian.filter_step(b, world_size=w, obs_var=self.obs_std ** 2, **kw)
            met = gaussian.metrics(self.exposed(b), entity_pos, tracked)
        else:
            b = carry.b
            if predict:
                b = categorical.predict(b, self.grid_size, n, self.agent_moves, self.target_moves,
                                        self.caught_hazard)
            b = categorical.filter_step(b, grid_size=self.grid_size, **kw)
            met = categorical.metrics(b, entity_pos, tracked, self.grid_size)
        feats = self._features(self.exposed(b), view)
        obs = jnp.concatenate([ts.obs.astype(jnp.float32), feats], axis=-1)
        info = dict(ts.info)
        info.update(met)
        new_carry = BeliefCarry(b, comps, view.target_active)
        state = BeliefEnvState(key=inner.key, t=inner.t, inner=inner, belief=new_carry)
        return state, ts.replace(obs=obs, info=info)


def make_belief_env(env: Env, **kwargs: Any) -> BeliefEnv:
    """Wrap ``env`` so observations carry belief features (see :class:`BeliefEnv`)."""
    return BeliefEnv(env, **kwargs)
