"""GPU measurements of catmouse-continuous-v1 (issue 18): speed vs MPE and v0, a per-stage
profile, soundness per size, what each physics setting costs and buys, JAX vs Warp agreement,
in one process, every part checking ``--budget-s`` before each item it starts.

    XLA_PYTHON_CLIENT_PREALLOCATE=false python -m swarm_bench.benchmarks.bench_v1 \
        --parts speed,stages,sound,settings --budget-s 420 --out $OUT/v1.json

CPU smoke run (tiny batches, MJX-JAX measured as "warp"): ``--impl jax --batch-div 2048
--sizes 3+2 --sound-batch 2 --sound-steps 5 --steps 2 --reps 1``.

Throughput protocol (as ``bench_vs_mpe``): one jitted ``lax.scan`` of ``--steps`` steps over a
batch, uniform random actions drawn inside, every observation, reward and the communication
components summed into the carry (so XLA cannot drop them); compile excluded; env-steps/s =
batch * steps / best of ``--reps`` timed calls. Ours runs as ``Batched(AutoReset(env), B)``.
MPE is JaxMARL's ``simple_tag`` with continuous actions and its default 2 obstacles; its own
body overlap (its collisions are soft penalty forces) is measured in the same run.
Every number is printed as one JSON line as soon as it exists (a cut-off run keeps what it had).
"""

from __future__ import annotations

import argparse
import datetime
import json
import sys
import time

import jax
import jax.numpy as jnp

import swarm_bench
from swarm_bench.benchmarks.bench_vs_mpe import _import_simple_tag, _timeit, stage_rate
from swarm_bench.core.locality import locality_info
from swarm_bench.core.wrappers import AutoReset, Batched
from swarm_bench.envs.catmouse_continuous import mice
from swarm_bench.envs.catmouse_continuous.contact import (
    PHYSICS_INFO,
    warp_contacts_per_env,
    warp_data,
    warp_quiet,
)
from swarm_bench.envs.catmouse_continuous.soundness import measure

#: (cats, mice) -> (arena side used for v1, batches tried). 64 + 32 needs a 6 m arena to pass
#: v1's crowding rule with 3 obstacles; smaller scenes use the task's 4 m.
SIZES = {(3, 2): (4.0, (16384, 65536)), (16, 8): (4.0, (8192, 32768)),
         (32, 16): (4.0, (4096, 16384)), (64, 32): (6.0, (2048, 8192)), (128, 64): (8.0, (1024, 4096))}
_RESULTS: list[dict] = []
#: The implementation measured as "warp" (``--impl jax`` smoke-tests this script on a CPU).
WARP = "warp"
#: Every batch is divided by this (``--batch-div``; > 1 only for CPU smoke tests).
DIV = 1
_T0 = time.time()


def emit(**row) -> None:
    """Print ``row`` as a JSON line and keep it for ``--out``."""
    row["t_s"] = round(time.time() - _T0, 1)
    _RESULTS.append(row)
    print(json.dumps(row), flush=True)


def v1(n: int, m: int, impl: str, batch: int, **kw):
    """A v1 env for ``batch`` parallel copies (Warp's contact buffers sized for it)."""
    arena = SIZES.get((n, m), (4.0, ()))[0]
    return swarm_bench.make("catmouse-continuous-v1", n_cats=n, n_mice=m, arena_size=arena, impl=impl,
                            warp_max_envs=batch, **kw)


def _roll(env, batch: int, steps: int, autoreset: bool = True, compact: bool = True):
    """``(jitted roll(state, key), state)``: ``steps`` batched steps under uniform random actions,
    every observation, reward and the components summed, and v1's physics counters
    (``contact.PHYSICS_INFO``, where the env reports them) summed over envs and steps."""
    if autoreset:
        benv = Batched(AutoReset(env), batch, compact=compact)
        state, _ = jax.jit(benv.reset)(jax.random.key(0))
        step = benv.step
    else:
        state, _ = jax.jit(jax.vmap(env.reset))(jax.random.split(jax.random.key(0), batch))
        step = jax.vmap(env.step)
    lo, hi = float(env.action_space.low[0]), float(env.action_space.high[0])
    shape = (batch, *env.action_shape)

    names = [k for k in PHYSICS_INFO if k in jax.eval_shape(step, state, jnp.zeros(shape))[1].info]

    @jax.jit
    def roll(state, key):
        def body(carry, k):
            s, acc, counts = carry
            s, ts = step(s, jax.random.uniform(k, shape, minval=lo, maxval=hi))
            counts = counts + jnp.stack([jnp.sum(ts.info[k]) for k in names]) if names else counts
            return (s, acc + jnp.sum(ts.obs) + jnp.sum(ts.reward) + jnp.sum(ts.info["components"]),
                    counts), None
        init = (state, jnp.float32(0), jnp.zeros((len(names),), jnp.int32))
        return jax.lax.scan(body, init, jax.random.split(key, steps))[0]

    roll.names = names
    return roll, state


