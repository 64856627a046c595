"""Transfer to other swarm sizes: ``swarm-bench eval RUN --override n_cats=... n_mice=...``
(swarm_bench.baselines.run.load_policy_at / write_run_eval) runs a run's policy unchanged on
its task at another size when the observation is size-invariant, and refuses with one line
naming the fix when it is not.

The run directories are written the way ``swarm-bench train`` starts a run (prepare_run,
config.json, the seed-vmapped initial TrainState saved as the checkpoint of update 1)
without compiling a training step (half a minute on the CI CPU): transfer reads only the
config and the actor's parameters, whatever their values.
"""

import argparse
import json

import jax
import numpy as np
import pytest

import swarm_bench
import swarm_bench.baselines
from swarm_bench.baselines import run as run_mod
from swarm_bench.baselines.checkpoint import save_checkpoint
from swarm_bench.baselines.train import seed_keys, vmapped_init
from swarm_bench.baselines.transfer import check_transfer
from swarm_bench.cli import eval as eval_cli
from swarm_bench.core.io import atomic_write_text

TINY = {"num_envs": 2, "num_steps": 4, "num_minibatches": 1, "update_epochs": 1, "hidden_size": 8,
        "hidden_layers": 1}
#: A small local-observation swarm (auto search: dense below 128 x 128 pairs, a small program).
#: No agent_id key: the swarm's default (baselines.config.task_defaults) must allow transfer.
LOCAL = {"n_cats": 4, "n_mice": 2, "max_steps": 6, "neighbour_search": "auto"}


def _args(*argv):
    p = argparse.ArgumentParser()
    eval_cli.add_arguments(p)
    return p.parse_args([str(a) for a in argv])


def _make_run(path, task, overrides, checkpoint=True):
    """A run directory as train writes it before its first chunk, plus a checkpoint and an
    eval.json of its own (which transfer must leave alone)."""
    run_dir, run_cfg, _, setup = run_mod.prepare_run(task, {**overrides, **TINY}, seeds=(0,), total_steps=8,
                                                     eval_episodes=2, out=path)
    run_dir.mkdir(parents=True)
    atomic_write_text(run_dir / "config.json", json.dumps(run_cfg, indent=1) + "\n")
    if checkpoint:
        state = jax.device_get(vmapped_init(setup, seed_keys(run_cfg["seeds"])))
        save_checkpoint(run_dir / "checkpoints", state, run_mod.checkpoint_meta(run_cfg, 1))
    atomic_write_text(run_dir / "eval.json", '{"the run\'s own": "evaluations"}\n')
    return run_dir


@pytest.fixture(scope="module")
def local_run(tmp_path_factory):
    return _make_run(tmp_path_factory.mktemp("transfer") / "swarm", "catmouse-swarm", LOCAL)


def test_local_policy_runs_unchanged_at_a_larger_swarm(local_run, capsys):
    # Trained with the defaults: catmouse-swarm's observation is size-invariant, so no agent id.
    assert json.loads((local_run / "config.json").read_text())["algo_config"]["agent_id"] is False
    own = (local_run / "eval.json").read_bytes()
    rc = eval_cli.run(_args(local_run, "--override", "n_cats=24", "n_mice=12", "--episodes", 3,
                            "--n-boot", 20))
    assert rc == 0
    path = local_run / "transfer_n_cats24_n_mice12_3ep_key0" / "eval.json"
    assert str(path) in capsys.readouterr().out
    assert (local_run / "eval.json").read_bytes() == own          # the run's own file untouched
    obj = json.loads(path.read_text())
    meta = obj["metadata"]
    big = swarm_bench.make("catmouse-swarm", **{**LOCAL, "n_cats": 24, "n_mice": 12})
    assert meta["config_hash"] == big.config_hash and meta["n_agents"] == 24
    assert meta["task_config"]["n_cats"] == 24
    assert meta["task_config"]["arena_size"] == pytest.approx(big.cfg.side())
    assert meta["transfer"]["overrides"] == {"n_cats": 24, "n_mice": 12}
    assert meta["transfer"]["trained_task_overrides"]["n_cats"] == 4
    final = obj["swarm-bench"]["catmouse-swarm-v0"]["ippo"]["run_0"]["absolute_metrics"]
    assert len(final["team_return"]) == 3 and "return_agent_23" in final and "return_agent_24" not in final
    # Each episode's team return is the sum of the 24 cats' returns (every cat acted).
    per_agent = np.array([final[f"return_agent_{i}"] for i in range(24)])
    np.testing.assert_allclose(per_agent.sum(0), final["team_return"], rtol=1e-5)

    # The trained parameters, untouched, act at the new size exactly as the run's own
    # actor (shared parameters, no id: the same network on 24 rows of observations).
    env, act, params, step = run_mod.load_policy_at(local_run, {"n_cats": 24, "n_mice": 12})
    small_env, small_act, small_params, small_step = swarm_bench.baselines.load_policy(local_run)
    assert env.num_agents == 24 and small_env.num_agents == 4 and step == small_step
    assert jax.tree.all(jax.tree.map(np.array_equal, params, small_params))
    state, ts = jax.jit(env.reset)(jax.random.key(3))
    gs = env.global_state(state)
    a = act(params[0], ts.obs, gs, jax.random.key(0))
    assert a.shape == (24, 2)
    np.testing.assert_array_equal(a, small_act(small_params[0], ts.obs, gs, jax.random.key(0)))
    assert float(np.abs(np.asarray(a)).max()) > 0                # a real network output, not zeros


