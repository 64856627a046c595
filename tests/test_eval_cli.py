"""Tests of ``swarm-bench eval`` (swarm_bench.cli.eval over swarm_bench.baselines.run_eval.write_run_eval
and swarm_bench.evaluation.evaluate_scripted).

The run-directory form is tested with a fake ``swarm_bench.baselines.load_policy``
(monkeypatched), so these tests do not depend on training.
"""

import argparse
import json

import jax.numpy as jnp
import numpy as np
import pytest

import swarm_bench
import swarm_bench.baselines
import swarm_bench.policies
from swarm_bench import evaluation
from swarm_bench.baselines.run_dir import RUN_FORMAT
from swarm_bench.cli import eval as eval_cli


def _args(*argv):
    p = argparse.ArgumentParser()
    eval_cli.add_arguments(p)
    return p.parse_args(list(argv))


def test_scripted_policy_writes_eval_json(tmp_path, capsys):
    out = tmp_path / "greedy"
    rc = eval_cli.run(_args("catmouse-grid-v0", "max_steps=15", "n_mice=3", "--policy", "greedy",
                            "--episodes", "8", "--seeds", "2", "--eval-seed", "4", "--n-boot", "100",
                            "--out", str(out)))
    assert rc == 0
    obj = json.loads((out / "eval.json").read_text())
    env = swarm_bench.make("catmouse-grid-v0", max_steps=15, n_mice=3)
    meta = obj["metadata"]
    assert meta["task_id"] == "catmouse-grid-v0" and meta["algo"] == "greedy"
    assert meta["config_hash"] == env.config_hash
    assert meta["task_config"]["n_mice"] == 3 and meta["episodes"] == 8 and meta["eval_seed"] == 4
    assert meta["eval_key_sets"] == {"run_0": 4, "run_1": 5}
    runs = obj["swarm-bench"]["catmouse-grid-v0"]["greedy"]
    assert sorted(runs) == ["run_0", "run_1"]
    assert runs["run_0"]["step_0"]["step_count"] == 0
    assert len(runs["run_1"]["absolute_metrics"]["team_return"]) == 8
    # run_1 is exactly evaluation key set 5.
    greedy = swarm_bench.policies.greedy_policy(env)
    direct = evaluation.evaluate(env, greedy, None, evaluation.eval_keys(5, 8))
    np.testing.assert_allclose(runs["run_1"]["absolute_metrics"]["catch_rate"], direct["catch_rate"])
    s = obj["summary"]["team_return"]
    assert s["n_seeds"] == 2 and s["n_episodes"] == 16
    assert s["ci95"][0] <= s["mean"] <= s["ci95"][1]
    pooled = [x for r in ("run_0", "run_1") for x in runs[r]["absolute_metrics"]["team_return"]]
    assert s["mean"] == pytest.approx(np.mean(pooled))
    text = capsys.readouterr().out
    assert "team_return" in text and "95% CI" in text and "IQM" in text and str(out / "eval.json") in text


def _fake_load_policy(env):
    """A load_policy returning a constant-action policy whose action is the params."""

    def act_fn(params, obs, global_state, key):
        return jnp.full((env.num_agents,), params, jnp.int32)

    def load_policy(run_dir):
        return env, act_fn, {0: jnp.int32(0), 3: jnp.int32(5)}, 1234

    return load_policy


def _fake_run_config(env):
    """A config.json with every key a run's readers check (the policy itself is faked)."""
    return {"format": RUN_FORMAT, "algo": "fake-algo", "task_id": "catmouse-grid-v0",
            "task_config_hash": env.config_hash, "task_overrides": {"max_steps": 12}, "belief": False,
            "algo_config": {}, "seeds": [0, 3], "total_steps": 1234, "num_updates": 1,
            "steps_per_update": 1234, "eval_every": 1234, "eval_episodes": 6, "eval_seed": 0}