def env_rate(env, batch: int, steps: int, reps: int, autoreset: bool = True, compact: bool = True,
             counters: dict | None = None) -> float:
    """Env-steps/s of ``Batched(AutoReset(env), batch)`` under random actions (outputs consumed);
    ``compact=False``: ``vmap(AutoReset(env).step)`` (a full reset evaluated every step);
    ``autoreset=False``: the bare ``vmap(env.step)``. A ``counters`` dict gets, per physics
    counter the env reports (v1: solver / line-search iteration limit, contact overflow), the
    share of env-steps in which it happened (one more roll after the timing)."""
    roll, state = _roll(env, batch, steps, autoreset, compact)
    rate = batch * steps / _timeit(roll, (state, jax.random.key(1)), reps)
    if counters is not None and roll.names:
        counts = roll(state, jax.random.key(2))[2]
        counters.update({f"share_{k}": int(v) / (batch * steps)
                         for k, v in zip(roll.names, counts.tolist(), strict=True)})
    return rate


def mpe_rate(n: int, m: int, batch: int, steps: int, reps: int) -> tuple[float, dict]:
    """Env-steps/s of MPE simple_tag (2 obstacles) and its overlap statistics over that rollout."""
    env = _import_simple_tag()(num_good_agents=m, num_adversaries=n, action_type="Continuous")
    _, state = jax.jit(jax.vmap(env.reset))(jax.random.split(jax.random.key(0), batch))
    agents, na = env.agents, n + m
    rad = env.rad

    def overlap(p):                               # [E, 2] -> per agent deepest overlap, m
        d = jnp.linalg.norm(p[:na, None] - p[None], axis=-1) + jnp.eye(na, p.shape[0]) * 1e9
        return jnp.max(rad[:na, None] + rad[None] - d, axis=1)

    @jax.jit
    def roll(state, key):
        def body(carry, k):
            s, acc, worst, n_deep = carry
            ka, ks = jax.random.split(k)
            a = jax.random.uniform(ka, (na, batch, 5))
            obs, s, rew, dones, _ = jax.vmap(env.step)(jax.random.split(ks, batch), s,
                                                       {ag: a[i] for i, ag in enumerate(agents)})
            acc = acc + sum(jnp.sum(o) for o in obs.values()) + sum(jnp.sum(r) for r in rew.values())
            ov = jax.vmap(overlap)(s.p_pos)                                   # [B, na]
            frac = ov / jnp.minimum(rad[:na], 0.05)                           # of the smaller radius
            return (s, acc + jnp.sum(dones["__all__"]), jnp.maximum(worst, jnp.max(ov)),
                    n_deep + jnp.sum(frac > 0.2)), None
        return jax.lax.scan(body, (state, jnp.float32(0), jnp.float32(0), jnp.int32(0)),
                            jax.random.split(key, steps))[0]

    rate = batch * steps / _timeit(roll, (state, jax.random.key(1)), reps)
    _, _, worst, n_deep = roll(state, jax.random.key(2))
    return rate, {"mpe_max_overlap_m": float(worst),
                  "mpe_frac_agent_steps_overlap_gt_20pct": float(n_deep) / (batch * steps * na)}


def vmas_rate(n: int, m: int, batch: int, steps: int, reps: int, python: str,
              device: str) -> tuple[float, dict]:
    """Env-steps/s and overlap of VMAS simple_tag (``vmas_peer.py``, run by ``python`` as a
    subprocess: torch and JAX do not share a process) at the same size, batch and steps."""
    import os
    import subprocess

    script = os.path.join(os.path.dirname(os.path.abspath(__file__)), "vmas_peer.py")
    cmd = [python, script, "--cats", str(n), "--mice", str(m), "--batch", str(batch), "--steps", str(steps),
           "--reps", str(reps), "--device", device]
    out = subprocess.run(cmd, capture_output=True, text=True, timeout=600)
    lines = [ln for ln in out.stdout.splitlines() if ln.startswith("{")]
    if not lines:
        raise RuntimeError(f"vmas_peer printed no result (exit {out.returncode}): {out.stderr[-400:]}")
    row = json.loads(lines[-1])
    if "error" in row:
        raise RuntimeError(row["error"])
    return row.pop("rate"), {k: v for k, v in row.items() if k not in ("who", "cats", "mice", "batch")}