def test_override_eval_refuses_the_run_dir_as_out(local_run):
    with pytest.raises(ValueError, match="--out .* is the run itself.*transfer_n_cats8"):
        eval_cli.run(_args(local_run, "--override", "n_cats=8", "--out", local_run))


@pytest.mark.parametrize("override, match", [
    ("bogus_key=1", "unknown key 'bogus_key'"),
    ("n_cats=5000", "n_cats"),                                         # beyond the task's limit
    ("k_neighbours=2", "observation from 44 to 24 floats.*keep k_neighbours"),
    ("action_mode=heading", "action space"),
])
def test_override_eval_bad_settings(local_run, override, match):
    with pytest.raises(ValueError, match=match):
        run_mod.write_run_eval(local_run, episodes=2, overrides=dict([override.split("=")]))


def test_override_eval_reads_config_json_once(local_run, monkeypatch):
    """eval --override reads the run's config.json once and hands it down (issue 35: it was read
    by the override typing, the evaluation and the transfer loader in turn)."""
    from pathlib import Path

    from swarm_bench.core import bounded

    reads = []
    real, real_bounded = Path.read_text, bounded.read_text_bounded
    monkeypatch.setattr(Path, "read_text",
                        lambda self, *a, **k: (reads.append(self.name), real(self, *a, **k))[1])
    # read_run_config reads through the bounded reader (issue 33): count those reads too.
    monkeypatch.setattr(bounded, "read_text_bounded",
                        lambda path, limit: (reads.append(Path(path).name), real_bounded(path, limit))[1])
    # refused after the run is built, before any episode
    with pytest.raises(ValueError, match="action space"):
        run_mod.write_run_eval(local_run, episodes=2, overrides={"action_mode": "heading"})
    assert reads.count("config.json") == 1, reads


def test_a_new_run_resolves_its_task_once(tmp_path, monkeypatch):
    """prepare_run -> split_overrides -> new_run -> make_run_config used to enter registry.resolve
    three times."""
    from swarm_bench import registry
    from swarm_bench.baselines import create_run

    calls = []
    real = registry.resolve
    counting = lambda task_id: (calls.append(task_id), real(task_id))[1]
    monkeypatch.setattr(registry, "resolve", counting)
    monkeypatch.setattr(create_run, "resolve", counting)
    create_run.prepare_run("catmouse-swarm", {**LOCAL, **TINY}, seeds=(0,), total_steps=8, eval_episodes=0,
                           out=tmp_path / "r")
    assert calls == ["catmouse-swarm"]


def test_override_eval_refuses_size_dependent_policies(tmp_path):
    dense = _make_run(tmp_path / "dense", "catmouse-continuous-v0", {"n_cats": 2, "n_mice": 1},
                      checkpoint=False)
    with pytest.raises(ValueError) as err:
        eval_cli.run(_args(dense, "--override", "n_cats=3"))
    msg = str(err.value)
    assert "\n" not in msg and "obs=dense" in msg and "depends on the number of agents" in msg
    assert "n_cats 2 -> 3" in msg and "obs=local agent_id=false" in msg   # the fix, id included
    with_id = _make_run(tmp_path / "id", "catmouse-swarm", {**LOCAL, "agent_id": True}, checkpoint=False)
    with pytest.raises(ValueError, match=r"one-hot agent id of 4 entries .* train with agent_id=false"):
        eval_cli.run(_args(with_id, "--override", "n_cats=8", "n_mice=4"))
    # Settings that keep the sizes are fine for a dense run (only the size is refused).
    check_transfer("r", "catmouse-continuous-v0", *_envs(dense, {"max_steps": 7}))


def _envs(run_dir, overrides):
    cfg = run_mod.read_run_config(run_dir)
    env, setup = run_mod.build_from_config(cfg)
    target = swarm_bench.make(cfg["task_id"], **{**cfg["task_overrides"], **overrides})
    return env, target, setup


def test_summary_table_leaves_a_swarms_per_agent_rows_out():
    n = {"n_seeds": 1, "n_episodes": 3, "mean": 1.0, "iqm": 1.0, "ci95": [0.0, 2.0]}
    few = {"team_return": n, **{f"return_agent_{i}": n for i in range(3)}}
    many = {"team_return": n, **{f"return_agent_{i}": n for i in range(40)}}
    assert sum(line.startswith("return_agent_") for line in eval_cli.format_summary(few).splitlines()) == 3
    text = eval_cli.format_summary(many)
    assert "return_agent_0 " not in text and "team_return" in text and "40 agents: in eval.json" in text
