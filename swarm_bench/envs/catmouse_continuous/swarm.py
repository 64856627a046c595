"""catmouse-swarm: catmouse-continuous-v0's cats and mice at thousands per world.

The rules, rewards and contact-free physics are v0's (docs/tasks/catmouse-continuous.md);
what changes is that nothing costs ``O(N^2)`` (task card: docs/tasks/catmouse-swarm.md):

- **Arena at a fixed density**: side ``L = sqrt((n_cats + n_mice) / density)`` metres, so
  each cat's neighbourhood looks the same at every swarm size.
- **Local observations** (v0's ``obs="local"``): own state, the K nearest cats and the K
  nearest uncaught mice within the observation radius; ``obs_dim = 4 + 10 K`` whatever N, M.
- **Neighbour search** by cell lists (:mod:`swarm_bench.core.neighbours`) for everything
  that v0 does with ``[N, M]`` or ``[N, N]`` matrices: observations, catches (counts within
  the catch radius), the mice's flight (each mouse flees from its K nearest sensed cats),
  shaping, the greedy policy and the spawn rule (mice start 2 catch radii from every cat).
- **Communication** as a neighbour table: ``info["comm_neighbours"]`` ``[N, comm_k]`` int32
  (the nearest ``comm_k`` cats within the communication radius, ``-1`` padding) replaces
  v0's ``[N, N]`` ``info["comm"]``; ``info["components"]`` are the same canonical labels,
  from :func:`swarm_bench.core.components.components_from_neighbours`.
- **Physics** in plain JAX: the very equations of v0's MJCF scene under MuJoCo's Euler
  integrator (cats: ``v += dt (gear u - damping v) / mass``, then ``x += dt v``; mice move
  kinematically; v0's wall clamp), equal to ``mjx.step`` on the same scene to float rounding
  (tested). MJX has to build and step an ``N``-body model: 1.0 ms per step at 64 + 32 but
  11 ms at 256 + 128 on the CI CPU (superlinear) and minutes of model building and
  compilation at thousands of bodies, for equations that are a few multiply-adds per body.
  v1's contacts (MuJoCo's solver on every pair) would be far dearer still, so the swarm
  task is contact-free like v0.

Counters in ``info``: ``neighbour_overflow`` (entities a grid cell could not hold, summed over
this step's searches) and ``comm_overflow`` (cat pairs within the communication radius
missing from a full neighbour row, plus cell overflow); both 0 means every search was exact.
"""

from __future__ import annotations

import dataclasses
import math

import jax
import jax.numpy as jnp

from swarm_bench.core.components import components_from_neighbours
from swarm_bench.core.config import param
from swarm_bench.core.neighbours import knn
from swarm_bench.core.types import (
    Timestep,
    hold_after_end,
    reward_terms_info,
    sanitize_continuous,
    total_reward,
    zero_after_end,
)
from swarm_bench.envs.catmouse_continuous import mice
from swarm_bench.envs.catmouse_continuous.env import (
    CatMouseContinuous,
    CatMouseContinuousConfig,
    CatMouseState,
)
from swarm_bench.envs.catmouse_continuous.scene import CAT_MASS, build_model, cat_motor

#: Most cats and mice per world.
MAX_CATS, MAX_MICE = 4096, 2048


