"""catmouse-continuous-v1: v0's task with real MuJoCo contact physics and obstacles.

Everything collides through MuJoCo's collision and constraint pipeline (scene:
``contact_scene.py``): cats, mice, four wall planes and ``n_obstacles`` static spheres placed
per episode through mocap bodies. Mice are actuated: v0's scripted evasion (``mice.py``) gives
a desired velocity that bounded-force velocity servos track, so a pinned mouse stays pinned.
Nothing writes ``qpos``/``qvel`` after reset. The state keeps what MuJoCo carries between
steps here (``qpos``, ``qvel``, the solver warm start ``qacc_warmstart``) plus the obstacle
layout; a template ``mjx.Data`` is filled from them each step (``test_rebuild_is_exact``).
Rewards, catches, termination, truncation and the communication graph are v0's (inherited).
Units: metres, seconds, newtons. Task card: docs/tasks/catmouse-continuous-v1.md.
"""

from __future__ import annotations

import dataclasses
import importlib.util
import math
import os

import gymnasium
import jax
import jax.numpy as jnp
import numpy as np
from flax import struct

from swarm_bench._mjx import WARP_IMPORT_MESSAGE, mjx
from swarm_bench.core.config import param
from swarm_bench.core.locality import pairwise_distance
from swarm_bench.core.types import hold_after_end, sanitize_continuous, zero_after_end
from swarm_bench.envs.catmouse_continuous import mice
from swarm_bench.envs.catmouse_continuous.contact_scene import (
    ContactParams,
    body_z,
    build_contact_model,
    obstacle_dz,
)
from swarm_bench.envs.catmouse_continuous.env import CatMouseContinuous, CatMouseContinuousConfig

#: Candidate positions drawn per entity and placement round at reset (see ``_spawn``).
SPAWN_CANDIDATES = 8
#: Vectorised placement rounds at reset per group (obstacles, then bodies; each round every
#: unplaced entity proposes one of fresh draws, conflicts go to the lower index).
SPAWN_ROUNDS = 6
#: Further rounds with the physical clearance only (a mouse may then start near a cat).
SPAWN_RELAXED_ROUNDS = 2
#: Free space kept at spawn between any two entities beyond contact distance, m.
SPAWN_GAP = 0.02
#: The soundness bar as a fraction of the smaller body radius (docs/tasks/catmouse-continuous-v1.md).
TUNNEL_BAR_FRACTION = 0.2


