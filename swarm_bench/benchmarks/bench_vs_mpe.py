"""Throughput of catmouse-continuous vs JaxMARL MPE simple_tag, and a per-stage profile.

    XLA_PYTHON_CLIENT_PREALLOCATE=false python -m swarm_bench.benchmarks.bench_vs_mpe \
        --out results.json

Each measurement jit-compiles one ``lax.scan`` of ``--steps`` env steps over a ``vmap``-ed
batch with uniform random actions drawn inside the scan, and sums every observation and
reward into the carry so XLA cannot drop them. Compile time is excluded (one warm-up call);
the reported figure is env-steps/s = batch * steps / best wall time over ``--reps`` calls.
Ours is measured through ``AutoReset`` (MPE's ``step`` auto-resets too). MPE runs with
``num_adversaries = cats``, ``num_good_agents = mice``, ``num_obs = 0`` and continuous actions.
JaxMARL is imported module by module, skipping its package ``__init__`` (which needs packages
the GPU image lacks).
"""

from __future__ import annotations

import argparse
import copy
import datetime
import sys
import time

import jax
import jax.numpy as jnp

from swarm_bench.core.locality import locality_info, pairwise_distance
from swarm_bench.core.wrappers import AutoReset, Batched
from swarm_bench.envs.catmouse_continuous import mice
from swarm_bench.envs.catmouse_continuous.env import CatMouseContinuous


def _timeit(run, args, reps: int) -> float:
    """Best wall time (s) of ``run(*args)`` after one compile/warm-up call."""
    jax.block_until_ready(run(*args))
    best = float("inf")
    for _ in range(reps):
        t0 = time.perf_counter()
        jax.block_until_ready(run(*args))
        best = min(best, time.perf_counter() - t0)
    return best


def bench_ours(n_cats: int, n_mice: int, batch: int, steps: int, reps: int, autoreset: bool = True,
               compacted: bool = True) -> float:
    """Env-steps/s of the full catmouse-continuous step over ``batch`` envs.

    ``autoreset`` and ``compacted`` (the default): ``Batched(AutoReset(env), batch)``, which
    resets only the envs whose episode ended (what training uses); ``compacted=False``:
    ``vmap(AutoReset(env).step)``, a full reset evaluated every step; ``autoreset=False``:
    the bare ``vmap(env.step)``.
    """
    env = CatMouseContinuous(CatMouseContinuous.default_config().__class__(n_cats=n_cats, n_mice=n_mice))
    if autoreset and compacted:
        benv = Batched(AutoReset(env), batch)
        reset, step = jax.jit(benv.reset), benv.step
        state, _ = reset(jax.random.key(0))
    else:
        env = AutoReset(env) if autoreset else env
        reset, step = jax.jit(jax.vmap(env.reset)), jax.vmap(env.step)
        state, _ = reset(jax.random.split(jax.random.key(0), batch))
    shape = (batch, *env.action_shape)

    @jax.jit
    def run(state, key):
        def body(c, k):
            s, acc = c
            a = jax.random.uniform(k, shape, minval=-1.0, maxval=1.0)
            s, ts = step(s, a)
            acc = acc + jnp.sum(ts.obs) + jnp.sum(ts.reward) + jnp.sum(ts.info["components"])
            return (s, acc), None
        (s, acc), _ = jax.lax.scan(body, (state, jnp.float32(0)), jax.random.split(key, steps))
        return s, acc

    return batch * steps / _timeit(run, (state, jax.random.key(1)), reps)