@dataclasses.dataclass(frozen=True)
class CatMouseSwarmConfig(CatMouseContinuousConfig):
    """v0's parameters (same meaning and units) with swarm sizes, local observations and an
    arena derived from the density (``arena_size = 0``)."""

    n_cats: int = param(256, lo=1, hi=MAX_CATS, doc="number of cats (agents)")
    n_mice: int = param(128, lo=1, hi=MAX_MICE, doc="number of mice")
    arena_size: float = param(0.0, lo=0.5, hi=1e4, allow=(0.0,),
                              doc="side of the square arena, m; 0 = sqrt((n_cats + n_mice) / density)")
    density: float = param(0.375, lo=1e-4, hi=100.0, doc="cats + mice per square metre (arena_size = 0)")
    obs: str = param("local", choices=("local",), doc="local: K nearest cats and mice (size-invariant)")
    k_neighbours: int = param(4, lo=1, hi=64, doc="nearest cats and nearest uncaught mice each cat sees")
    neighbour_search: str = param("grid", choices=("auto", "dense", "grid"),
                                  doc="grid: cell lists, O(N K); dense: O(N^2), for checks")
    comm_k: int = param(16, lo=1, hi=256, doc="communication neighbours listed per cat")

    def side(self) -> float:
        """The arena side in metres: ``arena_size``, or from the density when it is 0."""
        if self.arena_size > 0:
            return self.arena_size
        return math.sqrt((self.n_cats + self.n_mice) / self.density)

    def check(self) -> None:
        """v0's rules on the effective arena; ValueError names the keys."""
        dataclasses.replace(self, arena_size=self.side()).check_v0()

    def check_v0(self) -> None:
        """v0's own cross-field rules."""
        CatMouseContinuousConfig.check(self)