def part_agree(a) -> None:
    """JAX vs Warp: same resets and actions, 16 + 8, batch 64; per-step max |qpos| difference
    (at ``--agree-iterations`` solver iterations); and the lax.scan check (carried final state vs
    a Python loop; are stacked per-step outputs all zero?)."""
    n, m, b, steps = 16, 8, 64, 40
    kw = {"iterations": a.agree_iterations}
    ej, ew = v1(n, m, "jax", b, **kw), v1(n, m, WARP, b, **kw)
    keys = jax.random.split(jax.random.key(7), b)
    sj, _ = jax.jit(jax.vmap(ej.reset))(keys)
    sw, _ = jax.jit(jax.vmap(ew.reset))(keys)
    stj, stw = jax.jit(jax.vmap(ej.step)), jax.jit(jax.vmap(ew.step))
    acts = jax.random.uniform(jax.random.key(8), (steps, b, n, 2), minval=-1.0, maxval=1.0)
    diffs, one_step, one_step_v = [], [], []
    for t in range(steps):
        s_from_j, _ = stw(sj, acts[t])                  # Warp's step from JAX's state: physics only
        sj, tj = stj(sj, acts[t])
        sw, tw = stw(sw, acts[t])
        diffs.append(float(jnp.max(jnp.abs(sj.qpos - sw.qpos))))
        one_step.append(float(jnp.max(jnp.abs(sj.qpos - s_from_j.qpos))))
        one_step_v.append(float(jnp.max(jnp.abs(sj.qvel - s_from_j.qvel))))
        if t == 0:
            emit(part="agree", reward_equal_step0=bool(jnp.all(tj.reward == tw.reward)))
    emit(part="agree", one_step_max_abs_qpos_diff=max(one_step),
         one_step_max_abs_qvel_diff=max(one_step_v),
         one_step_median_of_step_max_qpos=sorted(one_step)[len(one_step) // 2])
    emit(part="agree", cats=n, mice=m, batch=b, iterations=a.agree_iterations,
         max_abs_qpos_diff_per_step=diffs,
         caught_equal_final=bool(jnp.all(sj.caught == sw.caught)))
    s0, _ = jax.jit(jax.vmap(ew.reset))(keys)

    @jax.jit
    def scan(s):
        def body(s, a):
            s, ts = jax.vmap(ew.step)(s, a)
            return s, (s.qpos, ts.reward)
        return jax.lax.scan(body, s, acts[:10])

    final, (qs, rs) = scan(s0)
    loop_q = _loop(stw, s0, acts[:10])
    emit(part="agree", scan_final_matches_loop=float(jnp.max(jnp.abs(final.qpos - loop_q))),
         stacked_qpos_all_zero=bool(jnp.all(qs == 0)), stacked_reward_all_zero=bool(jnp.all(rs == 0)),
         stacked_qpos_last_vs_final=float(jnp.max(jnp.abs(qs[-1] - final.qpos))))


def _loop(step, s, acts):
    for t in range(acts.shape[0]):
        s, _ = step(s, acts[t])
    return s.qpos


def part_sound(a) -> None:
    """Soundness under Warp at the defaults, every size of ``--sizes`` (bang; 16 + 8 also greedy
    and pile), ``--sound-batch`` envs x 200 control steps."""
    for n, m in _sizes(a):
        for pol in (("bang", "greedy", "pile") if (n, m) == (16, 8) else ("bang",)):
            if time.time() - _T0 > a.budget_s:
                return
            emit(part="sound", cats=n, mice=m,
                 **measure(v1(n, m, WARP, a.sound_batch), pol, a.sound_batch, a.sound_steps))


def _sizes(a) -> list[tuple[int, int]]:
    return [tuple(int(x) for x in s.split("+")) for s in a.sizes.split(",")]


#: Physics settings swept at 16 + 8 (rate and soundness) and, marked True, soundness at 64 + 32.
SETTINGS = (({}, True), ({"substeps": 3}, False), ({"substeps": 5}, True), ({"substeps": 2}, False),
            ({"iterations": 2}, True), ({"ls_iterations": 2}, False), ({"solver": "CG"}, False),
            ({"contact_dampratio": 0.7}, False), ({"contact_dmin": 0.95, "contact_dmax": 0.99}, False),
            ({"substeps": 3, "iterations": 2}, True), ({"contacts_per_env_x": 2}, True),
            ({"substeps": 4}, True), ({"unroll_substeps": False}, False))


def _configured(n: int, m: int, batch: int, kw: dict):
    """A Warp v1 env with settings ``kw``; two are not task parameters: ``contacts_per_env_x``
    (Warp contact buffers that many times the planar bound: do dropped contacts matter?) and
    ``unroll_substeps`` (the substep loop as fori_loop or straight-line code)."""
    kw = dict(kw)
    if "substeps" in kw:             # the sweep measures unsound substeps too (and says so)
        kw["allow_tunnelling"] = True
    x, unroll = kw.pop("contacts_per_env_x", 1), kw.pop("unroll_substeps", None)
    env = v1(n, m, WARP, batch, **kw)
    if x != 1 and env.impl == "warp":
        env._data0 = warp_data(env.mj_model, x * warp_contacts_per_env(n, m, env.n_obstacles), batch)
    if unroll is not None:
        env.unroll_substeps = unroll
    return env


def part_settings(a) -> None:
    """What each physics setting costs (full step, 16 + 8, Warp, batch 32768 / DIV) and what it
    gives: soundness under bang-bang actions at 16 + 8 and, for some, 64 + 32 (--sound-batch)."""
    b = 32768 // DIV
    keys = set(a.settings_keys.split(",")) if a.settings_keys else None
    for kw, big in SETTINGS:
        if keys is not None and not set(kw) <= keys:
            continue
        if time.time() - _T0 > a.budget_s:
            return
        env = _configured(16, 8, b, kw)
        row = dict(part="settings", settings=kw, cats=16, mice=8, batch=b,
                   rate=env_rate(env, b, a.steps, a.reps))
        snd = measure(_configured(16, 8, a.sound_batch, kw), "bang", a.sound_batch, a.sound_steps)
        row.update({f"sound16_{k}": snd[k] for k in ("body_p999", "body_max", "wall_p999", "obstacle_p999",
                                                      "inside_or_outside", "max_kinetic_energy")})
        if big and time.time() - _T0 < a.budget_s:
            snd = measure(_configured(64, 32, a.sound_batch, kw), "bang", a.sound_batch, a.sound_steps)
            row.update({f"sound64_{k}": snd[k] for k in ("body_p999", "body_max", "wall_p999",
                                                          "obstacle_p999", "inside_or_outside")})
        emit(**row)


def part_raw(a) -> None:
    """Raw vmapped ``mjx.step`` on v1's model (16 + 8, batch 32768): Data carried through the scan
    (built once by vmap) vs rebuilt from the template every step (what the env does)."""
    from swarm_bench._mjx import mjx
    n, m, b = 16, 8, 32768 // DIV
    env = v1(n, m, WARP, b)
    s, _ = jax.jit(jax.vmap(env.reset))(jax.random.split(jax.random.key(0), b))
    ctrl = jnp.zeros((b, env.mj_model.nu))
    mocap = jax.vmap(env.mocap_pos)(s)
    for mode in ("template", "carried"):
        @jax.jit
        def roll(qpos, mode=mode):
            build = lambda q, mc: env._data0.replace(qpos=q, mocap_pos=mc, ctrl=ctrl[0])  # noqa: E731
            d = jax.vmap(build)(qpos, mocap)
            def body(d, _):
                if mode == "template":
                    d = jax.vmap(build)(d.qpos, mocap)
                return jax.vmap(mjx.step, (None, 0))(env.mjx_model, d), None
            return jax.lax.scan(body, d, None, length=a.steps)[0].qpos
        try:
            emit(part="raw", mode=mode, cats=n, mice=m, batch=b,
                 physics_steps_per_s=b * a.steps / _timeit(roll, (s.qpos,), a.reps))
        except Exception as e:  # noqa: BLE001
            emit(part="raw", mode=mode, error=f"{type(e).__name__}: {e}"[:600])


def device_bytes() -> int | None:
    """Memory XLA may use on the default device (``bytes_limit``), or None where the backend
    does not say (the CPU)."""
    stats = jax.devices()[0].memory_stats() or {}
    return stats.get("bytes_limit")


def fit_batch(bytes_per_env: int, limit: int, share: float = 0.6) -> int:
    """The largest power of two ``b`` with ``b * bytes_per_env <= share * limit`` (at least 1):
    the batch the estimate fits, with room left for what it does not count (Warp's own scratch
    memory, fragmentation)."""
    b = 1
    while 2 * b * bytes_per_env <= share * limit:
        b *= 2
    return b


def peak_bytes() -> int | None:
    """Peak device bytes in use so far in this process (None on the CPU)."""
    return (jax.devices()[0].memory_stats() or {}).get("peak_bytes_in_use")


def part_memory(a) -> None:
    """Memory per world (issue 32) at every size of ``--sizes``: v1's estimate
    (``CatMouseContact.memory_per_env``, bytes per env by part) beside what XLA allocates for
    the speed part's roll at ``--memory-batch`` envs (``memory_analysis`` of the compiled
    program: arguments + outputs + temporaries - aliased, per env), and the largest batch the
    estimate fits in this device's memory (``fits_batch``; GPU only)."""
    limit = device_bytes()
    for n, m in _sizes(a):
        if time.time() - _T0 > a.budget_s:
            return
        b = max(1, a.memory_batch // DIV)
        env = v1(n, m, WARP, b)
        est = env.memory_per_env()
        row = dict(part="memory", cats=n, mice=m, batch=b, impl=env.impl, est_bytes_per_env=est)
        if limit:
            row.update(device_bytes=limit, fits_batch=fit_batch(est["total"], limit))
        try:
            roll, state = _roll(env, b, a.steps)
            ma = roll.lower(state, jax.random.key(1)).compile().memory_analysis()
            used = (ma.argument_size_in_bytes + ma.output_size_in_bytes + ma.temp_size_in_bytes
                    - ma.alias_size_in_bytes)
            row.update(xla_bytes_per_env=used / b, xla_temp_bytes_per_env=ma.temp_size_in_bytes / b)
        except Exception as e:  # noqa: BLE001  (a backend without memory_analysis keeps the estimate)
            row["xla_error"] = f"{type(e).__name__}: {e}"[:300]
        emit(**row)


def part_stages(a) -> None:
    """Per-stage profile at 16 + 8 (Warp, batch 32768 / DIV), env-steps/s:

    - cumulative: physics (mice servos at rest), + mice, + observations, + graph;
    - physics ablations: contacts off (no collision, no solver), physics + one extra
      collision pass per substep on the stepped data (the difference is collision's cost);
    - the mice alone (their evasion in a scan with positions advanced kinematically);
    - the full step three ways: bare ``vmap(env.step)``, ``vmap(AutoReset(env).step)`` (a full
      reset, i.e. the spawn, evaluated every step) and ``Batched(AutoReset(env))`` (resets only
      where an episode ended), plus the vmapped reset alone (reset-steps/s).
    """
    import copy

    import mujoco

    from swarm_bench._mjx import mjx
    n, m, b = 16, 8, 32768 // DIV
    env = v1(n, m, WARP, b)
    c = env.cfg
    state, _ = jax.jit(jax.vmap(env.reset))(jax.random.split(jax.random.key(0), b))

    def mice_of(s, km):
        p = s.qpos.reshape(-1, 2)
        return mice.mouse_velocities(
            km, p[n:], s.heading, ~s.caught, p[:n], env._lo, env._hi, sense_radius=c.mouse_sense_radius,
            flee_speed=c.mouse_speed, wander_speed=c.mouse_wander_speed, flee_noise=c.mouse_flee_noise,
            wander_noise=c.mouse_wander_noise)

    def partial(s, a_, upto):
        ctrl_m = jnp.zeros((2 * m,))
        key, km = jax.random.split(s.key)
        if upto >= 1:
            mv, heading, _ = mice_of(s, km)
            ctrl_m, s = mv.reshape(-1), s.replace(heading=heading)
        qpos, qvel, warm, _ = env._physics(s, jnp.concatenate([env._force(a_), ctrl_m]))
        s = s.replace(key=key, qpos=qpos, qvel=qvel, qacc_warmstart=warm)
        acc = jnp.sum(qpos)
        if upto >= 2:
            acc = acc + jnp.sum(env._get_obs(s))
        if upto >= 3:
            info = locality_info(qpos.reshape(-1, 2)[:n], env.comm_radius, "euclidean")
            acc = acc + jnp.sum(info["components"])
        return s, acc

    def stage(name, fn, upto=0):
        if time.time() - _T0 > a.budget_s:
            return
        try:
            emit(part="stages", cats=n, mice=m, batch=b, stage=name, rate=stage_rate(fn, upto, state, b, n,
                                                                                      a.steps, a.reps))
        except Exception as e:  # noqa: BLE001
            emit(part="stages", stage=name, error=f"{type(e).__name__}: {e}"[:600])

    for upto, name in enumerate(("physics", "+mice", "+obs", "+graph")):
        stage(name, partial, upto)

    def physics_moving(s, a_, _):
        # The mice's servo targets from their headings alone (a random walk at flee speed, no
        # evasion, two sin/cos): moving mice make ~3x the contacts of mice at rest (MJX-JAX on
        # the CPU, 16 + 8: 2.2 vs 0.76 active per world), so "physics" vs this vs "+mice"
        # separates the physics cost of moving bodies from the evasion's own JAX work.
        key, kh = jax.random.split(s.key)
        h = s.heading + c.mouse_wander_noise * jax.random.normal(kh, s.heading.shape)
        mv = c.mouse_speed * jnp.stack([jnp.cos(h), jnp.sin(h)], -1) * (~s.caught)[:, None]
        qpos, qvel, warm, _ = env._physics(s, jnp.concatenate([env._force(a_), mv.reshape(-1)]))
        return s.replace(key=key, heading=h, qpos=qpos, qvel=qvel, qacc_warmstart=warm), jnp.sum(qpos)
    stage("physics, mice moving without evasion", physics_moving)

    # Physics with contacts disabled: what collision + constraint solver cost together.
    mj = copy.copy(env.mj_model)
    mj.opt.disableflags |= int(mujoco.mjtDisableBit.mjDSBL_CONTACT)
    off_model = mjx.put_model(mj, impl=env.impl)
    off_data = mjx.make_data(mj if env.impl == "warp" else off_model, impl=env.impl)

    def physics_off(s, a_, _):
        d = off_data.replace(qpos=s.qpos, qvel=s.qvel, mocap_pos=env.mocap_pos(s),
                             ctrl=jnp.concatenate([env._force(a_), jnp.zeros((2 * m,))]))
        for _ in range(c.substeps):
            d = mjx.step(off_model, d)
        return s.replace(qpos=d.qpos, qvel=d.qvel), jnp.sum(d.qpos)
    stage("physics, contacts off", physics_off)

    # One more collision pass after every substep, on the stepped (so realistic) data.
    if env.impl == "warp":
        from mujoco.mjx.warp import collision_driver as mjxw_collision
        collide = mjxw_collision.collision
    else:
        collide = mjx.collision

    def physics_collide(s, a_, _):
        d = env._data0.replace(qpos=s.qpos, qvel=s.qvel, qacc_warmstart=s.qacc_warmstart,
                               mocap_pos=env.mocap_pos(s), ctrl=jnp.concatenate([env._force(a_),
                                                                                 jnp.zeros((2 * m,))]))
        extra = jnp.float32(0)
        for _ in range(c.substeps):
            d = mjx.step(env.mjx_model, d)
            extra = extra + jnp.sum(collide(env.mjx_model, d).qpos)   # consumed: not dropped
        return s.replace(qpos=d.qpos, qvel=d.qvel, qacc_warmstart=d.qacc_warmstart), jnp.sum(d.qpos) + extra
    stage("physics + 1 extra collision per substep", physics_collide)

    def mice_alone(s, a_, _):
        key, km = jax.random.split(s.key)
        mv, heading, _ = mice_of(s, km)
        p = s.qpos.reshape(-1, 2)
        p = p.at[n:].set(jnp.clip(p[n:] + c.control_dt * mv, env._lo, env._hi))
        return s.replace(key=key, qpos=p.reshape(-1), heading=heading), jnp.sum(mv)
    stage("mice alone (no physics)", mice_alone)

    for who, kw in (("full step: vmap(env.step), no AutoReset", {"autoreset": False}),
                    ("full step: vmap(AutoReset.step), reset every step", {"compact": False}),
                    ("full step: Batched(AutoReset), resets where ended", {})):
        if time.time() - _T0 > a.budget_s:
            return
        emit(part="stages", cats=n, mice=m, batch=b, stage=who, rate=env_rate(env, b, a.steps, a.reps, **kw))
    reset = jax.jit(jax.vmap(env.reset))
    emit(part="stages", cats=n, mice=m, batch=b, stage="reset alone (resets/s)",
         rate=b / _timeit(lambda k: reset(jax.random.split(k, b))[0].qpos, (jax.random.key(3),), a.reps))


def _lever_env(n: int, m: int, batch: int, graph: str | None = None, broadphase: int | None = None,
               nacon_x: float = 1.0, disable: tuple[str, ...] = (), warn: bool = False):
    """A Warp v1 env with one MJX-Warp lever changed: ``graph`` (CUDA graph capture mode name of
    ``warp.JaxCallableGraphMode``, e.g. ``WARP_STAGED``), ``broadphase`` (MuJoCo Warp's
    ``BroadphaseType``: 0 NXN, 1 SAP_TILE, 2 SAP_SEGMENTED) or ``nacon_x`` (contact and
    constraint buffers that many times the planar bound) or ``disable`` (MuJoCo disable-flag
    names without ``mjDSBL_``, for stages the scene has nothing for: results unchanged) or
    ``warn`` (Warp's overflow printing back on, off by default: what the printf costs)."""
    import copy

    import mujoco
    env = v1(n, m, WARP, batch)
    if env.impl != "warp":
        return env
    from swarm_bench._mjx import mjx
    if disable:
        mj = copy.copy(env.mj_model)
        for name in disable:
            mj.opt.disableflags |= int(getattr(mujoco.mjtDisableBit, f"mjDSBL_{name}"))
        env.mj_model, env.mjx_model = mj, warp_quiet(mjx.put_model(mj, impl="warp"))
        env._data0 = warp_data(mj, warp_contacts_per_env(n, m, env.n_obstacles), batch)
    if graph is not None:
        from mujoco.mjx.warp import types as mjxw_types
        mode = getattr(mjxw_types.GraphMode, graph)
        env.mjx_model = warp_quiet(mjx.put_model(env.mj_model, impl="warp", graph_mode=mode))
    if warn:
        env.mjx_model = mjx.put_model(env.mj_model, impl="warp")
    if broadphase is not None:
        mm = env.mjx_model
        env.mjx_model = mm.replace(opt=mm.opt.replace(_impl=mm.opt._impl.replace(broadphase=int(broadphase))))
    if nacon_x != 1.0:
        per_env = max(1, int(nacon_x * warp_contacts_per_env(n, m, env.n_obstacles)))
        env._data0 = warp_data(env.mj_model, per_env, batch)
    return env


#: MJX-Warp levers measured by ``--parts levers`` (full step, 16 + 8 and 64 + 32).
LEVERS = ({}, {"graph": "WARP_STAGED"}, {"broadphase": 1}, {"broadphase": 2}, {"nacon_x": 0.5},
          {"disable": ("LIMIT", "FRICTIONLOSS", "SPRING", "GRAVITY", "EQUALITY", "MIDPHASE")},
          {"graph": "NONE"}, {"warn": True})


def part_levers(a) -> None:
    """Full-step rate (``Batched(AutoReset)``) under each of :data:`LEVERS`, at the sizes of
    ``--lever-sizes`` (last batch of each), plus the soundness (bang) where contacts could be dropped
    (``nacon_x`` < 1)."""
    for n, m in [tuple(int(x) for x in z.split("+")) for z in a.lever_sizes.split(",")]:
        b = SIZES[(n, m)][1][-1] // DIV
        for kw in LEVERS:
            if time.time() - _T0 > a.budget_s:
                return
            try:
                row = dict(part="levers", lever=kw, cats=n, mice=m, batch=b,
                           rate=env_rate(_lever_env(n, m, b, **kw), b, a.steps, a.reps))
                if kw.get("nacon_x", 1.0) < 1.0:
                    snd = measure(_lever_env(n, m, a.sound_batch, **kw), "bang", a.sound_batch, a.sound_steps)
                    row.update(body_p999=snd["body_p999"], wall_p999=snd["wall_p999"])
                emit(**row)
            except Exception as e:  # noqa: BLE001  (an unsupported lever must not stop the others)
                emit(part="levers", lever=kw, cats=n, mice=m, error=f"{type(e).__name__}: {e}"[:600])


def part_speed(a) -> None:
    """Full env step: v1 (Warp; JAX at small sizes), v0 and MPE at every size, best batch each."""
    def one(who, n, m, b, fn):
        try:
            out = fn()
            rate, extra = out if isinstance(out, tuple) else (out, {})
            emit(part="speed", who=who, cats=n, mice=m, batch=b, rate=rate, **extra)
        except Exception as e:  # noqa: BLE001  (e.g. out of memory at one batch: keep the rest)
            emit(part="speed", who=who, cats=n, mice=m, batch=b, error=f"{type(e).__name__}: {e}"[:600])

    def v1_row(n, m, b):
        env, counters = v1(n, m, WARP, b), {}
        rate = env_rate(env, b, a.steps, a.reps, counters=counters)
        return rate, dict(counters, est_bytes_per_env=env.memory_per_env()["total"], peak_bytes=peak_bytes())

    for n, m in _sizes(a):
        _, batches = SIZES[(n, m)]
        if a.batch_pick == "last":
            batches = batches[-1:]
        elif a.batch_pick == "fit":
            # The largest listed batch, or less where the memory estimate says it cannot fit.
            want, limit = batches[-1], device_bytes()
            fit = fit_batch(v1(n, m, WARP, want).memory_per_env()["total"], limit) if limit else want
            batches = (min(want, fit),)
        for i, b in enumerate(x // DIV for x in batches):
            if time.time() - _T0 > a.budget_s:
                return
            one("v1-warp", n, m, b, lambda n=n, m=m, b=b: v1_row(n, m, b))
            if (n + m) <= 24 and i == 0:        # MJX-JAX with contacts: slow, one batch is enough
                one("v1-jax", n, m, b, lambda n=n, m=m, b=b: env_rate(v1(n, m, "jax", b), b, a.steps, a.reps))
            one("v0", n, m, b,
                lambda n=n, m=m, b=b: env_rate(swarm_bench.make("catmouse-continuous-v0", n_cats=n, n_mice=m),
                                               b, a.steps, a.reps))
            one("mpe", n, m, b, lambda n=n, m=m, b=b: mpe_rate(n, m, b, a.steps, a.reps))
            if a.vmas:
                dev = a.vmas_device or ("cuda" if jax.default_backend() == "gpu" else "cpu")
                one("vmas", n, m, b, lambda n=n, m=m, b=b, dev=dev: vmas_rate(n, m, b, a.steps, a.reps,
                                                                              a.vmas_python, dev))


def summary() -> str:
    """The short tables printed last: best batch per size and who, v1 / MPE; stages; settings."""
    best: dict = {}
    for r in _RESULTS:
        if r.get("part") == "speed" and "rate" in r:
            k = (r["cats"], r["mice"], r["who"])
            best[k] = max(best.get(k, 0.0), r["rate"])
    out = ["| scene | v1 warp | v1 jax | v0 | MPE | VMAS | v1 best / MPE | v1 best / VMAS |",
           "|---|---|---|---|---|---|---|---|"]
    f = lambda x: f"{x / 1e6:.3f}M" if x else "-"  # noqa: E731
    ratio = lambda x, y: f"{x / y:.3f}x" if y else "-"  # noqa: E731
    for n, m in sorted({(k[0], k[1]) for k in best}):
        w, j, v0, mpe, vm = (best.get((n, m, who), 0.0) for who in ("v1-warp", "v1-jax", "v0", "mpe", "vmas"))
        out.append(f"| {n} + {m} | {f(w)} | {f(j)} | {f(v0)} | {f(mpe)} | {f(vm)} | "
                   f"{ratio(max(w, j), mpe)} | {ratio(max(w, j), vm)} |")
    # Soundness beside speed: the peers' own body overlap in the same runs (v1's is the sound part).
    peers = [r for r in _RESULTS if r.get("part") == "speed" and r.get("who") in ("mpe", "vmas")
             and "rate" in r]
    if peers:
        out += ["", "| peer | scene | batch | max overlap mm | agent-steps > 20% of a radius |",
                "|---|---|---|---|---|"]
        for r in peers:
            w = r["who"]
            worst, frac = r[w + "_max_overlap_m"], r[w + "_frac_agent_steps_overlap_gt_20pct"]
            out.append(f"| {w} | {r['cats']} + {r['mice']} | {r['batch']} | {1e3 * worst:.1f} | {frac:.4f} |")
    rows = [r for r in _RESULTS if r.get("part") == "stages" and "rate" in r]
    if rows:
        out += (["", "| stage (16 + 8) | rate |", "|---|---|"]
                + [f"| {r['stage']} | {f(r['rate'])} |" for r in rows])
    rows = [r for r in _RESULTS if r.get("part") == "levers" and "rate" in r]
    if rows:
        out += ["", "| lever | scene | rate |", "|---|---|---|"]
        out += [f"| {r['lever'] or 'default'} | {r['cats']} + {r['mice']} | {f(r['rate'])} |" for r in rows]
    rows = [r for r in _RESULTS if r.get("part") == "settings"]
    if rows:
        out += ["", "| setting | 16+8 rate | 16+8 body/wall p99.9 mm | 64+32 body/wall p99.9 mm |",
                "|---|---|---|---|"]
        mm = lambda r, k: f"{1e3 * r[k]:.1f}" if k in r else "-"  # noqa: E731
        for r in rows:
            out.append(f"| {r['settings'] or 'default'} | {f(r.get('rate', 0))} | "
                       f"{mm(r, 'sound16_body_p999')} / {mm(r, 'sound16_wall_p999')} | "
                       f"{mm(r, 'sound64_body_p999')} / {mm(r, 'sound64_wall_p999')} |")
    rows = [r for r in _RESULTS if r.get("part") == "sound" and "body_p999" in r]
    if rows:
        out += ["", "| sound (defaults) | policy | body p99.9 / max mm | wall p99.9 mm | inside | max KE J |",
                "|---|---|---|---|---|---|"]
        out += [f"| {r['cats']} + {r['mice']} | {r['policy']} | "
                f"{1e3 * r['body_p999']:.1f} / {1e3 * r['body_max']:.1f}"
                f" | {1e3 * r['wall_p999']:.1f} | {r['inside_or_outside']} | {r['max_kinetic_energy']:.1f} |"
                for r in rows]
    return "\n".join(out)


def main(argv: list[str] | None = None) -> int:
    """Run the chosen ``--parts``; JSON lines on stdout, all rows in ``--out``."""
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--parts", default="speed,stages,sound,settings,agree",
                   help="comma-separated, run in this order: speed, stages, sound, settings, agree, raw, "
                        "levers, memory")
    p.add_argument("--sizes", default="3+2,16+8,32+16,64+32,128+64")
    p.add_argument("--steps", type=int, default=50)
    p.add_argument("--reps", type=int, default=2)
    p.add_argument("--budget-s", type=float, default=480.0, help="stop starting new items after this")
    p.add_argument("--out", default="")
    p.add_argument("--batch-div", type=int, default=1, help="divide every batch (CPU smoke tests)")
    p.add_argument("--agree-iterations", type=int, default=1)
    p.add_argument("--sound-batch", type=int, default=256)
    p.add_argument("--sound-steps", type=int, default=200, help="control steps per soundness episode")
    p.add_argument("--lever-sizes", default="16+8,64+32", help="levers: sizes measured")
    p.add_argument("--settings-keys", default="", help="settings: only rows whose keys are all in this list")
    p.add_argument("--batch-pick", default="all", choices=("all", "last", "fit"),
                   help="speed: every batch of a size, only its largest, or its largest that the "
                        "memory estimate fits on this device")
    p.add_argument("--vmas", action="store_true", help="speed: also VMAS simple_tag (vmas_peer.py) at each "
                   "size and batch, in a subprocess")
    p.add_argument("--vmas-python", default=sys.executable, help="the Python with torch and vmas")
    p.add_argument("--vmas-device", default="", help="torch device for VMAS (default: cuda on a GPU)")
    p.add_argument("--memory-batch", type=int, default=256, help="memory: envs of the compiled roll")
    p.add_argument("--impl", default="warp", help="implementation measured as Warp (jax: CPU smoke test)")
    a = p.parse_args(argv)
    p_div = a.batch_div
    global WARP, DIV
    WARP, DIV = a.impl, p_div
    emit(meta=True, device=str(jax.devices()[0].device_kind), jax=jax.__version__,
         date=datetime.datetime.now(datetime.UTC).isoformat(timespec="minutes"),
         command=" ".join(["python -m", "swarm_bench.benchmarks.bench_v1", *sys.argv[1:]]))
    parts = {"raw": part_raw, "agree": part_agree, "sound": part_sound, "settings": part_settings,
             "stages": part_stages, "speed": part_speed, "levers": part_levers, "memory": part_memory}
    for name in a.parts.split(","):
        if time.time() - _T0 > a.budget_s:
            emit(skipped=name)
            continue
        try:
            parts[name](a)
        except Exception as e:  # noqa: BLE001  (a failed part must not lose the others' numbers)
            emit(part=name, error=f"{type(e).__name__}: {e}"[:2000])
        if a.out:
            with open(a.out, "w") as fh:
                json.dump(_RESULTS, fh, indent=1)
    print("\n" + summary(), flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