def bench_stages(n_cats: int, n_mice: int, batch: int, steps: int, reps: int) -> dict[str, float]:
    """Env-steps/s of cumulative stages: physics, +mice, +obs, +reward, +graph (= full step)."""
    env = CatMouseContinuous(CatMouseContinuous.default_config().__class__(n_cats=n_cats, n_mice=n_mice))
    c, n = env.cfg, n_cats
    state, _ = jax.jit(jax.vmap(env.reset))(jax.random.split(jax.random.key(0), batch))

    def partial_step(s, a, upto: int):
        acc = jnp.float32(0)
        key, km = jax.random.split(s.key)
        pos = s.qpos.reshape(-1, 2)
        qvel = s.qvel
        if upto >= 1:
            mv, heading, _ = mice.mouse_velocities(
                km, pos[n:], s.heading, ~s.caught, pos[:n], env._lo[n:], env._hi[n:],
                sense_radius=c.mouse_sense_radius, flee_speed=c.mouse_speed,
                wander_speed=c.mouse_wander_speed, flee_noise=c.mouse_flee_noise,
                wander_noise=c.mouse_wander_noise)
            qvel = jnp.concatenate([qvel.reshape(-1, 2)[:n], mv]).reshape(-1)
            s = s.replace(heading=heading)
        qpos, qvel = env._physics(s.qpos, qvel, env._force(a))
        s = s.replace(key=key, qpos=qpos, qvel=qvel, t=s.t + 1)
        acc = acc + jnp.sum(qpos) + jnp.sum(qvel)
        if upto >= 2:
            acc = acc + jnp.sum(env._get_obs(s))
        if upto >= 3:
            p = qpos.reshape(-1, 2)
            close = (pairwise_distance(p[:n], p[n:], "euclidean") <= c.catch_radius) & ~s.caught[None]
            s = s.replace(caught=s.caught | jnp.any(close, axis=0))
            acc = acc + sum(jnp.sum(v) for v in env._get_reward(s, close).values())
        if upto >= 4:
            info = locality_info(qpos.reshape(-1, 2)[:n], env.comm_radius, "euclidean")
            acc = acc + jnp.sum(info["components"])
        return s, acc

    out = {}
    for upto, name in enumerate(["physics", "+mice", "+obs", "+reward", "+graph"]):
        out[name] = stage_rate(partial_step, upto, state, batch, n, steps, reps)
    # The full env step (what users call), for comparison with "+graph".
    # Physics-only A/B of model options (same scan as "physics").
    import mujoco

    from swarm_bench._mjx import mjx

    for label, edit in (("physics, constraint stage on", lambda m: setattr(
            m.opt, "disableflags", m.opt.disableflags & ~int(mujoco.mjtDisableBit.mjDSBL_CONSTRAINT))),
            ("physics, dense Jacobian", lambda m: setattr(
                m.opt, "jacobian", int(mujoco.mjtJacobian.mjJAC_DENSE)))):
        m = copy.copy(env.mj_model)
        edit(m)
        saved = env.mjx_model, env._data0
        env.mjx_model = mjx.put_model(m)
        env._data0 = mjx.make_data(env.mjx_model)

        @jax.jit
        def run_p(state, key):
            def body(cr, k):
                s, acc = cr
                a = jax.random.uniform(k, (batch, n, 2), minval=-1.0, maxval=1.0)
                s, x = jax.vmap(lambda s_, a_: partial_step(s_, a_, 0))(s, a)
                return (s, acc + jnp.sum(x)), None
            (s, acc), _ = jax.lax.scan(body, (state, jnp.float32(0)), jax.random.split(key, steps))
            return s, acc
        out[label] = batch * steps / _timeit(run_p, (state, jax.random.key(1)), reps)
        env.mjx_model, env._data0 = saved
    out["env.step, no AutoReset"] = bench_ours(n_cats, n_mice, batch, steps, reps, autoreset=False)
    out["vmap(AutoReset(env).step) (full reset every step)"] = bench_ours(n_cats, n_mice, batch, steps, reps,
                                                                       compacted=False)
    out["Batched(AutoReset(env)) (compacted reset)"] = bench_ours(n_cats, n_mice, batch, steps, reps)
    return out


def stage_rate(partial_step, upto: int, state, batch: int, n_cats: int, steps: int, reps: int) -> float:
    """Env-steps/s of ``partial_step(state, actions, upto)`` (one env's step cut after stage
    ``upto``, returning ``(state, x)``), vmapped over ``batch`` envs in a jitted scan of
    ``steps`` steps under uniform random force actions ``[batch, n_cats, 2]``. Every ``x`` is
    summed into the output, so XLA cannot drop the stage being timed."""
    @jax.jit
    def run(state, key):
        def body(cr, k):
            s, acc = cr
            a = jax.random.uniform(k, (batch, n_cats, 2), minval=-1.0, maxval=1.0)
            s, x = jax.vmap(lambda s_, a_: partial_step(s_, a_, upto))(s, a)
            return (s, acc + jnp.sum(x)), None
        return jax.lax.scan(body, (state, jnp.float32(0)), jax.random.split(key, steps))[0]
    return batch * steps / _timeit(run, (state, jax.random.key(1)), reps)