class CatMouseSwarm(CatMouseContinuous):
    """v0's task for swarms; see the module docstring and the task card."""

    @staticmethod
    def default_config() -> CatMouseSwarmConfig:
        """The default (frozen) config; override through ``swarm_bench.make``."""
        return CatMouseSwarmConfig()

    def __init__(self, cfg: CatMouseSwarmConfig | None = None):
        cfg = cfg or self.default_config()
        cfg.check()
        #: The config as given (``arena_size = 0``: from the density); ``self.cfg`` holds the side.
        self.given_cfg = cfg
        super().__init__(dataclasses.replace(cfg, arena_size=cfg.side()))
        c = self.cfg
        self._damping, self._gear = cat_motor(c.cat_max_speed, c.cat_response_time)  # as the scene
        self._dt = c.control_dt / c.substeps

    def _build_physics(self) -> None:
        """Nothing to build: :meth:`_physics` integrates the scene's equations in JAX."""
        self.mjx_model = self._data0 = self.ids = None
        self._mj_model = None

    @property
    def mj_model(self):
        """The MuJoCo scene of this swarm, for rendering only, built on first use (seconds
        for hundreds of bodies; stepping never needs it)."""
        if self._mj_model is None:
            self._mj_model = build_model(self.scene_params)
        return self._mj_model

    # ------------------------------------------------------------------ searches
    def _near(self, query, target, radius, k, **kw):
        c = self.cfg
        return knn(query, target, radius, k, world_size=c.arena_size, cell_capacity=c.cell_capacity,
                   method=c.neighbour_search, **kw)

    # ------------------------------------------------------------------ API
    def reset(self, key: jax.Array) -> tuple[CatMouseState, Timestep]:
        """v0's reset (uniform positions, each mouse the first of 8 candidates more than 2
        catch radii from every cat, else the candidate farthest from its nearest cat),
        with the distance test done by the neighbour search."""
        n, m, c = self.num_agents, self.n_mice, self.cfg
        key, kc, kmi, kh = jax.random.split(key, 4)
        cat = jax.random.uniform(kc, (n, 2), minval=self._lo[:n], maxval=self._hi[:n])
        cand = jax.random.uniform(kmi, (8, m, 2), minval=self._lo[n:], maxval=self._hi[n:])
        near = self._near(cand.reshape(-1, 2), cat, 2 * c.catch_radius, 1)
        ok = (near.count == 0).reshape(8, m)                 # every cat farther than 2 catch radii
        nearest = near.distance[:, 0].reshape(8, m)          # finite wherever ok is False
        pick = jnp.where(jnp.any(ok, axis=0), jnp.argmax(ok, axis=0), jnp.argmax(nearest, axis=0))
        mouse = cand[pick, jnp.arange(m)]
        qpos = jnp.concatenate([cat, mouse]).reshape(-1)
        state = CatMouseState(key, jnp.int32(0), qpos, jnp.zeros_like(qpos),
                              jax.random.uniform(kh, (m,), maxval=2 * math.pi), jnp.zeros((m,), bool))
        zero = self.zero_reward_terms()
        return state, self._swarm_timestep(state, zero, jnp.bool_(False), jnp.int32(0), jnp.int32(0),
                                           jnp.int32(near.overflow))

    def step(self, state: CatMouseState, actions: jax.Array) -> tuple[CatMouseState, Timestep]:
        """One control step (v0's order: mice, physics, catches, rewards, observations)."""
        actions = self.check_actions(actions)
        a, n_invalid = sanitize_continuous(actions, float(self.action_space.low[0]),
                                           float(self.action_space.high[0]))
        n, c = self.num_agents, self.cfg
        key, k_mice = jax.random.split(state.key)
        pos = state.qpos.reshape(-1, 2)
        mvel, heading, over_m = self._mice(k_mice, pos[:n], pos[n:], state)
        qvel = jnp.concatenate([state.qvel.reshape(-1, 2)[:n], mvel]).reshape(-1)
        qpos, qvel = self._physics(state.qpos, qvel, self._force(a))
        finite = jnp.isfinite(qpos) & jnp.isfinite(qvel)
        ok = jnp.all(finite)
        prev = jnp.clip(jnp.nan_to_num(state.qpos, nan=0.0, posinf=0.0, neginf=0.0).reshape(-1, 2),
                        self._lo, self._hi).reshape(-1)
        qpos, qvel = jnp.where(ok, qpos, prev), jnp.where(ok, qvel, 0.0)
        cat_pos, mouse_pos = qpos.reshape(-1, 2)[:n], qpos.reshape(-1, 2)[n:]
        # v0's close[i, j] = (|cat i - mouse j| <= catch_radius) & ~caught[j], as counts.
        per_cat = self._near(cat_pos, mouse_pos, c.catch_radius, 1, target_active=~state.caught)
        per_mouse = self._near(mouse_pos, cat_pos, c.catch_radius, 1)
        caught = state.caught | (per_mouse.count > 0)
        qvel = qvel.reshape(-1, 2).at[n:].multiply(~caught[:, None]).reshape(-1)
        new = state.replace(key=key, t=state.t + 1, qpos=qpos, qvel=qvel, heading=heading, caught=caught)
        ended = self.episode_ended(state)  # v0's rule: a step from an ended episode holds it
        new = hold_after_end(ended, state, new)
        terminated = jnp.all(new.caught) | (~ok & ~ended)
        terms = zero_after_end(ended, self._swarm_reward(new, per_cat.count))
        over = over_m + per_cat.overflow + per_mouse.overflow
        nonfinite = jnp.sum(~finite).astype(jnp.int32)
        return new, self._swarm_timestep(new, terms, terminated, n_invalid, nonfinite, over)

    def greedy_actions(self, state: CatMouseState, key: jax.Array) -> jax.Array:
        """v0's greedy policy: full speed toward the nearest seen uncaught mouse, else random."""
        n, c = self.num_agents, self.cfg
        pos = state.qpos.reshape(-1, 2)
        near = self._near(pos[:n], pos[n:], c.obs_radius, 1, target_active=~state.caught)
        target = pos[n:][jnp.maximum(near.index[:, 0], 0)] - pos[:n]
        rand = jax.random.uniform(key, (n,), maxval=2 * math.pi)
        ang = jnp.where(near.index[:, 0] >= 0, jnp.arctan2(target[:, 1], target[:, 0]), rand)
        if c.action_mode == "heading":
            return (jnp.mod(ang, 2 * math.pi) / (2 * math.pi))[:, None].astype(jnp.float32)
        return jnp.stack([jnp.cos(ang), jnp.sin(ang)], axis=-1).astype(jnp.float32)

    # ------------------------------------------------------------------ internals
    def _mice(self, key, cat, mouse, state):
        """v0's evasion (:func:`mice.mouse_velocities`), each mouse fleeing from its K nearest
        cats within the sense radius; returns ``(velocity [M, 2], heading [M], overflow)``."""
        c, m = self.cfg, self.n_mice
        near = self._near(mouse, cat, c.mouse_sense_radius, c.k_neighbours)
        # Empty slots become a point well outside the sense radius: not sensed.
        away = mouse[:, None, :] + (4.0 * max(c.mouse_sense_radius, 0.0) + 1.0)
        seen_cats = jnp.where(near.index[..., None] >= 0, cat[jnp.maximum(near.index, 0)], away)  # [M, K, 2]

        def one(k, p, h, act, cats, lo, hi):
            v, h2, _ = mice.mouse_velocities(
                k, p[None], h[None], act[None], cats, lo[None], hi[None],
                sense_radius=c.mouse_sense_radius, flee_speed=c.mouse_speed,
                wander_speed=c.mouse_wander_speed, flee_noise=c.mouse_flee_noise,
                wander_noise=c.mouse_wander_noise)
            return v[0], h2[0]

        n = self.num_agents
        v, h = jax.vmap(one)(jax.random.split(key, m), mouse, state.heading, ~state.caught, seen_cats,
                             self._lo[n:], self._hi[n:])
        return v, h, near.overflow

    def _physics(self, qpos: jax.Array, qvel: jax.Array, ctrl: jax.Array) -> tuple[jax.Array, jax.Array]:
        """``substeps`` x (MuJoCo's Euler step of the scene, then v0's wall clamp), in JAX.

        Cats: ``qacc = (gear ctrl - damping qvel) / mass``; mice: ``qacc = 0``; then
        ``qvel += dt qacc`` and ``qpos += dt qvel`` (MuJoCo integrates positions with the new
        velocity), as ``mjx.step`` does for this contact-free, constraint-free scene.
        """
        n = self.num_agents
        p, v = qpos.reshape(-1, 2), qvel.reshape(-1, 2)
        force = self._gear * ctrl.reshape(-1, 2)
        for _ in range(self.cfg.substeps):
            acc = (force - self._damping * v[:n]) / CAT_MASS
            v = jnp.concatenate([v[:n] + self._dt * acc, v[n:]])
            p = p + self._dt * v
            v = jnp.where(((p <= self._lo) & (v < 0)) | ((p >= self._hi) & (v > 0)), 0.0, v)
            p = jnp.clip(p, self._lo, self._hi)
        return p.reshape(-1), v.reshape(-1)

    def _swarm_reward(self, state: CatMouseState, n_caught_by: jax.Array) -> dict[str, jax.Array]:
        """v0's reward terms from per-cat catch counts ``[N]``; shaping from the nearest seen
        uncaught mouse found by the neighbour search."""
        c, n = self.cfg, self.num_agents
        terms = {"step_cost": jnp.full((n,), c.step_cost, jnp.float32),
                 "catch": c.catch_reward * n_caught_by.astype(jnp.float32)}
        if c.shaping_coef > 0:
            pos = state.qpos.reshape(-1, 2)
            near = self._near(pos[:n], pos[n:], c.obs_radius, 1, target_active=~state.caught)
            terms["shaping"] = -(c.shaping_coef * jnp.minimum(near.distance[:, 0], c.obs_radius))
        return terms

    def _swarm_timestep(self, state, terms, terminated, n_invalid, nonfinite, overflow) -> Timestep:
        """v0's timestep with the communication graph as a neighbour table (module docstring)."""
        n, c = self.num_agents, self.cfg
        truncated = (state.t >= c.max_steps) & ~terminated
        cat = state.qpos.reshape(-1, 2)[:n]
        comm = self._near(cat, cat, c.comm_radius, c.comm_k, exclude_self=True)
        obs = self._get_obs(state)
        info = {"comm_neighbours": comm.index, "components": components_from_neighbours(comm.index),
                "comm_overflow": jnp.sum(jnp.maximum(comm.count - c.comm_k, 0)).astype(jnp.int32)
                + comm.overflow,
                "caught": state.caught, "n_caught": jnp.sum(state.caught).astype(jnp.int32),
                "invalid_actions": n_invalid, "nonfinite": nonfinite,
                "neighbour_overflow": overflow + self._local_view(state)[1]}
        info.update(reward_terms_info(terms, n))
        return Timestep(obs, total_reward(terms, n), terminated, truncated, info)


#: The documented sizes (overrides of catmouse-swarm-v0; the arena follows from the density).
PRESETS = {"256+128": {"n_cats": 256, "n_mice": 128}, "1024+512": {"n_cats": 1024, "n_mice": 512}}
