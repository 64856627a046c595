"""A run compiles its training chunk once, also when chunk_updates does not divide its updates."""

from __future__ import annotations

import hashlib
import json

import jax
import numpy as np

import swarm_bench
from swarm_bench.baselines import train as T
from swarm_bench.baselines.config import algo_config
from swarm_bench.baselines.driver import start_run
from swarm_bench.baselines.run import new_run

TINY = {"num_envs": 8, "num_steps": 8, "hidden_size": 16, "num_minibatches": 2, "update_epochs": 1}


def digest(tree) -> str:
    h = hashlib.sha256()
    for leaf in jax.tree.leaves(jax.device_get(tree)):
        if jax.dtypes.issubdtype(leaf.dtype, jax.dtypes.prng_key):
            leaf = jax.random.key_data(leaf)
        h.update(np.asarray(leaf).tobytes())
    return h.hexdigest()


def test_padded_chunks_give_the_bits_of_plain_chunks():
    env = swarm_bench.make("catmouse-grid")
    cfg = algo_config("ippo", TINY)
    setup = T.make_setup(env, "ippo", cfg, 4 * cfg.batch_size)
    s0 = T.vmapped_init(setup, T.seed_keys([0, 1]))
    a, _ = T.vmapped_chunk(setup, s0, 2)
    a, ma = T.vmapped_chunk(setup, a, 2)
    b, _ = T.vmapped_chunk(setup, s0, 3, active=3)
    b, mb = T.vmapped_chunk(setup, b, 3, active=1)  # the same program, two updates skipped
    assert digest(a) == digest(b)  # params, optimiser, env states and keys
    assert int(np.asarray(b.update)[0]) == 4
    for k in ("loss", "team_return", "episode_return_all"):
        np.testing.assert_array_equal(np.asarray(ma[k])[:, 1:], np.asarray(mb[k])[:, :1])
    assert np.all(np.asarray(mb["loss"])[:, 1:] == 0)  # skipped updates report zeros


def test_a_run_with_a_short_last_chunk_compiles_one_chunk_program(tmp_path):
    run_cfg, env, setup = new_run("catmouse-grid", {}, "ippo", {**TINY, "chunk_updates": 2}, [0],
                                  3 * 64, eval_episodes=0)
    assert setup.num_updates == 3  # chunks of 2 and 1 updates
    before = set(T._JITTED)
    start_run(tmp_path / "run", run_cfg, env, setup, progress=False, log=lambda msg: None)
    chunk_programs = [k for k in set(T._JITTED) - before if k[1] in ("chunk", "padded")]
    assert chunk_programs == [(T.fingerprint(setup), "padded", 2)]
    rows = [json.loads(x) for x in (tmp_path / "run" / "metrics.jsonl").read_text().splitlines()]
    assert [r["update"] for r in rows] == [2, 3]
    episodes = [json.loads(x) for x in (tmp_path / "run" / "train_episodes.jsonl").read_text().splitlines()]
    assert [len(e["team_return"][0]) for e in episodes] == [r["episodes"][0] for r in rows]
