"""``swarm-bench bench``: table and JSON fields, clean errors (tiny sizes only)."""

from __future__ import annotations

import json

import pytest

from swarm_bench.benchmarks import throughput
from swarm_bench.cli import main

FIELDS = {"task", "config_hash", "batch", "steps", "repeats", "num_agents", "compile_s", "best_s",
          "env_steps_per_s", "agent_steps_per_s", "device", "jax_version", "overrides"}


def test_bench_cli_table_and_json(tmp_path, capsys):
    out = tmp_path / "sub" / "bench.json"
    # Overrides follow the task id (argparse cannot take positionals after options here).
    rc = main(["bench", "lumberjacks-grid", "n_agents=3", "n_trees=4", "--batch", "1,8", "--steps", "5",
               "--repeats", "1", "--json", str(out)])
    assert rc == 0
    text = capsys.readouterr().out
    assert "env-steps/s" in text and "agent-steps/s" in text and "compile s" in text
    assert "jax " in text and "device " in text
    rows = [line.split() for line in text.splitlines() if line.strip()[:1].isdigit()]
    assert [r[0] for r in rows] == ["1", "8"]
    data = json.loads(out.read_text())
    assert data["task"] == "lumberjacks-grid-v0" and "bench lumberjacks-grid n_agents=3" in data["command"]
    assert {"device", "jax_version", "date", "results"} <= set(data)
    assert [p.name for p in out.parent.iterdir()] == ["bench.json"]  # no temporary file left
    res = data["results"]
    assert [r["batch"] for r in res] == [1, 8]
    for r in res:
        assert FIELDS <= set(r)
        assert r["num_agents"] == 3 and r["steps"] == 5
        assert r["overrides"] == {"n_agents": "3", "n_trees": "4"}
        assert r["best_s"] > 0 and r["compile_s"] > 0
        assert r["env_steps_per_s"] == pytest.approx(r["batch"] * 5 / r["best_s"])
        assert r["agent_steps_per_s"] == pytest.approx(3 * r["env_steps_per_s"])
        assert r["checksum_finite"]


@pytest.mark.parametrize("argv, words", [
    (["bench", "no-such-task", "--batch", "1"], ["unknown task", "no-such-task"]),
    (["bench", "lumberjacks-grid", "n_tress=3", "--batch", "1"], ["unknown key", "n_tress", "n_trees"]),
    (["bench", "lumberjacks-grid", "n_trees=99", "--batch", "1"], ["n_trees"]),
    (["bench", "lumberjacks-grid", "n_trees", "--batch", "1"], ["key=value"]),
    (["bench", "lumberjacks-grid", "--batch", "1,x"], ["--batch", "'x'"]),
    (["bench", "lumberjacks-grid", "--batch", "0"], ["--batch", ">= 1"]),
    (["bench", "lumberjacks-grid", "--batch", "1", "--steps", "0"], ["steps"]),
])
def test_bench_cli_errors(argv, words, capsys):
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert "swarm-bench bench: error:" in err
    for w in words:
        assert w in err


def test_bench_task_function():
    res = throughput.bench_task("lumberjacks-grid-v0", [2], steps=3, repeats=1)
    assert len(res) == 1 and res[0]["batch"] == 2 and res[0]["num_agents"] == 2
    assert res[0]["env_steps_per_s"] > 0
    assert throughput.parse_batches(" 1, 64 ,1024") == [1, 64, 1024]


def test_every_benchmark_harness_imports():
    # The harnesses run only by hand (python -m ...) or on a GPU: importing each one here
    # catches a move or rename that would break their imports.
    import importlib
    import pkgutil

    import swarm_bench.benchmarks as benchmarks

    names = [m.name for m in pkgutil.iter_modules(benchmarks.__path__)]
    assert {"throughput", "adapters", "bench_vs_mpe", "bench_v1"} <= set(names)
    for name in names:
        mod = importlib.import_module(f"swarm_bench.benchmarks.{name}")
        assert mod.__doc__, name


def test_trainer_harness_times_a_chunk_and_its_phases(tmp_path, capsys, monkeypatch):
    import json

    from swarm_bench.baselines import train as T
    from swarm_bench.benchmarks.trainer import main

    # The harness swaps train.rollout (x.deferred) and clears the chunk cache to time the
    # compilation: both are put back afterwards, so the later tests of this worker train with
    # the per-step rollout and keep the programs they share.
    monkeypatch.setattr(T, "rollout", T.rollout)
    monkeypatch.setattr(T, "_JITTED", dict(T._JITTED))

    out = tmp_path / "trainer.json"
    tiny = "num_envs=4;num_steps=4;num_minibatches=1;update_epochs=1;hidden_layers=1;hidden_size=8"
    main(["--variants", f"catmouse-grid/ippo:{tiny};x.deferred=true", "--seeds", "2", "--chunk", "2",
          "--out", str(out)])
    (row,) = json.loads(out.read_text())["rows"]
    assert row["deferred_values"] is True and row["num_envs"] == 4 and row["seeds"] == 2
    # 2 updates x 4 envs x 4 steps x 2 seeds in the steady chunk time.
    assert row["sps_all_seeds"] == pytest.approx(64 / row["chunk_s"])
    assert 0 < row["rollout_s"] and 0 < row["epochs_s"] and row["chunk_compile_plus_run_s"] > row["chunk_s"]
    assert "catmouse-grid/ippo" in capsys.readouterr().out
    # The deferred rollout came through the run's Setup: no module global was patched, so
    # every later training in this process still runs the per-step rollout.
    from swarm_bench.baselines import rollout as R
    from swarm_bench.baselines import train as T

    assert T.rollout is R.rollout
