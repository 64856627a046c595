"""Data-parallel training on 4 simulated CPU devices equals the 1-device run.

JAX fixes its device count when it starts, so the 4-device checks run in a subprocess
with ``XLA_FLAGS=--xla_force_host_platform_device_count=4`` set before JAX is imported.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import textwrap

import pytest

from swarm_bench.baselines.parallel import make_placement

SCRIPT = textwrap.dedent(r"""
    import json, sys
    import jax, jax.numpy as jnp, numpy as np
    import swarm_bench
    from swarm_bench.baselines import train as T
    from swarm_bench.baselines.config import algo_config
    from swarm_bench.baselines import load_policy
    from swarm_bench.baselines.parallel import make_placement
    from swarm_bench.cli import main

    assert len(jax.devices()) == 4, jax.devices()
    out = {}
    for algo in ("ippo",):
        env = swarm_bench.make("catmouse-grid")
        cfg = algo_config(algo, {"num_envs": 8, "num_steps": 8, "num_minibatches": 2, "update_epochs": 2})
        base = T.make_setup(env, algo, cfg, total_steps=3 * cfg.batch_size)
        keys = T.seed_keys([0, 1])
        runs = {}
        for name, placement in [("one", None), ("envs", make_placement(4, "envs", 8, 2)),
                                ("seeds2", make_placement(2, "seeds", 8, 2))]:
            setup = T.with_placement(base, placement)
            state = T.vmapped_init(setup, keys)
            state, metrics = T.vmapped_chunk(setup, state, 3)
            runs[name] = (state, metrics)
        one, envs, seeds2 = runs["one"][0], runs["envs"][0], runs["seeds2"][0]
        leaf = jax.tree.leaves(envs.params)[0]
        obs = envs.env.obs
        res = {
            # Parameters are replicated: every device holds identical copies.
            "params_replicated": all(
                all(np.array_equal(np.asarray(s.data), np.asarray(x.addressable_shards[0].data))
                    for s in x.addressable_shards) and x.sharding.is_fully_replicated
                for x in jax.tree.leaves(envs.params)),
            "param_devices": len(leaf.sharding.device_set),
            # The env batch is split: each device holds 8 / 4 = 2 envs of each seed.
            "obs_shard_shape": list(obs.addressable_shards[0].data.shape),
            "obs_devices": len(obs.sharding.device_set),
            "max_diff_envs": max(float(jnp.max(jnp.abs(a - b))) for a, b in
                                 zip(jax.tree.leaves(one.params), jax.tree.leaves(envs.params))),
            "max_diff_seeds": max(float(jnp.max(jnp.abs(a - b))) for a, b in
                                  zip(jax.tree.leaves(one.params), jax.tree.leaves(seeds2.params))),
            "moved": max(float(jnp.max(jnp.abs(a - b))) for a, b in
                         zip(jax.tree.leaves(one.params),
                             jax.tree.leaves(T.vmapped_init(base, keys).params))),
            "loss_diff": float(jnp.max(jnp.abs(runs["one"][1]["loss"] - runs["envs"][1]["loss"]))),
        }
        out[algo] = res
    # The CLI end to end with the same config: --devices 4 trains what the 1-device run trained.
    d = sys.argv[1] + "/run4"
    rc = main(["train", "catmouse-grid", "num_envs=8", "num_steps=8", "num_minibatches=2", "update_epochs=2",
               "--steps", "192", "--seeds", "2", "--devices", "4", "--eval-episodes", "0", "--no-progress",
               "--out", d])
    assert rc == 0
    _, _, params, _ = load_policy(d)
    out["cli"] = {
        "placement": json.load(open(d + "/config.json"))["placement"],
        "max_diff": max(float(jnp.max(jnp.abs(a - b[i]))) for i in (0, 1) for a, b in
                        zip(jax.tree.leaves(params[i]), jax.tree.leaves(one.params))),
    }
    print("RESULT" + json.dumps(out))
""")


@pytest.fixture(scope="module")
def four_device_result(tmp_path_factory):
    env = dict(os.environ, JAX_PLATFORMS="cpu",
               XLA_FLAGS=(os.environ.get("XLA_FLAGS", "")
                          + " --xla_force_host_platform_device_count=4"
                          # Halves the compile time that dominates this tiny run; every number
                          # compared below comes from programs compiled the same way.
                          + " --xla_backend_optimization_level=0").strip())
    out = tmp_path_factory.mktemp("parallel")
    proc = subprocess.run([sys.executable, "-c", SCRIPT, str(out)], env=env, capture_output=True, text=True,
                          timeout=900)
    assert proc.returncode == 0, proc.stderr[-4000:]
    line = [x for x in proc.stdout.splitlines() if x.startswith("RESULT")][-1]
    return json.loads(line[len("RESULT"):])


def test_four_devices_match_one_device(four_device_result):
    r = four_device_result["ippo"]
    # Training moved the parameters, so equality below is not trivial ...
    assert r["moved"] > 1e-3
    # ... and the 4-device run (env batch split, gradients all-reduced) and the 2-device
    # seed split agree with the 1-device run up to float32 reassociation.
    assert r["max_diff_envs"] < 1e-5
    assert r["max_diff_seeds"] < 1e-5
    assert r["loss_diff"] < 1e-4


def test_four_devices_replicate_params_and_split_envs(four_device_result):
    r = four_device_result["ippo"]
    assert r["params_replicated"]
    assert r["param_devices"] == 4
    assert r["obs_devices"] == 4
    assert r["obs_shard_shape"][:2] == [2, 2]  # [seeds, envs / 4, ...] per device


def test_cli_devices_flag_same_result(four_device_result):
    cli = four_device_result["cli"]
    assert cli["placement"] == {"devices": 4, "split": "envs", "processes": 1}
    # The checkpoint of `swarm-bench train --devices 4` holds the 1-device run's parameters.
    assert cli["max_diff"] < 1e-5


def test_placement_rejects_bad_requests():
    with pytest.raises(ValueError, match="more devices"):
        make_placement(64)
    with pytest.raises(ValueError, match="--devices must be >= 1"):
        make_placement(0)
    with pytest.raises(ValueError, match="unknown split"):
        make_placement(1, "agents")
    # One device and one process: the plain single-device path (no mesh).
    assert make_placement(1).mesh is None