def _import_simple_tag():
    """``SimpleTagMPE`` without running jaxmarl's package ``__init__`` files."""
    from swarm_bench.compat import import_skipping_inits

    hint = "the MPE comparison needs jaxmarl: pip install --no-deps jaxmarl==0.2.0 jaxtyping wadler-lindig"
    return import_skipping_inits("jaxmarl.environments.mpe.simple_tag", hint).SimpleTagMPE


def bench_mpe(n_cats: int, n_mice: int, batch: int, steps: int, reps: int) -> float:
    """Env-steps/s of JaxMARL MPE simple_tag ``step`` (continuous actions, outputs consumed)."""
    SimpleTagMPE = _import_simple_tag()
    env = SimpleTagMPE(num_good_agents=n_mice, num_adversaries=n_cats, num_obs=0, action_type="Continuous")
    obs, state = jax.jit(jax.vmap(env.reset))(jax.random.split(jax.random.key(0), batch))
    agents = env.agents

    @jax.jit
    def run(state, key):
        def body(c, k):
            s, acc = c
            ka, ks = jax.random.split(k)
            a = jax.random.uniform(ka, (len(agents), batch, 5))
            actions = {ag: a[i] for i, ag in enumerate(agents)}
            obs, s, rew, dones, _ = jax.vmap(env.step)(jax.random.split(ks, batch), s, actions)
            acc = acc + sum(jnp.sum(o) for o in obs.values()) + sum(jnp.sum(r) for r in rew.values())
            acc = acc + jnp.sum(dones["__all__"])
            return (s, acc), None
        (s, acc), _ = jax.lax.scan(body, (state, jnp.float32(0)), jax.random.split(key, steps))
        return s, acc

    return batch * steps / _timeit(run, (state, jax.random.key(1)), reps)


SIZES = {(3, 2): (16384, 131072), (16, 8): (8192, 32768, 65536), (32, 16): (4096, 16384, 32768)}


def main(argv: list[str] | None = None) -> int:
    """Run the comparison and the 3+2 stage profile; print tables, write JSON to ``--out``."""
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--steps", type=int, default=100, help="env steps per scan")
    p.add_argument("--reps", type=int, default=3)
    p.add_argument("--out", default="", help="JSON file for the results")
    p.add_argument("--no-mpe", action="store_true")
    p.add_argument("--stage-batch", type=int, default=32768)
    a = p.parse_args(argv)
    meta = {"device": str(jax.devices()[0].device_kind), "jax": jax.__version__,
            "date": datetime.date.today().isoformat(), "steps": a.steps, "reps": a.reps,
            "command": " ".join(["python -m", __spec__.name if __spec__ else __name__, *sys.argv[1:]])}
    rows = []
    for (n, m), batches in SIZES.items():
        for b in batches:
            ours = bench_ours(n, m, b, a.steps, a.reps)
            mpe = float("nan") if a.no_mpe else bench_mpe(n, m, b, a.steps, a.reps)
            rows.append({"cats": n, "mice": m, "batch": b, "ours": ours, "mpe": mpe})
            print(f"{n}+{m} batch {b}: ours {ours / 1e6:.2f}M  mpe {mpe / 1e6:.2f}M", flush=True)
    stages = bench_stages(3, 2, a.stage_batch, a.steps, a.reps)
    stages16 = bench_stages(16, 8, 32768, a.steps, a.reps)
    result = {"meta": meta, "rows": rows, "stages_3+2": {"batch": a.stage_batch, **stages},
              "stages_16+8": {"batch": 32768, **stages16}}
    if a.out:
        from swarm_bench.core.io import atomic_write_json

        atomic_write_json(a.out, result, indent=1)
    print(f"\n{meta}\n| scene | batch | ours (M env-steps/s) | MPE simple_tag (M) | ratio |")
    print("|---|---|---|---|---|")
    for r in rows:
        print(f"| {r['cats']}+{r['mice']} | {r['batch']} | {r['ours'] / 1e6:.2f} | {r['mpe'] / 1e6:.2f} | "
              f"{r['ours'] / r['mpe']:.2f} |")
    print(f"\nstages, cumulative, M env-steps/s: 3+2 at batch {a.stage_batch} | 16+8 at batch 32768")
    for k, v in stages.items():
        print(f"| {k} | {v / 1e6:.2f} | {stages16[k] / 1e6:.2f} |")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