@dataclasses.dataclass(frozen=True)
class CatMouseContactConfig(CatMouseContinuousConfig):
    """v0's parameters (same meaning) plus contact physics and obstacles (SI units)."""

    substeps: int = param(6, lo=1, hi=100, doc="physics steps (mjx.step) per control step; see the "
                          "tunnelling rule in check()")
    allow_tunnelling: bool = param(False, doc="skip the tunnelling rule (only to measure unsound settings)")
    n_obstacles: int = param(3, lo=0, hi=64, doc="static obstacles placed per episode")
    obstacle_min_radius: float = param(0.15, lo=0.01, hi=100.0, doc="smallest obstacle footprint radius, m")
    obstacle_max_radius: float = param(0.3, lo=0.01, hi=100.0, doc="largest obstacle footprint radius, m")
    obstacle_features: int = param(3, lo=0, hi=64, doc="K nearest seen obstacles in each cat's observation")
    mouse_mass: float = param(0.5, lo=1e-3, hi=100.0, doc="mouse mass, kg")
    mouse_response_time: float = param(0.1, lo=1e-3, hi=100.0, doc="mouse servo mass / kv, s")
    mouse_max_force: float = param(2.5, lo=0.0, hi=1e4, doc="force bound of each mouse servo axis, N")
    contact_margin: float = param(0.01, lo=0.0, hi=1.0, doc="contacts act from this gap on, m")
    contact_timeconst: float = param(0.02, lo=1e-4, hi=1.0, doc="solref time constant of contacts, s")
    contact_dampratio: float = param(1.0, lo=0.05, hi=10.0,
                                     doc="solref damping ratio of contacts (< 1: stiffer)")
    contact_dmin: float = param(0.9, lo=0.0001, hi=0.9999, doc="solimp dmin: contact impedance at zero depth")
    contact_dmax: float = param(0.95, lo=0.0001, hi=0.9999,
                                doc="solimp dmax: contact impedance from width on")
    contact_width: float = param(0.001, lo=0.0, hi=1.0, doc="solimp width: depth over which dmin -> dmax, m")
    contact_refsafe: bool = param(True, doc="clamp contact time constants to >= 2 physics steps")
    solver: str = param("Newton", choices=("Newton", "CG"), doc="MuJoCo constraint solver")
    iterations: int = param(1, lo=1, hi=100, doc="solver iterations per physics step")
    ls_iterations: int = param(4, lo=1, hi=100, doc="line-search iterations per solver iteration")
    impl: str = param("auto", choices=("auto", "jax", "warp"), doc="MJX implementation; auto: by size")
    warp_max_envs: int = param(32768, lo=1, hi=1 << 22, doc="most parallel envs (sizes Warp contact buffers)")

    def check(self) -> None:
        """v0's rules plus catch radius, obstacle and crowding rules; ValueError names the keys."""
        super().check()
        if self.catch_radius <= self.cat_radius + self.mouse_radius:
            raise ValueError(
                f"catch_radius={self.catch_radius} must exceed cat_radius + mouse_radius = "
                f"{self.cat_radius + self.mouse_radius}: bodies do not overlap, so no smaller one catches")
        if self.obstacle_min_radius > self.obstacle_max_radius:
            raise ValueError("obstacle_min_radius must be <= obstacle_max_radius")
        if self.contact_dmin > self.contact_dmax:
            raise ValueError("contact_dmin must be <= contact_dmax (solimp impedance grows with depth)")
        dt = self.control_dt / self.substeps
        # Tunnelling: a contact acts only once two surfaces are within the contact margin, so a
        # body at speed v moves v * dt before its wall (or obstacle) contact can push back; the
        # penetration that step is v * dt - margin (measured: MuJoCo's C engine, 1 mm agreement).
        # The fastest body (a mouse at flee speed, a cat at top speed) must stay within the
        # soundness bar: v * dt <= margin + 20% of the smaller radius.
        v = max(self.cat_max_speed, self.mouse_speed, self.mouse_wander_speed)
        bar = TUNNEL_BAR_FRACTION * min(self.cat_radius, self.mouse_radius)
        if not self.allow_tunnelling and v * dt > self.contact_margin + bar + 1e-9:
            need = math.ceil(v * self.control_dt / (self.contact_margin + bar) - 1e-9)
            raise ValueError(
                f"control_dt/substeps={dt:.4g} s lets the fastest body ({v} m/s) move {v * dt:.4f} m per "
                f"physics step, past contact_margin + {TUNNEL_BAR_FRACTION:g} x the smaller radius = "
                f"{self.contact_margin + bar:.4f} m before its contact acts (it would sink through walls); "
                f"raise substeps to >= {need} (or pass allow_tunnelling=True to measure unsound settings)")
        if dt > self.mouse_response_time:
            raise ValueError(f"control_dt/substeps={dt} s exceeds mouse_response_time="
                             f"{self.mouse_response_time} s: the mouse servo would overshoot; raise substeps")
        area = (self.n_cats * (self.cat_radius + 0.05) ** 2 + self.n_mice * (self.mouse_radius + 0.05) ** 2
                + self.n_obstacles * (self.obstacle_max_radius + 2 * self.cat_radius) ** 2) * math.pi
        if area > 0.5 * self.arena_size ** 2:
            raise ValueError(f"arena too crowded to spawn without overlaps: bodies and obstacles need "
                             f"{area:.1f} m^2 > half the arena ({0.5 * self.arena_size ** 2:.1f}); raise "
                             "arena_size or lower n_cats/n_mice/n_obstacles")


@struct.dataclass
class CatMouseContactState:
    """``qpos``/``qvel`` ``[2(N+M)]`` (v0's layout), ``qacc_warmstart`` ``[2(N+M)]`` (solver warm
    start), ``obstacles`` ``[K, 3]`` (x, y, footprint radius, m; radius 0 = absent), ``heading``
    ``[M]`` (rad), ``caught`` ``[M]`` bool, ``t`` control steps."""

    key: jax.Array
    t: jax.Array
    qpos: jax.Array
    qvel: jax.Array
    qacc_warmstart: jax.Array
    obstacles: jax.Array
    heading: jax.Array
    caught: jax.Array


