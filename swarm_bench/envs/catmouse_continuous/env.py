"""catmouse-continuous: cats chase evasive mice in a walled square arena (MuJoCo MJX).

Rules, units and the observation layout are documented in docs/tasks/catmouse-continuous.md.
One control step: mice pick velocities (mice.py), cats' actions become motor forces,
``substeps`` calls of ``mjx.step``, each followed by the JAX wall clamp, then catches, rewards,
observations and the communication graph. The state keeps only ``qpos``/``qvel`` (plus task
fields); a template ``mjx.Data`` is filled from them each step, which is exact here because
contacts are off and there are no constraints, so nothing else carries over between steps.
"""

from __future__ import annotations

import dataclasses
import math

import gymnasium
import jax
import jax.numpy as jnp
import numpy as np
from flax import struct

from swarm_bench._mjx import mjx
from swarm_bench.core.config import param
from swarm_bench.core.locality import locality_info, observation_mask, pairwise_distance
from swarm_bench.core.neighbours import METHODS, knn
from swarm_bench.core.spaces import layout_box
from swarm_bench.core.types import (
    Env,
    LocalityView,
    Timestep,
    hold_after_end,
    reward_terms_info,
    sanitize_continuous,
    total_reward,
    zero_after_end,
)
from swarm_bench.envs.catmouse_continuous import mice
from swarm_bench.envs.catmouse_continuous.scene import SceneParams, build_model, layout


@dataclasses.dataclass(frozen=True)
class CatMouseContinuousConfig:
    """Parameters of catmouse-continuous (SI units: metres, seconds, radians)."""

    n_cats: int = param(2, lo=1, hi=256, doc="number of cats (agents)")
    n_mice: int = param(6, lo=1, hi=256, doc="number of mice")
    arena_size: float = param(4.0, lo=0.5, hi=1000.0, doc="side L of the square arena [0,L]^2, m")
    obs_radius: float = param(1.0, lo=0.0, hi=1e4, doc="cat observation radius, m")
    comm_radius: float = param(1.0, lo=0.0, hi=1e4, allow=(-1.0,), doc="communication radius, m; -1 = off")
    catch_radius: float = param(0.2, lo=0.0, hi=1e4, doc="a cat within this centre distance catches, m")
    cat_radius: float = param(0.1, lo=0.0, hi=100.0, doc="cat sphere radius, m")
    mouse_radius: float = param(0.075, lo=0.0, hi=100.0, doc="mouse sphere radius, m")
    cat_max_speed: float = param(1.0, lo=0.0, hi=100.0, doc="cat terminal speed at full force, m/s")
    cat_response_time: float = param(0.2, lo=1e-3, hi=100.0, doc="cat mass / drag, s")
    mouse_speed: float = param(1.5, lo=0.0, hi=100.0, doc="mouse speed when fleeing, m/s")
    mouse_wander_speed: float = param(0.5, lo=0.0, hi=100.0, doc="mouse speed when wandering, m/s")
    mouse_sense_radius: float = param(1.0, lo=0.0, hi=1e4, doc="radius within which a mouse sees cats, m")
    mouse_flee_noise: float = param(0.2, lo=0.0, hi=10.0, doc="std of the flee heading noise, rad")
    mouse_wander_noise: float = param(0.5, lo=0.0, hi=10.0, doc="std of wander heading change per step, rad")
    control_dt: float = param(0.1, lo=1e-3, hi=10.0, doc="seconds per control step")
    substeps: int = param(1, lo=1, hi=100, doc="physics steps (mjx.step) per control step")
    action_mode: str = param("force", choices=("force", "heading"), doc="force: [-1,1]^2; heading: [0,1]")
    max_steps: int = param(200, lo=1, hi=100000, doc="episode limit in control steps (truncation)")
    step_cost: float = param(-0.1, lo=-1e3, hi=0.0, doc="reward added to every cat every step")
    catch_reward: float = param(10.0, lo=0.0, hi=1e4, doc="reward per caught mouse per catching cat")
    shaping_coef: float = param(0.0, lo=0.0, hi=1e3, doc="per-step penalty per metre to nearest seen mouse")
    # Size-invariant observations (issue 27). Added to existing versions with defaults that
    # reproduce them exactly (``added=True``: config hashes stay as they were).
    obs: str = param("dense", choices=("dense", "local"), added=True,
                     doc="dense: a slot per cat and mouse (grows with N, M); local: K nearest of each")
    k_neighbours: int = param(4, lo=1, hi=64, added=True,
                              doc="obs=local: nearest cats and nearest uncaught mice each cat sees")
    obs_id: bool = param(False, added=True, doc="obs=local: append the one-hot cat id (size-dependent)")
    neighbour_search: str = param("auto", choices=METHODS, added=True,
                                  doc="obs=local: auto/dense/grid (cell lists, O(N K))")
    cell_capacity: int = param(16, lo=1, hi=4096, added=True,
                               doc="grid search: slots per cell; overflow counted in info")

    def check(self) -> None:
        """Cross-field rules; raises ValueError naming the keys."""
        for name in ("cat_radius", "mouse_radius"):
            if getattr(self, name) <= 0:  # MuJoCo rejects a sphere of size 0 deep inside the model build
                raise ValueError(f"{name}={getattr(self, name)} must be > 0 (a sphere radius in metres); "
                                 f"give e.g. {name}=0.05")
        if self.catch_radius >= self.arena_size:
            raise ValueError(f"catch_radius={self.catch_radius} must be < arena_size={self.arena_size}")
        if 2 * max(self.cat_radius, self.mouse_radius) >= self.arena_size:
            raise ValueError("cat_radius/mouse_radius too large: need 2 * radius < arena_size")
        if self.control_dt / self.substeps > self.cat_response_time:
            raise ValueError(
                f"control_dt/substeps={self.control_dt / self.substeps} s exceeds cat_response_time="
                f"{self.cat_response_time} s: explicit Euler would overshoot; raise substeps")


