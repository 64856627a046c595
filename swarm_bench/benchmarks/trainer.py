"""Training throughput of the PPO family: compile time, steady rate, and where an update goes.

    python -m swarm_bench.benchmarks.trainer --out trainer.json \
        --variants "catmouse-grid/ippo,catmouse-grid/ippo:num_envs=4096;num_steps=8"

A variant is ``TASK/ALGO[:key=value;...]``: algorithm keys as in ``swarm-bench train``,
``t.KEY`` a task key, ``x.deferred=true`` the rollout that runs the critic once over the
whole rollout after the scan (:func:`swarm_bench.baselines.rollout.rollout_deferred`)
instead of at every step. For each variant, with ``--seeds`` seeds vmapped as training
runs them: the compile time of a ``--chunk``-update training chunk, its steady rate in
env steps per second over all seeds *including learning* (best of 2 calls), and for the
first ``--phases`` variants the same chunk split into its phases (rollout alone, epochs
alone), each a jitted, seed-vmapped scan whose outputs are consumed.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import time

import jax
import jax.numpy as jnp


def _block(x):
    return jax.tree.map(lambda a: a.block_until_ready() if hasattr(a, "block_until_ready") else a, x)


def _timed(fn, *args, repeats: int = 2):
    t = time.perf_counter()
    out = _block(fn(*args))
    first = time.perf_counter() - t
    best = float("inf")
    for _ in range(repeats):
        t = time.perf_counter()
        out = _block(fn(*args))
        best = min(best, time.perf_counter() - t)
    return first, best, out


def profile(task: str, algo: str, task_over: dict, algo_over: dict, seeds: int, chunk: int,
            phases: bool) -> dict:
    import swarm_bench.baselines.rollout as R
    from swarm_bench.baselines import train as T
    from swarm_bench.baselines.loss import Batch
    from swarm_bench.baselines.run import new_run

    deferred = bool(algo_over.pop("x.deferred", False))
    _, env, setup = new_run(task, task_over, algo, algo_over, list(range(seeds)), 10**9, eval_episodes=0)
    # The rollout is part of the run's Setup (and of its compile-cache key), not a module
    # global patched for the whole process.
    setup = dataclasses.replace(setup, rollout=R.rollout_deferred if deferred else R.rollout)
    spu = setup.steps_per_update
    keys = T.seed_keys(list(range(seeds)))
    t = time.perf_counter()
    states = _block(T.vmapped_init(setup, keys))
    init_s = time.perf_counter() - t
    first, best, _ = _timed(lambda s: T.vmapped_chunk(setup, s, chunk), states)
    row = {"task": task, "algo": algo, "deferred_values": deferred, "task_over": task_over,
           "algo_over": algo_over, "seeds": seeds,
           "num_envs": setup.cfg.num_envs, "num_steps": setup.cfg.num_steps,
           "minibatches": setup.cfg.num_minibatches, "epochs": setup.cfg.update_epochs,
           "init_s": init_s, "chunk_compile_plus_run_s": first, "chunk_s": best,
           "sps_all_seeds": chunk * spu * seeds / best}
    if phases:
        cfg = setup.cfg

        def roll_only(state):
            def body(c, _):
                c2, traj = setup.rollout(setup.env, setup.policy, state.params, c, cfg.num_steps)
                return c2, jnp.sum(traj.reward) + jnp.sum(traj.value)
            return jax.lax.scan(body, state.env, None, length=chunk)

        f_roll = jax.jit(jax.vmap(roll_only, axis_name=T.SEED_AXIS))
        _, roll_s, _ = _timed(f_roll, states)

        def one_batch(state):
            carry, traj = setup.rollout(setup.env, setup.policy, state.params, state.env, cfg.num_steps)
            adv, ret = T.advantages(setup, state.params, carry, traj)
            flat = lambda x: x.reshape((-1,) + x.shape[2:])
            return Batch(obs=flat(traj.obs), gs=flat(traj.gs), action=flat(traj.action),
                         log_prob=flat(traj.log_prob), value=flat(traj.value), advantage=flat(adv),
                         returns=flat(ret))

        batch = _block(jax.jit(jax.vmap(one_batch, axis_name=T.SEED_AXIS))(states))

        def epochs_only(state, b):
            def body(s, _):
                (p, o, k), stats = T._epochs(setup, s, b, s.key)
                return s.replace(params=p, opt_state=o, key=k), stats["loss"].mean()
            return jax.lax.scan(body, state, None, length=chunk)

        f_ep = jax.jit(jax.vmap(epochs_only, axis_name=T.SEED_AXIS))
        _, ep_s, _ = _timed(f_ep, states, batch)
        row.update(rollout_s=roll_s, epochs_s=ep_s)
    return row


def parse_variant(text: str) -> tuple[str, str, dict, dict]:
    """``task/algo:key=value,...`` -> (task, algo, task overrides, algo overrides); ``t.key`` = task key."""
    head, _, rest = text.partition(":")
    task, _, algo = head.partition("/")
    task_over, algo_over = {}, {}
    for kv in filter(None, rest.split(";")):
        k, _, v = kv.partition("=")
        val = json.loads(v) if v not in ("true", "false") else v == "true"
        (task_over if k.startswith("t.") else algo_over)[k.removeprefix("t.")] = val  # x.*: code switches
    return task, algo, task_over, algo_over


def main(argv: list[str] | None = None) -> None:
    """Profile every variant; print one JSON line each and a table last."""
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--variants", default="catmouse-grid/ippo")
    p.add_argument("--seeds", type=int, default=10)
    p.add_argument("--chunk", type=int, default=10)
    p.add_argument("--phases", type=int, default=1, help="split the first N variants into their phases")
    p.add_argument("--out", default=None)
    a = p.parse_args(argv)
    rows = []
    for i, v in enumerate(a.variants.split(",")):
        task, algo, to, ao = parse_variant(v)
        t = time.perf_counter()
        row = profile(task, algo, to, ao, a.seeds, a.chunk, i < a.phases)
        row["variant"] = v
        row["wall_s"] = time.perf_counter() - t
        rows.append(row)
        print(json.dumps(row), flush=True)
        if a.out:
            with open(a.out, "w") as f:
                json.dump({"device": str(jax.devices()[0].device_kind), "jax": jax.__version__,
                           "rows": rows}, f, indent=1)
    head = ("variant", "envs", "Msps", "chunk s", "roll s", "ep s", "compile")
    print(f"{head[0]:60s} " + " ".join(f"{h:>8s}" for h in head[1:]))
    for r in rows:
        print(f"{r['variant'][:60]:60s} {r['num_envs']:8d} {r['sps_all_seeds'] / 1e6:8.2f} "
              f"{r['chunk_s']:8.3f} "
              f"{r.get('rollout_s', float('nan')):8.3f} {r.get('epochs_s', float('nan')):8.3f} "
              f"{r['chunk_compile_plus_run_s'] - r['chunk_s']:8.1f}")


if __name__ == "__main__":
    main()