#: MuJoCo Warp's ``OverflowType`` bits (mujoco_warp/_src/types.py) read from ``Data.overflow``:
#: the solver or its line search stopped at the iteration limit, or a contact / constraint buffer
#: overflowed (contacts dropped: NEFC, NJMAX_NNZ, BROADPHASE, NARROWPHASE).
WARP_ITERATIONS, WARP_LS_ITERATIONS = 1 << 9, 1 << 10
WARP_BUFFER_OVERFLOW = (1 << 0) | (1 << 1) | (1 << 2) | (1 << 3)
#: Set to 1 to let Warp's kernels print their overflow warnings again ("solver iterations limit
#: reached ...": thousands of lines a run, issue 32). Off by default; the same events are counted
#: in ``info`` either way (:meth:`CatMouseContact.physics_info`).
WARP_WARNINGS_ENV = "SWARM_BENCH_WARP_WARNINGS"
#: The ``info`` counters of the physics, int32 per env step (0/1; always 0 under MJX-JAX,
#: which reports none of them).
PHYSICS_INFO = ("solver_iter_limit", "solver_ls_limit", "contact_overflow")


#: Live copies of one world's ``mjx.Data`` assumed during a step, and of the spawn's
#: ``[E, C, E]`` distance array during a reset (:meth:`CatMouseContact.memory_per_env`).
DATA_LIVE, RESET_LIVE = 4, 3


#: ``impl="auto"`` picks Warp from this many bodies (cats + mice) on: measured full v1 steps on
#: an H100 (docs/performance.md, 2026-12-16): 3 + 2 JAX 3.3M vs Warp 1.6M env-steps/s, 16 + 8
#: JAX 0.16M vs Warp 0.27M.
WARP_FROM_BODIES = 16


def resolve_impl(impl: str, n_bodies: int = WARP_FROM_BODIES) -> str:
    """The MJX implementation to use for a scene of ``n_bodies`` cats + mice: ``"auto"`` ->
    ``"warp"`` on a CUDA default device with ``warp`` importable and ``n_bodies >=``
    :data:`WARP_FROM_BODIES`, else ``"jax"``. ``"warp"`` without CUDA and warp raises ValueError."""
    gpu = jax.default_backend() == "gpu"
    has_warp = importlib.util.find_spec("warp") is not None
    if impl == "auto":
        return "warp" if gpu and has_warp and n_bodies >= WARP_FROM_BODIES else "jax"
    if impl == "warp" and not (gpu and has_warp):
        why = "warp-lang is not installed" if not has_warp else f"JAX's backend is {jax.default_backend()!r}"
        raise ValueError(f"impl='warp' needs an NVIDIA GPU and warp-lang, but {why} "
                         f"({WARP_IMPORT_MESSAGE or 'no import message'}); install swarm-bench[warp] "
                         "on a CUDA machine or pass impl=jax")
    return impl


def warp_contacts_per_env(n_cats: int, n_mice: int, n_obstacles: int) -> int:
    """Contacts one env can hold at once, the bound Warp's buffers are sized by.

    A contact graph of discs in the plane has at most 3 contacts per disc: the ``n_cats + n_mice``
    bodies, ``n_obstacles`` obstacles and 4 walls, plus 8 of slack. Condim 1 gives one
    constraint row per contact, so the same number is the rows per env (``njmax``)."""
    return 3 * (n_cats + n_mice + n_obstacles + 4) + 8


def warp_data(mj_model, per_env: int, n_envs: int):
    """A template ``mjx.Data`` for Warp with room for ``per_env`` contacts (and rows) per env.

    Warp sizes its contact buffer for all envs at once (``naconmax = per_env * n_envs``);
    running more than ``n_envs`` envs overflows it."""
    return mjx.make_data(mj_model, impl="warp", naconmax=per_env * n_envs, njmax=per_env)


def warp_quiet(mjx_model):
    """``mjx_model`` (impl Warp) with its kernels' overflow printing off (``warn_overflow = 0``).

    MuJoCo Warp prints a line from the GPU (``wp.printf``) for every world whose solver stops at
    its iteration limit, every substep: thousands of lines a run at v1's 1 solver iteration, and
    device printf is not free. The events stay counted in ``Data.overflow``, which
    :meth:`CatMouseContact.physics_info` reads; the physics is the same either way."""
    opt = mjx_model.opt
    return mjx_model.replace(opt=opt.replace(_impl=opt._impl.replace(warn_overflow=0)))