@struct.dataclass
class CatMouseState:
    """Dynamic state: ``qpos``/``qvel`` ``[2(N+M)]`` (cats then mice, x/y interleaved, m and
    m/s), ``heading`` ``[M]`` mouse wander headings (rad), ``caught`` ``[M]`` bool, ``t``."""

    key: jax.Array
    t: jax.Array
    qpos: jax.Array
    qvel: jax.Array
    heading: jax.Array
    caught: jax.Array


class CatMouseContinuous(Env):
    """N cats (agents) catch M scripted evasive mice in a square arena; see the task card."""

    metric = "euclidean"

    @staticmethod
    def default_config() -> CatMouseContinuousConfig:
        """The default (frozen) config; override through ``swarm_bench.make``."""
        return CatMouseContinuousConfig()

    def __init__(self, cfg: CatMouseContinuousConfig | None = None):
        cfg = cfg or self.default_config()
        cfg.check()
        self.cfg = cfg
        n, m = cfg.n_cats, cfg.n_mice
        self.num_agents, self.n_mice = n, m
        self.obs_radius, self.comm_radius = cfg.obs_radius, cfg.comm_radius
        self.world_size = cfg.arena_size
        self.dt_control = cfg.control_dt
        self.cat_max_speed = cfg.cat_max_speed * cfg.control_dt      # m per control step
        self.mouse_max_speed = max(cfg.mouse_speed, cfg.mouse_wander_speed) * cfg.control_dt
        #: What the MJCF scene is composed from (``scene.build_spec(env.scene_params)``).
        self.scene_params = SceneParams(
            n, m, cfg.arena_size, cfg.cat_radius, cfg.mouse_radius, cfg.cat_max_speed,
            cfg.cat_response_time, cfg.control_dt / cfg.substeps)
        self._build_physics()
        radius = np.r_[np.full(n, cfg.cat_radius), np.full(m, cfg.mouse_radius)].astype(np.float32)
        self._lo = radius[:, None]                                      # [N+M, 1]
        self._hi = (cfg.arena_size - radius)[:, None]
        if cfg.action_mode == "force":
            self.action_space = gymnasium.spaces.Box(-1.0, 1.0, (2,), np.float32)
        else:
            self.action_space = gymnasium.spaces.Box(0.0, 1.0, (1,), np.float32)
        if cfg.obs == "local":
            k, ids = cfg.k_neighbours, n if cfg.obs_id else 0
            self.obs_dim = 4 + ids + 10 * k
            # Relative velocities are scaled by the largest closing speed of the pair (2 x cat
            # top speed; cat + mouse top speed), so they lie in [-1, 1] like the rest.
            self.observation_space = layout_box(
                [(2, 0, 1), (2, -1, 1), (ids, 0, 1)] + [(4, -1, 1), (1, 0, 1)] * (2 * k))
        else:
            self.obs_dim = 4 + n + 3 * (n - 1) + 4 * m
            # Bounds by construction: positions / L lie in [0, 1] (walls clamp them); speeds /
            # top speed in [-1, 1] (cat forces are capped at the terminal speed, mice move at
            # most at their speed); seen entities are within obs_radius, so relative positions
            # / obs_radius lie in [-1, 1] (0 when unseen); flags, one-hots and t / T in [0, 1].
            self.observation_space = layout_box(
                [(2, 0, 1), (2, -1, 1), (n, 0, 1)] + [(2, -1, 1), (1, 0, 1)] * (n - 1)
                + [(2, -1, 1), (2, 0, 1)] * m)
        self.global_state_size = 4 * n + 5 * m + 1
        self.global_state_space = layout_box(
            [(2 * n, 0, 1), (2 * n, -1, 1), (2 * m, 0, 1), (2 * m, -1, 1), (m + 1, 0, 1)])

    @property
    def obs_size_invariant(self) -> bool:
        """True for ``obs="local"`` without ``obs_id``: the K-nearest layout does not depend on
        ``n_cats`` or ``n_mice`` (the dense layout and the one-hot id do)."""
        return self.cfg.obs == "local" and not self.cfg.obs_id

    def _build_physics(self) -> None:
        """The MuJoCo model and MJX data template of the scene (a swarm variant that
        integrates the same equations in plain JAX overrides this to build nothing)."""
        self.mj_model = build_model(self.scene_params)
        self.ids = layout(self.mj_model, self.num_agents, self.n_mice)   # documented joint order
        self.mjx_model = mjx.put_model(self.mj_model)
        self._data0 = mjx.make_data(self.mjx_model)

    # ------------------------------------------------------------------ API
    def reset(self, key: jax.Array) -> tuple[CatMouseState, Timestep]:
        """Uniform random positions (mice at least 2 catch radii from every cat), at rest."""
        n, m, c = self.num_agents, self.n_mice, self.cfg
        key, kc, kmi, kh = jax.random.split(key, 4)
        cat = jax.random.uniform(kc, (n, 2), minval=self._lo[:n], maxval=self._hi[:n])
        # Rejection with static shapes: 8 candidates per mouse, keep the first far enough away
        # (uniform over the allowed region); if none is (crowded arenas), the farthest one.
        cand = jax.random.uniform(kmi, (8, m, 2), minval=self._lo[n:], maxval=self._hi[n:])
        far = jax.vmap(lambda p: jnp.min(pairwise_distance(p, cat, "euclidean"), axis=1))(cand)
        ok = far > 2 * c.catch_radius
        pick = jnp.where(jnp.any(ok, axis=0), jnp.argmax(ok, axis=0), jnp.argmax(far, axis=0))
        mouse = cand[pick, jnp.arange(m)]
        qpos = jnp.concatenate([cat, mouse]).reshape(-1)
        state = CatMouseState(key, jnp.int32(0), qpos, jnp.zeros_like(qpos),
                              jax.random.uniform(kh, (m,), maxval=2 * math.pi), jnp.zeros((m,), bool))
        return state, self._timestep(state, self.zero_reward_terms(), jnp.bool_(False), jnp.int32(0),
                                     jnp.int32(0))

    def step(self, state: CatMouseState, actions: jax.Array) -> tuple[CatMouseState, Timestep]:
        """One control step with ``actions`` ``[n_cats, 2]`` (force) or ``[n_cats, 1]`` (heading)."""
        actions = self.check_actions(actions)
        a, n_invalid = sanitize_continuous(actions, float(self.action_space.low[0]),
                                           float(self.action_space.high[0]))
        n, c = self.num_agents, self.cfg
        key, k_mice = jax.random.split(state.key)
        pos = state.qpos.reshape(-1, 2)
        mvel, heading, _ = mice.mouse_velocities(
            k_mice, pos[n:], state.heading, ~state.caught, pos[:n], self._lo[n:], self._hi[n:],
            sense_radius=c.mouse_sense_radius, flee_speed=c.mouse_speed, wander_speed=c.mouse_wander_speed,
            flee_noise=c.mouse_flee_noise, wander_noise=c.mouse_wander_noise)
        qvel = jnp.concatenate([state.qvel.reshape(-1, 2)[:n], mvel]).reshape(-1)
        qpos, qvel = self._physics(state.qpos, qvel, self._force(a))
        finite = jnp.isfinite(qpos) & jnp.isfinite(qvel)
        ok = jnp.all(finite)
        # Non-finite physics: keep the previous positions (non-finite ones zeroed, then clamped
        # into the arena) with zero velocity; the episode terminates below.
        prev = jnp.clip(jnp.nan_to_num(state.qpos, nan=0.0, posinf=0.0, neginf=0.0).reshape(-1, 2),
                        self._lo, self._hi).reshape(-1)
        qpos, qvel = jnp.where(ok, qpos, prev), jnp.where(ok, qvel, 0.0)
        cat_pos, mouse_pos = qpos.reshape(-1, 2)[:n], qpos.reshape(-1, 2)[n:]
        close = (pairwise_distance(cat_pos, mouse_pos, "euclidean") <= c.catch_radius) & ~state.caught[None]
        caught = state.caught | jnp.any(close, axis=0)
        qvel = qvel.reshape(-1, 2).at[n:].multiply(~caught[:, None]).reshape(-1)   # caught mice stop
        new = state.replace(key=key, t=state.t + 1, qpos=qpos, qvel=qvel, heading=heading, caught=caught)
        # A step from an ended episode holds it (core/types.hold_after_end): no reward, flags kept.
        ended = self.episode_ended(state)
        new = hold_after_end(ended, state, new)
        terminated = jnp.all(new.caught) | (~ok & ~ended)
        return new, self._timestep(new, zero_after_end(ended, self._get_reward(new, close)), terminated,
                                   n_invalid, jnp.sum(~finite).astype(jnp.int32))

    def episode_ended(self, state) -> jax.Array:
        """Scalar bool: ``state``'s episode is over (time limit reached or every mouse caught);
        stepping it is a no-op with zero reward (see ``core/types.hold_after_end``)."""
        return (state.t >= self.cfg.max_steps) | jnp.all(state.caught)

    def global_state(self, state: CatMouseState) -> jax.Array:
        """``[4N + 5M + 1]``: positions / L, velocities / speed (cats then mice), caught, t / max_steps."""
        n, c = self.num_agents, self.cfg
        pos = state.qpos.reshape(-1, 2) / c.arena_size
        vel = state.qvel.reshape(-1, 2)
        vel = jnp.concatenate([vel[:n] / max(c.cat_max_speed, 1e-6),
                               vel[n:] / max(c.mouse_speed, c.mouse_wander_speed, 1e-6)])
        parts = [pos[:n].ravel(), vel[:n].ravel(), pos[n:].ravel(), vel[n:].ravel(),
                 state.caught.astype(jnp.float32), (state.t / c.max_steps)[None]]
        return jnp.concatenate(parts).astype(jnp.float32)

    def locality_view(self, state: CatMouseState) -> LocalityView:
        """Cat and mouse positions (m) for beliefs and scripted policies."""
        pos = state.qpos.reshape(-1, 2)
        n = self.num_agents
        return LocalityView(pos[:n], pos[n:], ~state.caught, jnp.ones((self.n_mice,), jnp.float32))

    def greedy_actions(self, state: CatMouseState, key: jax.Array) -> jax.Array:
        """Full speed toward the nearest SEEN uncaught mouse, else a random direction."""
        v = self.locality_view(state)
        seen = observation_mask(v.agent_pos, v.target_pos, self.obs_radius, self.metric, v.target_active)
        d = jnp.where(seen, pairwise_distance(v.agent_pos, v.target_pos, self.metric), jnp.inf)
        target = v.target_pos[jnp.argmin(d, axis=1)] - v.agent_pos
        rand = jax.random.uniform(key, (self.num_agents,), maxval=2 * math.pi)
        ang = jnp.where(jnp.any(seen, axis=1), jnp.arctan2(target[:, 1], target[:, 0]), rand)
        if self.cfg.action_mode == "heading":
            return (jnp.mod(ang, 2 * math.pi) / (2 * math.pi))[:, None].astype(jnp.float32)
        return jnp.stack([jnp.cos(ang), jnp.sin(ang)], axis=-1).astype(jnp.float32)

    # ------------------------------------------------------------------ internals
    def _force(self, a: jax.Array) -> jax.Array:
        """Motor controls ``[2N]`` in [-1, 1]: force mode clips |a| to 1 (isotropic top speed)."""
        if self.cfg.action_mode == "heading":
            ang = 2 * math.pi * a[:, 0]
            u = jnp.stack([jnp.cos(ang), jnp.sin(ang)], axis=-1)
        else:
            u = a / jnp.maximum(jnp.linalg.norm(a, axis=-1, keepdims=True), 1.0)
        return u.reshape(-1)

    def _physics(self, qpos: jax.Array, qvel: jax.Array, ctrl: jax.Array) -> tuple[jax.Array, jax.Array]:
        """``substeps`` x (mjx.step, then the wall clamp). Walls: positions are clamped into
        [r, L - r] and a velocity component pointing out through a wall is removed (tangential
        kept), so bodies slide along walls; no solver constraints are added."""
        d = self._data0.replace(qpos=qpos, qvel=qvel, ctrl=ctrl)
        for _ in range(self.cfg.substeps):
            d = mjx.step(self.mjx_model, d)
            p, v = d.qpos.reshape(-1, 2), d.qvel.reshape(-1, 2)
            v = jnp.where(((p <= self._lo) & (v < 0)) | ((p >= self._hi) & (v > 0)), 0.0, v)
            p = jnp.clip(p, self._lo, self._hi)
            d = d.replace(qpos=p.reshape(-1), qvel=v.reshape(-1))
        return d.qpos, d.qvel

    def _local_view(self, state) -> tuple[jax.Array, jax.Array]:
        """``obs="local"``: ``([N, 10 K] features, overflow)``. For the K nearest other cats, then
        the K nearest uncaught mice, within obs_radius (nearest first, ties to the lower
        index): relative position / obs_radius, relative velocity / closing speed, seen flag;
        empty slots are all zero (unseen). ``overflow``: int32 entities the grid search could
        not hold (0 for the dense search), reported as ``info["neighbour_overflow"]``."""
        n, c = self.num_agents, self.cfg
        pos, vel = state.qpos.reshape(-1, 2), state.qvel.reshape(-1, 2)
        kw = dict(world_size=c.arena_size, cell_capacity=c.cell_capacity, method=c.neighbour_search)
        near_c = knn(pos[:n], pos[:n], c.obs_radius, c.k_neighbours, exclude_self=True, **kw)
        near_m = knn(pos[:n], pos[n:], c.obs_radius, c.k_neighbours, target_active=~state.caught, **kw)
        inv_r = 1.0 / max(c.obs_radius, 1e-6)
        mouse_top = max(c.mouse_speed, c.mouse_wander_speed)

        def slots(idx, tpos, tvel, closing):
            seen = (idx >= 0)[..., None]
            j = jnp.maximum(idx, 0)
            rel = (tpos[j] - pos[:n, None]) * inv_r
            rv = (tvel[j] - vel[:n, None]) / max(closing, 1e-6)
            return jnp.where(seen, jnp.concatenate([rel, rv, jnp.ones_like(rel[..., :1])], -1), 0.0)

        cats = slots(near_c.index, pos[:n], vel[:n], 2 * c.cat_max_speed)
        mice_f = slots(near_m.index, pos[n:], vel[n:], c.cat_max_speed + mouse_top)
        feats = jnp.concatenate([cats, mice_f], axis=1).reshape(n, -1)
        return feats.astype(jnp.float32), near_c.overflow + near_m.overflow

    def _get_obs(self, state: CatMouseState) -> jax.Array:
        """``[N, obs_dim]``. Dense (default): own pos/L, own vel/speed, one-hot id, other cats
        (rel/obs_r, seen), mice (rel/obs_r, seen, caught); unseen entities have zero relative
        position. Local: own pos/L, own vel/speed, the one-hot id only with ``obs_id``, then
        :meth:`_local_view`'s features."""
        n, c = self.num_agents, self.cfg
        if c.obs == "local":
            own = [state.qpos.reshape(-1, 2)[:n] / c.arena_size,
                   state.qvel.reshape(-1, 2)[:n] / max(c.cat_max_speed, 1e-6)]
            if c.obs_id:
                own.append(jnp.eye(n, dtype=jnp.float32))
            return jnp.concatenate([*own, self._local_view(state)[0]], -1).astype(jnp.float32)
        pos, vel = state.qpos.reshape(-1, 2), state.qvel.reshape(-1, 2)
        cat, mouse = pos[:n], pos[n:]
        inv_r = 1.0 / max(c.obs_radius, 1e-6)
        see_c = _drop_self(observation_mask(cat, cat, c.obs_radius, self.metric))      # [N, N-1]
        rel_c = _drop_self((cat[None] - cat[:, None, :]) * inv_r)                     # [N, N-1, 2]
        see_m = observation_mask(cat, mouse, c.obs_radius, self.metric, ~state.caught)
        rel_m = (mouse[None] - cat[:, None, :]) * inv_r                              # [N, M, 2]
        f32 = jnp.float32
        cats = jnp.concatenate([rel_c * see_c[..., None], see_c[..., None].astype(f32)], -1)
        caught = jnp.broadcast_to(state.caught[None, :, None], see_m.shape + (1,)).astype(f32)
        mice_f = jnp.concatenate([rel_m * see_m[..., None], see_m[..., None].astype(f32), caught], -1)
        own = jnp.concatenate([cat / c.arena_size, vel[:n] / max(c.cat_max_speed, 1e-6),
                               jnp.eye(n, dtype=f32)], -1)
        return jnp.concatenate([own, cats.reshape(n, -1), mice_f.reshape(n, -1)], -1).astype(f32)

    def _get_reward(self, state: CatMouseState, close: jax.Array) -> dict[str, jax.Array]:
        """Reward terms, each ``[N]`` (their sum, in this order, is the reward): ``step_cost``;
        ``catch`` = catch_reward * (mice this cat caught now); ``shaping`` = -shaping_coef *
        (distance to the nearest seen uncaught mouse in m, obs_radius when none is seen)."""
        c, n = self.cfg, self.num_agents
        terms = {"step_cost": jnp.full((n,), c.step_cost, jnp.float32),
                 "catch": c.catch_reward * jnp.sum(close, axis=1).astype(jnp.float32)}
        if c.shaping_coef > 0:
            pos = state.qpos.reshape(-1, 2)
            seen = observation_mask(pos[:n], pos[n:], c.obs_radius, self.metric, ~state.caught)
            d = jnp.where(seen, pairwise_distance(pos[:n], pos[n:], self.metric), c.obs_radius)
            # r + (-x) is exactly r - x in IEEE arithmetic: the total is unchanged.
            terms["shaping"] = -(c.shaping_coef * jnp.minimum(jnp.min(d, axis=1), c.obs_radius))
        return terms

    def zero_reward_terms(self) -> dict[str, jax.Array]:
        """Every reward term at zero (the reset timestep's), ``[N]`` each."""
        zero = jnp.zeros((self.num_agents,), jnp.float32)
        names = ("step_cost", "catch", "shaping") if self.cfg.shaping_coef > 0 else ("step_cost", "catch")
        return dict.fromkeys(names, zero)

    def _timestep(self, state, terms, terminated, n_invalid, nonfinite) -> Timestep:
        """``terms``: :meth:`_get_reward`'s dict; the reward is their sum, ``info["reward/*"]`` each."""
        n = self.num_agents
        truncated = (state.t >= self.cfg.max_steps) & ~terminated
        info = locality_info(state.qpos.reshape(-1, 2)[:n], self.comm_radius, self.metric)
        info.update(caught=state.caught, n_caught=jnp.sum(state.caught).astype(jnp.int32),
                    invalid_actions=n_invalid, nonfinite=nonfinite)
        if self.cfg.obs == "local":
            # Recomputes _get_obs's searches; XLA merges the identical computations under jit.
            info["neighbour_overflow"] = self._local_view(state)[1]
        info.update(reward_terms_info(terms, n))
        return Timestep(self._get_obs(state), total_reward(terms, n), terminated, truncated, info)


def _drop_self(x: jax.Array) -> jax.Array:
    """``[n, n, ...] -> [n, n-1, ...]``: remove the diagonal (j == i), keeping j's order.

    Static reshapes and slices instead of a gather: the flattened matrix minus its first
    entry splits into rows of n + 1 whose first n entries are the off-diagonal ones.
    """
    n, rest = x.shape[0], x.shape[2:]
    if n == 1:
        return jnp.zeros((1, 0, *rest), x.dtype)
    flat = x.reshape((n * n, *rest))[1:]                     # (n - 1) * (n + 1) entries
    return flat.reshape((n - 1, n + 1, *rest))[:, :n].reshape((n, n - 1, *rest))