def test_run_dir_eval(tmp_path, monkeypatch, capsys):
    env = swarm_bench.make("catmouse-grid-v0", max_steps=12)
    monkeypatch.setattr(swarm_bench.baselines, "load_policy", _fake_load_policy(env), raising=False)
    run_dir = tmp_path / "run"
    run_dir.mkdir()
    (run_dir / "config.json").write_text(json.dumps(_fake_run_config(env)))
    # An eval.json as training writes it: step 500 is kept, the stale step 1234 replaced.
    fake = {"team_return": [1.0] * 6, "catch_rate": [0.5] * 6}
    evaluation.write_eval_json(str(run_dir / "eval.json"), "swarm-bench", "catmouse-grid-v0", "fake-algo",
                               {s: {500: fake, 1234: fake} for s in (0, 3)},
                               {"config_hash": env.config_hash, "episodes": 6, "eval_seed": 0}, n_boot=10)
    assert eval_cli.run(_args(str(run_dir), "--episodes", "6", "--n-boot", "50")) == 0
    obj = json.loads((run_dir / "eval.json").read_text())
    runs = obj["swarm-bench"]["catmouse-grid-v0"]["fake-algo"]
    assert sorted(runs) == ["run_0", "run_3"]
    assert sorted(runs["run_3"]) == ["absolute_metrics", "step_1234", "step_500"]
    assert runs["run_3"]["step_500"] == {"step_count": 500, **fake}
    assert runs["run_3"]["step_1234"]["step_count"] == 1234
    assert obj["metadata"]["trained_steps"] == 1234 and obj["metadata"]["seeds"] == [0, 3]
    # Seed 0 plays constant action 0, seed 3 action 5, on the same evaluation keys.
    stay = evaluation.evaluate(env, lambda p, o, g, k: jnp.zeros((2,), jnp.int32), None,
                               evaluation.eval_keys(0, 6))
    np.testing.assert_allclose(runs["run_0"]["absolute_metrics"]["team_return"], stay["team_return"])
    np.testing.assert_allclose(runs["run_0"]["step_1234"]["team_return"], stay["team_return"])
    assert runs["run_0"]["absolute_metrics"] != runs["run_3"]["absolute_metrics"]
    assert obj["summary"]["team_return"]["n_episodes"] == 12
    assert "team_return" in capsys.readouterr().out
    # Earlier steps made differently (other episode count / key set) are dropped.
    path = str(run_dir / "eval.json")
    same = (6, 0, 0.99)  # episodes, eval seed, gamma
    assert sorted(evaluation.earlier_steps(path, "catmouse-grid-v0", "fake-algo", env.config_hash,
                                           *same)[3]) == [500, 1234]
    for other in ((7, 0, 0.99), (6, 1, 0.99)):
        assert evaluation.earlier_steps(path, "catmouse-grid-v0", "fake-algo", env.config_hash, *other) == {}
    assert evaluation.earlier_steps(path, "catmouse-grid-v0", "fake-algo", "otherhash", *same) == {}


@pytest.mark.parametrize("argv, match", [
    (("/nonexistent/run",), "not a directory"),
    (("{tmp}",), "no config.json"),
    (("{tmp}", "grid_size=5"), "only accepted with --policy"),
    (("no-such-task-v0", "--policy", "greedy", "--out", "{tmp}"), "unknown task"),
    (("catmouse-grid-v0", "--policy", "smart", "--out", "{tmp}"), "unknown policy"),
    (("catmouse-grid-v0", "--policy", "greedy"), "--out"),
    (("catmouse-grid-v0", "grid_size=1", "--policy", "greedy", "--out", "{tmp}"), "grid_size"),
    (("catmouse-grid-v0", "bogus", "--policy", "greedy", "--out", "{tmp}"), "key=value"),
    (("catmouse-grid-v0", "--policy", "greedy", "--episodes", "0", "--out", "{tmp}"), "--episodes"),
    (("catmouse-grid-v0", "--policy", "greedy", "--seeds", "0", "--out", "{tmp}"), "--seeds"),
])
def test_bad_input_raises_value_error(tmp_path, argv, match):
    argv = [a.replace("{tmp}", str(tmp_path)) for a in argv]
    with pytest.raises(ValueError, match=match):
        eval_cli.run(_args(*argv))


def test_bad_config_json(tmp_path):
    (tmp_path / "config.json").write_text("{not json")
    with pytest.raises(ValueError, match="not valid JSON"):
        eval_cli.run(_args(str(tmp_path)))


def test_format_summary():
    n = {"n_seeds": 2, "n_episodes": 20}
    summary = {"catch_rate": {"mean": 0.5, "iqm": 0.25, "ci95": [0.1, 0.9], **n},
               "team_return": {"mean": -3.0, "iqm": -2.0, "ci95": [-4.0, -1.0], **n}}
    lines = eval_cli.format_summary(summary).splitlines()
    assert lines[0].split()[:3] == ["metric", "mean", "IQM"]
    assert lines[2].startswith("team_return") and "[-4, -1]" in lines[2] and "2 x 10" in lines[2]
    assert lines[3].startswith("catch_rate")


def test_main_exit_code_and_message(tmp_path, capsys):
    from swarm_bench.cli import main

    assert main(["eval", str(tmp_path / "missing")]) == 2
    err = capsys.readouterr().err
    assert err.startswith("swarm-bench eval: error:") and "not a directory" in err
    assert main(["eval", "catmouse-grid-v0", "--policy", "smart", "--out", str(tmp_path)]) == 2
    assert "unknown policy" in capsys.readouterr().err