class CatMouseContact(CatMouseContinuous):
    """v0's cats and mice with MuJoCo contacts, actuated mice and static obstacles."""

    @staticmethod
    def default_config() -> CatMouseContactConfig:
        """The default (frozen) config; override through ``swarm_bench.make``."""
        return CatMouseContactConfig()

    def __init__(self, cfg: CatMouseContactConfig | None = None):
        cfg = cfg or self.default_config()
        # v0's constructor sets everything v1 shares (sizes, radii, speeds, action space, scene
        # parameters); it also builds v0's contact-free model, which v1 replaces below.
        super().__init__(cfg)
        c, n, m, k = cfg, cfg.n_cats, cfg.n_mice, cfg.n_obstacles
        self.n_obstacles = k
        self.contact_params = ContactParams(
            n_obstacles=k, obstacle_max_radius=c.obstacle_max_radius, mouse_mass=c.mouse_mass,
            mouse_response_time=c.mouse_response_time, mouse_max_force=c.mouse_max_force,
            mouse_max_speed=max(c.mouse_speed, c.mouse_wander_speed), margin=c.contact_margin,
            solref=(c.contact_timeconst, c.contact_dampratio),
            solimp=(c.contact_dmin, c.contact_dmax, c.contact_width, 0.5, 2.0),
            iterations=c.iterations, ls_iterations=c.ls_iterations, solver=c.solver,
            refsafe=c.contact_refsafe)
        self.mj_model = build_contact_model(self.scene_params, self.contact_params)
        self.ids = None                     # v0's joint map does not apply (mice have actuators)
        self.impl = resolve_impl(c.impl, n + m)
        self.mjx_model = mjx.put_model(self.mj_model, impl=self.impl)
        if self.impl == "warp" and os.environ.get(WARP_WARNINGS_ENV, "0") != "1":
            self.mjx_model = warp_quiet(self.mjx_model)
        # Warp sizes its contact buffers for all envs at once: the per-env bound times the most
        # envs expected. Warp wants an MjModel.
        self._data0 = (warp_data(self.mj_model, warp_contacts_per_env(n, m, k), c.warp_max_envs)
                       if self.impl == "warp" else mjx.make_data(self.mjx_model, impl=self.impl))
        #: Substeps as straight-line code instead of a ``fori_loop``: under Warp each mjx.step is
        #: one FFI call, and a device loop around it costs a loop-condition round trip per
        #: substep; under MJX-JAX a step is a large graph, so unrolling multiplies compile time.
        #: Same result either way (bench_v1 measures both).
        self.unroll_substeps = self.impl == "warp"
        self.radius = np.r_[np.full(n, c.cat_radius), np.full(m, c.mouse_radius)].astype(np.float32)
        self._z = body_z(self.scene_params)
        # Band of mouse centres for the evasion's wall logic: contact rests bodies ~margin off a wall.
        band = c.mouse_radius + c.contact_margin + 0.01
        self._lo, self._hi = np.float32(band), np.float32(c.arena_size - band)
        self.obs_dim += 4 * c.obstacle_features
        # Unbounded: contacts can push a body faster than its own top speed, so v0's velocity
        # bounds do not hold here.
        self.observation_space = gymnasium.spaces.Box(-np.inf, np.inf, (self.obs_dim,), np.float32)
        self.global_state_size += 3 * k
        self.global_state_space = gymnasium.spaces.Box(-np.inf, np.inf, (self.global_state_size,), np.float32)

    # ------------------------------------------------------------------ API
    def reset(self, key: jax.Array) -> tuple[CatMouseContactState, object]:
        """Obstacles (footprint radii uniform in [min, max]), then cats, then mice, at rest, each
        placed clear of everything placed before it (mice also 2 catch radii from every cat)."""
        m, k, c = self.n_mice, self.n_obstacles, self.cfg
        key, k_rho, k_pos, k_h = jax.random.split(key, 4)
        rho = jax.random.uniform(k_rho, (k,), minval=c.obstacle_min_radius, maxval=c.obstacle_max_radius)
        pos, _ = _spawn(k_pos, self._clearance(rho), self._bounds(rho), c.arena_size,
                        SPAWN_CANDIDATES, SPAWN_ROUNDS, self._clearance(rho, False), SPAWN_RELAXED_ROUNDS,
                        groups=(k,))
        qpos = pos[k:].reshape(-1)
        state = CatMouseContactState(
            key, jnp.int32(0), qpos, jnp.zeros_like(qpos), jnp.zeros_like(qpos),
            jnp.concatenate([pos[:k], rho[:, None]], axis=1),
            jax.random.uniform(k_h, (m,), maxval=2 * math.pi), jnp.zeros((m,), bool))
        ts = self._timestep(state, self.zero_reward_terms(), jnp.bool_(False), jnp.int32(0), jnp.int32(0))
        ts.info.update(dict.fromkeys(PHYSICS_INFO, jnp.int32(0)))
        return state, ts

    def step(self, state: CatMouseContactState, actions: jax.Array):
        """One control step with ``actions`` ``[n_cats, 2]`` (force) or ``[n_cats, 1]`` (heading)."""
        a, n_invalid = sanitize_continuous(self.check_actions(actions), float(self.action_space.low[0]),
                                           float(self.action_space.high[0]))
        n, c = self.num_agents, self.cfg
        key, k_mice = jax.random.split(state.key)
        pos = state.qpos.reshape(-1, 2)
        mvel, heading, _ = mice.mouse_velocities(
            k_mice, pos[n:], state.heading, ~state.caught, pos[:n], self._lo, self._hi,
            sense_radius=c.mouse_sense_radius, flee_speed=c.mouse_speed, wander_speed=c.mouse_wander_speed,
            flee_noise=c.mouse_flee_noise, wander_noise=c.mouse_wander_noise)
        ctrl = jnp.concatenate([self._force(a), mvel.reshape(-1)])
        qpos, qvel, warm, phys = self._physics(state, ctrl)
        finite = jnp.isfinite(qpos) & jnp.isfinite(qvel)
        ok = jnp.all(finite)
        # Non-finite physics: the step is not committed, the episode ends, and its terminal state
        # is the previous positions (non-finite ones zeroed) at rest, so observations stay finite.
        prev = jnp.nan_to_num(state.qpos, nan=0.0, posinf=0.0, neginf=0.0)
        qpos, qvel = jnp.where(ok, qpos, prev), jnp.where(ok, qvel, 0.0)
        warm = jnp.where(ok, warm, 0.0)
        cat_pos, mouse_pos = qpos.reshape(-1, 2)[:n], qpos.reshape(-1, 2)[n:]
        close = (pairwise_distance(cat_pos, mouse_pos, "euclidean") <= c.catch_radius) & ~state.caught[None]
        caught = state.caught | jnp.any(close, axis=0)
        new = state.replace(key=key, t=state.t + 1, qpos=qpos, qvel=qvel, qacc_warmstart=warm,
                            heading=heading, caught=caught)
        ended = self.episode_ended(state)  # v0's rule: a step from an ended episode holds it
        new = hold_after_end(ended, state, new)
        terminated = jnp.all(new.caught) | (~ok & ~ended)
        ts = self._timestep(new, zero_after_end(ended, self._get_reward(new, close)), terminated,
                            n_invalid, jnp.sum(~finite).astype(jnp.int32))
        ts.info.update(phys)
        return new, ts

    def global_state(self, state: CatMouseContactState) -> jax.Array:
        """v0's global state, then the obstacles (x / L, y / L, radius / L) ``[3K]``."""
        obst = (state.obstacles / self.cfg.arena_size).reshape(-1)
        return jnp.concatenate([super().global_state(state), obst]).astype(jnp.float32)

    def penetration(self, state: CatMouseContactState) -> dict[str, jax.Array]:
        """Geometric soundness of ``state`` (metres), from positions alone (any impl).

        Returns ``body [N+M]`` (deepest overlap with another body), ``wall [N+M]`` (depth past a
        wall plane), ``obstacle [N+M]`` (3-D sphere overlap), each clipped at 0, and
        ``inside [N+M]`` bool (centre inside an obstacle footprint or outside the arena).
        """
        c = self.cfg
        p = state.qpos.reshape(-1, 2)
        r = jnp.asarray(self.radius)
        gap = pairwise_distance(p, p, "euclidean") - (r[:, None] + r[None, :])
        gap = jnp.where(jnp.eye(p.shape[0], dtype=bool), jnp.inf, gap)
        wall = jnp.max(jnp.concatenate([r[:, None] - p, p + r[:, None] - c.arena_size], 1), axis=1)
        xy, rho = state.obstacles[:, :2], state.obstacles[:, 2]
        h = pairwise_distance(p, xy, "euclidean")                                     # [B, K]
        dz = obstacle_dz(rho, c.obstacle_max_radius)
        obst = (r[:, None] + c.obstacle_max_radius) - jnp.sqrt(h * h + dz * dz)
        inside = jnp.any(h < rho[None], axis=1) | jnp.any((p < 0) | (p > c.arena_size), axis=1)
        relu = lambda x: jnp.maximum(x, 0.0)  # noqa: E731
        return {"body": relu(-jnp.min(gap, axis=1)), "wall": relu(wall),
                "obstacle": relu(jnp.max(obst, axis=1, initial=-jnp.inf)), "inside": inside}

    def memory_per_env(self) -> dict[str, int]:
        """Estimated device bytes that one env of a batched auto-reset rollout needs, by part
        (docs/performance.md, "Memory per world"; :data:`DATA_LIVE` and :data:`RESET_LIVE` are
        the assumed live copies, checked against XLA by ``bench_v1 --parts memory``):

        - ``data``: one world's ``mjx.Data``, from the template's arrays (Warp's contact
          buffer counted at its per-env share, ``naconmax / warp_max_envs`` contacts);
        - ``physics``: ``DATA_LIVE`` such copies live during a step (the input rebuilt from the
          template and the solver's outputs);
        - ``reset``: the spawn's working set, ``RESET_LIVE`` x one placement round's
          ``[E, C, E]`` float32 distances (E = obstacles + cats + mice, C candidates) plus
          the candidates ``[P, E, C, 2]`` of all P rounds;
        - ``obs``: ``[N, obs_dim]`` float32 three times (step, reset, AutoReset's final_obs);
        - ``total``: their sum (``data`` is inside ``physics``).
        """
        c = self.cfg
        n_ent = self.n_obstacles + self.num_agents + self.n_mice
        share = 1.0 / c.warp_max_envs if self.impl == "warp" else 1.0
        naconmax = warp_contacts_per_env(c.n_cats, c.n_mice, self.n_obstacles) * c.warp_max_envs
        data = 0.0
        for leaf in jax.tree.leaves(self._data0):
            nbytes = int(np.prod(np.shape(leaf))) * np.dtype(leaf.dtype).itemsize
            contact_buffer = self.impl == "warp" and np.ndim(leaf) > 0 and np.shape(leaf)[0] == naconmax
            data += nbytes * (share if contact_buffer else 1.0)
        rounds = SPAWN_ROUNDS * (2 if self.n_obstacles else 1) + SPAWN_RELAXED_ROUNDS
        reset = 4 * (RESET_LIVE * n_ent * SPAWN_CANDIDATES * n_ent + rounds * n_ent * SPAWN_CANDIDATES * 2)
        obs = 3 * 4 * self.num_agents * self.obs_dim
        out = {"data": int(data), "physics": int(DATA_LIVE * data), "reset": int(reset), "obs": int(obs)}
        out["total"] = out["physics"] + out["reset"] + out["obs"]
        return out

    # ------------------------------------------------------------------ internals
    def _physics(self, state: CatMouseContactState, ctrl: jax.Array):
        """``substeps`` x ``mjx.step`` from the state's qpos/qvel/warm start and obstacles, with
        ``ctrl`` (cats' motors, then the mice's servo targets) fixed for the whole control step.

        Returns ``(qpos, qvel, qacc_warmstart, info)``; ``info``: :meth:`physics_info`."""
        d = self._physics_data(state, ctrl)
        return d.qpos, d.qvel, d.qacc_warmstart, self.physics_info(d)

    def _physics_data(self, state: CatMouseContactState, ctrl: jax.Array):
        """The ``mjx.Data`` after the control step's substeps (see :meth:`_physics`). Nothing but
        ``mjx.step`` runs between the substeps: the mice's and cats' controls are computed once
        per control step, before the first."""
        d = self._data0.replace(qpos=state.qpos, qvel=state.qvel, qacc_warmstart=state.qacc_warmstart,
                                mocap_pos=self.mocap_pos(state), ctrl=ctrl)
        if self.unroll_substeps:
            for _ in range(self.cfg.substeps):
                d = mjx.step(self.mjx_model, d)
        else:
            d = jax.lax.fori_loop(0, self.cfg.substeps, lambda _, d: mjx.step(self.mjx_model, d), d)
        return d

    def physics_info(self, d) -> dict[str, jax.Array]:
        """:data:`PHYSICS_INFO` of the ``mjx.Data`` ``d`` after a control step, int32 0/1 each:
        in some substep the constraint solver (``solver_iter_limit``) or its line search
        (``solver_ls_limit``) stopped at its iteration limit, or a contact or constraint buffer
        overflowed so contacts were dropped (``contact_overflow``). Read from Warp's sticky
        per-world overflow bits (the template starts every control step at 0); MJX-JAX reports
        none of these, so they are 0 there."""
        if self.impl != "warp":
            return dict.fromkeys(PHYSICS_INFO, jnp.int32(0))
        bits = d._impl.overflow.reshape(())
        flag = lambda mask: ((bits & mask) != 0).astype(jnp.int32)  # noqa: E731
        return {"solver_iter_limit": flag(WARP_ITERATIONS), "solver_ls_limit": flag(WARP_LS_ITERATIONS),
                "contact_overflow": flag(WARP_BUFFER_OVERFLOW)}

    def mocap_pos(self, state: CatMouseContactState) -> jax.Array:
        """``[K, 3]`` obstacle sphere centres, m: raised by ``dz`` so the footprint is the radius."""
        z = self._z + obstacle_dz(state.obstacles[:, 2], self.cfg.obstacle_max_radius)
        return jnp.concatenate([state.obstacles[:, :2], z[:, None]], axis=1)

    def _get_obs(self, state: CatMouseContactState) -> jax.Array:
        """v0's observation, then the K nearest obstacles whose footprint reaches within
        obs_radius: (rel x, rel y, radius) / obs_radius and a seen flag; zeros when not seen."""
        base = super()._get_obs(state)
        kf, c = self.cfg.obstacle_features, self.cfg
        if kf == 0:
            return base
        cat = state.qpos.reshape(-1, 2)[: self.num_agents]
        xy, rho = state.obstacles[:, :2], state.obstacles[:, 2]
        pad = max(kf - self.n_obstacles, 0)            # fewer obstacles than features: pad unseen
        xy = jnp.concatenate([xy, jnp.zeros((pad, 2))])
        rho = jnp.concatenate([rho, jnp.zeros((pad,))])
        edge = pairwise_distance(cat, xy, "euclidean") - rho[None]                      # [N, K']
        seen = (edge <= c.obs_radius) & (rho[None] > 0) & (c.obs_radius >= 0)
        _, idx = jax.lax.top_k(jnp.where(seen, -edge, -jnp.inf), kf)                     # nearest first
        seen_k = jnp.take_along_axis(seen, idx, axis=1)
        inv_r = 1.0 / max(c.obs_radius, 1e-6)
        rel = (xy[idx] - cat[:, None]) * inv_r
        feat = jnp.concatenate([rel, rho[idx][..., None] * inv_r, jnp.ones_like(rel[..., :1])], -1)
        feat = feat * seen_k[..., None]
        return jnp.concatenate([base, feat.reshape(self.num_agents, -1)], -1).astype(jnp.float32)

    def _clearance(self, rho: jax.Array, catch_rule: bool = True) -> jax.Array:
        """``[E, E]`` least centre distance at spawn (obstacles, cats, mice), m; ``catch_rule``
        keeps mice 2 catch radii from cats (False: the physical clearance alone)."""
        c, n = self.cfg, self.num_agents
        r = jnp.asarray(self.radius)
        big = c.obstacle_max_radius
        # Body-obstacle contact distance in the plane: the sphere of radius R sits dz off it.
        bo = jnp.sqrt((r[:, None] + big) ** 2 - obstacle_dz(rho, big)[None] ** 2)        # [B, K]
        bb = r[:, None] + r[None, :]
        far = 2 * c.catch_radius if catch_rule else 0.0
        cm = jnp.zeros_like(bb).at[:n, n:].set(far).at[n:, :n].set(far)
        bb = jnp.maximum(bb + c.contact_margin + SPAWN_GAP, cm)
        oo = rho[:, None] + rho[None, :] + 2 * (c.cat_radius + c.contact_margin + SPAWN_GAP)  # cats pass
        bo = bo + c.contact_margin + SPAWN_GAP
        return jnp.block([[oo, bo.T], [bo, bb]])

    def _bounds(self, rho: jax.Array) -> jax.Array:
        """``[E]`` least distance of each entity centre from the walls at spawn, m."""
        c = self.cfg
        wall_o = rho + 2 * (c.cat_radius + c.contact_margin + SPAWN_GAP)   # a cat fits past it
        return jnp.concatenate([wall_o, jnp.asarray(self.radius) + c.contact_margin + SPAWN_GAP])


def _spawn(key: jax.Array, clearance: jax.Array, bound: jax.Array, arena: float, candidates: int,
           rounds: int, relaxed: jax.Array | None = None, relaxed_rounds: int = 0,
           groups: tuple[int, ...] = ()) -> tuple[jax.Array, jax.Array]:
    """Non-overlapping spawn positions of ``E`` entities in a fixed number of vectorised rounds.

    Entities are placed group by group (``groups``: the indices where a new group starts, e.g.
    obstacles, then bodies), each group in ``rounds`` rounds. Every round, each unplaced entity
    of the group draws ``candidates`` fresh uniform points in ``[bound, arena - bound]``
    (``bound [E]``, m) and proposes the first one that keeps ``clearance`` ``[E, E]`` (m) from
    every entity already placed; a proposal is accepted unless it lies within clearance of a
    proposal by a lower-index entity in the same round. So accepted entities are clear of each
    other and the lowest-index unplaced entity with a clear draw always gets in. Rounds are
    unrolled, each a few batched ops on ``[E_group, candidates, E]`` (no scan over entities).
    Fresh draws per round matter more than conflicts: crowded arenas run out of clear draws
    long before they run out of rounds. Then ``relaxed_rounds`` more rounds place what is left
    of the last group with the ``relaxed`` clearance (the physical one: no overlap, without the
    rule keeping mice 2 catch radii from cats). An entity still unplaced after all rounds takes,
    of all its draws, the one with the largest worst-case slack against the placed ones (never
    needed in the tests' crowded arenas; see the task card).

    Returns ``(centres [E, 2] m, placed [E] bool)``; ``placed`` is False for fallback entities.
    """
    e = bound.shape[0]
    if relaxed is None or relaxed_rounds == 0:
        relaxed, relaxed_rounds = clearance, 0
    starts = sorted({0, *(g for g in groups if 0 < g < e)})
    spans = list(zip(starts, [*starts[1:], e], strict=True))
    plan = [(a, b, False) for a, b in spans for _ in range(rounds)]
    plan += [(spans[-1][0], e, True)] * relaxed_rounds
    u = jax.random.uniform(key, (len(plan), e, candidates, 2))
    cand = bound[None, :, None, None] + u * (arena - 2 * bound)[None, :, None, None]   # [P, E, C, 2]
    full2, relaxed2 = clearance * clearance, relaxed * relaxed                          # squared: no sqrt
    idx = jnp.arange(e)

    def slack2(c, pos, placed, clear2):
        """``[G, C]`` least (squared distance - ``clear2 [G, E]``) of draws ``c [G, C, 2]`` to
        the placed entities (+inf when none is placed)."""
        d2 = jnp.sum((c[:, :, None, :] - pos[None, None]) ** 2, -1)                  # [G, C, E]
        return jnp.min(jnp.where(placed[None, None, :], d2 - clear2[:, None, :], jnp.inf), axis=2)

    pos, placed = jnp.zeros((e, 2)), jnp.zeros((e,), bool)
    for r, (a, b, relax) in enumerate(plan):     # unrolled: a few fused ops per round, no device loop
        clear2 = (relaxed2 if relax else full2)[a:b]                                   # [G, E]
        if r == 0:   # nothing placed yet: every entity proposes its first draw (and XLA does
            prop, proposing = cand[0, a:b, 0], jnp.ones((b - a,), bool)  # not fold an all-true test)
        else:
            ok = slack2(cand[r, a:b], pos, placed, clear2) >= 0                       # [G, C]
            prop = cand[r, jnp.arange(a, b), jnp.argmax(ok, axis=1)]                  # first clear draw
            proposing = ~placed[a:b] & jnp.any(ok, axis=1)
        dp2 = jnp.sum((prop[:, None] - prop[None]) ** 2, -1)                           # [G, G]
        lower = jnp.arange(b - a)[None, :] < jnp.arange(b - a)[:, None]
        accept = proposing & ~jnp.any(lower & proposing[None, :] & (dp2 < clear2[:, a:b]), axis=1)
        pos = pos.at[a:b].set(jnp.where(accept[:, None], prop, pos[a:b]))
        placed = placed.at[a:b].set(placed[a:b] | accept)
    # Fallback: of all an entity's draws, the one with the largest slack (the first of equal
    # ones, rounds in order). A scan over the rounds keeps one round's [E, C, E] distances
    # live instead of all rounds' [E, P*C, E] at once: that array was 4.4 MB per world at
    # 64 + 32 and 17 MB at 128 + 64, most of a batched reset's memory (the out-of-memory of
    # issue 32). Strictly-greater updates keep the first maximum, so the pick is the
    # argmax over all draws in round-major order, as before (same bits, tested).
    def fallback(carry, c):
        best_s, best_p = carry
        s = slack2(c, pos, placed, relaxed2)                                             # [E, C]
        j = jnp.argmax(s, axis=1)
        s_j, p_j = s[idx, j], c[idx, j]
        better = s_j > best_s
        return (jnp.where(better, s_j, best_s), jnp.where(better[:, None], p_j, best_p)), None

    init = (jnp.full((e,), -jnp.inf, cand.dtype), cand[0, :, 0])
    (_, best), _ = jax.lax.scan(fallback, init, cand)
    return jnp.where(placed[:, None], pos, best), placed
