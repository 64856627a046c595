"""``swarm-bench train``: run directory, override validation, kill + resume, load_policy."""

from __future__ import annotations

import json
import math
import os
import signal
import subprocess
import sys
import threading
import time

import jax
import numpy as np
import pytest

from swarm_bench import cli, evaluation
from swarm_bench.baselines import load_policy
from swarm_bench.baselines.checkpoint import list_checkpoints
from swarm_bench.baselines.run import split_overrides

TINY = ["num_envs=8", "num_steps=8", "num_minibatches=2", "update_epochs=1", "hidden_size=16",
        "chunk_updates=1"]
UPDATES = 12
STEPS = UPDATES * 64
ARGS = ["train", "catmouse-grid", *TINY, "--seeds", "2", "--steps", str(STEPS), "--eval-every", "128",
        "--eval-episodes", "4", "--no-progress"]


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    """An uninterrupted run (in-process) and a run killed in a subprocess, then resumed."""
    root = tmp_path_factory.mktemp("runs")
    full, killed = root / "full", root / "killed"
    env = dict(os.environ, JAX_PLATFORMS="cpu")
    proc = subprocess.Popen([sys.executable, "-m", "swarm_bench.cli", *ARGS, "--out", str(killed)],
                            env=env, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    seen: dict[str, int] = {}

    def kill_after_first_checkpoint():
        while proc.poll() is None:
            ckpts = list_checkpoints(killed / "checkpoints")
            if ckpts:
                proc.send_signal(signal.SIGKILL)
                seen["ckpts"] = len(ckpts)
                break
            time.sleep(0.01)
        proc.wait()

    watcher = threading.Thread(target=kill_after_first_checkpoint)
    watcher.start()
    assert cli.main([*ARGS, "--out", str(full)]) == 0  # compiles meanwhile
    watcher.join(timeout=600)
    err = proc.stderr.read().decode()
    assert proc.returncode == -signal.SIGKILL, f"subprocess was not killed mid-run: {proc.returncode} {err}"
    left = list_checkpoints(killed / "checkpoints")
    assert left and int(left[-1].stem.split("_")[1]) < UPDATES
    assert cli.main(["train", "--resume", str(killed), "--no-progress"]) == 0
    return full, killed


def test_resumed_run_reaches_the_same_final_state(runs):
    full, killed = runs
    a, b = list_checkpoints(full / "checkpoints")[-1], list_checkpoints(killed / "checkpoints")[-1]
    assert a.name == b.name == f"ckpt_{UPDATES:08d}.msgpack"
    assert a.read_bytes() == b.read_bytes()  # params, optimiser, env states, keys: all equal
    rows_a = [json.loads(x) for x in (full / "metrics.jsonl").read_text().splitlines()]
    rows_b = [json.loads(x) for x in (killed / "metrics.jsonl").read_text().splitlines()]
    assert [r["update"] for r in rows_a] == [r["update"] for r in rows_b] == list(range(1, UPDATES + 1))
    assert [r["loss"] for r in rows_a] == [r["loss"] for r in rows_b]
    ev_a, ev_b = json.loads((full / "eval.json").read_text()), json.loads((killed / "eval.json").read_text())
    assert ev_a["swarm-bench"] == ev_b["swarm-bench"]


def test_run_directory_contents(runs):
    full, _ = runs
    for name in ("config.json", "metrics.jsonl", "eval.json", "learning_curve.png"):
        assert (full / name).is_file(), name
    cfg = json.loads((full / "config.json").read_text())
    assert cfg["task_id"] == "catmouse-grid-v0" and cfg["algo"] == "ippo" and cfg["seeds"] == [0, 1]
    assert cfg["algo_config"]["num_envs"] == 8 and cfg["algo_config"]["ent_coef"] == 0.1
    assert cfg["task_params"]["n_cats"] == 2 and len(cfg["task_config_hash"]) == 12
    assert {"jax", "flax", "optax", "swarm_bench"} <= set(cfg["versions"]) and cfg["device"]
    row = json.loads((full / "metrics.jsonl").read_text().splitlines()[-1])
    assert row["env_steps"] == STEPS and len(row["loss"]) == 2
    assert all(math.isfinite(v) for v in row["loss"] + row["entropy"] + row["value_loss"])
    ev = json.loads((full / "eval.json").read_text())
    runs_ = ev["swarm-bench"]["catmouse-grid-v0"]["ippo"]
    assert set(runs_) == {"run_0", "run_1"}
    steps = sorted(k for k in runs_["run_0"] if k.startswith("step_"))
    assert steps == sorted(f"step_{s}" for s in range(128, STEPS + 1, 128))
    assert len(runs_["run_0"][f"step_{STEPS}"]["team_return"]) == 4
    assert "team_return" in ev["summary"]
    assert len(list_checkpoints(full / "checkpoints")) <= 3  # older ones are pruned


def test_load_policy_reproduces_the_train_time_evaluation(runs, tmp_path):
    full, _ = runs
    env, act_fn, params, step = load_policy(full)
    assert step == STEPS and sorted(params) == [0, 1]
    res = evaluation.evaluate(env, act_fn, params[1], evaluation.eval_keys(0, 4))
    ev = json.loads((full / "eval.json").read_text())
    logged = ev["swarm-bench"]["catmouse-grid-v0"]["ippo"]["run_1"][f"step_{STEPS}"]["team_return"]
    np.testing.assert_allclose(res["team_return"], logged, rtol=1e-6)
    # A corrupt latest checkpoint is a clear error, not garbage parameters.
    bad = tmp_path / "bad"
    (bad / "checkpoints").mkdir(parents=True)
    (bad / "config.json").write_text((full / "config.json").read_text())
    (bad / "checkpoints" / f"ckpt_{UPDATES:08d}.msgpack").write_bytes(b"\x93garbage")
    with pytest.raises(ValueError, match="checkpoint"):
        load_policy(bad)
    (bad / "checkpoints" / f"ckpt_{UPDATES:08d}.msgpack").unlink()
    with pytest.raises(ValueError, match="no checkpoint"):
        load_policy(bad)


def test_override_routing_and_errors(capsys, tmp_path):
    task, algo = split_overrides("catmouse-grid", {"n_cats": "3", "lr": "1e-3", "task.n_mice": "2"}, "ippo")
    assert task == {"n_cats": "3", "n_mice": "2"} and algo == {"lr": "1e-3"}
    with pytest.raises(ValueError) as exc:
        split_overrides("catmouse-grid", {"bogus": "1"}, "ippo")
    msg = str(exc.value)
    assert "bogus" in msg and "Task keys" in msg and "n_cats" in msg
    assert "Algorithm keys" in msg and "lr" in msg
    out = str(tmp_path / "x")
    assert cli.main(["train", "catmouse-grid", "lr=abc", "--out", out]) == 2
    assert "lr" in capsys.readouterr().err
    assert cli.main(["train", "catmouse-grid", "n_cats=0", "--out", out]) == 2
    assert "n_cats" in capsys.readouterr().err
    assert cli.main(["train", "catmouse-grid", "--resume", out]) == 2
    assert cli.main(["train", "--resume", out]) == 2  # no such run directory
    assert not os.path.exists(out)


def test_override_errors_show_the_algorithms_own_defaults(capsys):
    """IPPO's TOML sets lr 5e-4 and 8 minibatches: the list of keys must say so, not the
    AlgoConfig class's 3e-4 and 4 (and the task file's max_steps, not the class's)."""
    with pytest.raises(ValueError) as exc:
        split_overrides("catmouse-grid", {"bogus": "1"}, "ippo")
    msg = str(exc.value)
    assert "lr: float in [1e-07, 1.0] (default 0.0005)" in msg
    assert "num_minibatches: int in [1, 1048576] (default 8)" in msg and "(default 0.0003)" not in msg
    assert "max_steps: int in [1, 100000] (default 50)" in msg
    assert cli.main(["train", "catmouse-grid", "--algo", "ippo", "algo.bogus=1", "--out", "/nonexist/x"]) == 2
    err = capsys.readouterr().err
    assert "unknown key 'bogus'" in err and "(default 0.0005)" in err and "(default 8)" in err


def test_failed_start_leaves_no_run_directory(tmp_path, capsys, monkeypatch):
    """A logger extra missing at start-up: the error, and nothing left behind, so the very
    same command works once the extra is there (it used to be refused: config.json owned --out)."""
    out = tmp_path / "run"
    cmd = ["train", "catmouse-grid", *TINY, "--steps", "64", "--eval-episodes", "0", "--no-progress",
           "--logger", "csv,tensorboard", "--out", str(out)]
    monkeypatch.setitem(sys.modules, "tensorboardX", None)  # import tensorboardX raises ImportError
    assert cli.main(cmd) == 2
    assert "needs tensorboardX" in capsys.readouterr().err
    assert not out.exists()
    (tmp_path / "empty").mkdir()  # an empty --out given by the user stays, empty
    assert cli.main([*cmd[:-1], str(tmp_path / "empty")]) == 2
    assert list((tmp_path / "empty").iterdir()) == []
    monkeypatch.undo()
    capsys.readouterr()
    assert cli.main(cmd) == 0 and (out / "config.json").is_file()


def test_ippo_belief_trains_on_the_belief_task(tmp_path):
    out = tmp_path / "belief"
    assert cli.main(["train", "catmouse-grid", *TINY, "--algo", "ippo-belief", "--steps", "128",
                     "--eval-episodes", "0", "--no-progress", "--out", str(out)]) == 0
    cfg = json.loads((out / "config.json").read_text())
    assert cfg["belief"] is True
    env, act_fn, params, step = load_policy(out)
    base = __import__("swarm_bench").make("catmouse-grid")
    assert env.observation_space.shape != base.observation_space.shape  # belief features added
    assert step == 128
    rows = [json.loads(x) for x in (out / "metrics.jsonl").read_text().splitlines()]
    assert all(math.isfinite(v) for r in rows for v in r["loss"])
    assert all(np.all(np.isfinite(x)) for x in jax.tree.leaves(params[0]))


def _sigint_default() -> None:
    """In the child before exec: SIGINT back to its default. A test run started in the
    background of a non-interactive shell inherits SIGINT ignored, and Python then installs no
    KeyboardInterrupt handler, so the signal this test sends would do nothing."""
    signal.signal(signal.SIGINT, signal.SIG_DFL)


def test_ctrl_c_on_the_mjx_task_exits_130_without_an_abort(tmp_path):
    """SIGINT while the MJX task's training step compiles: the clean message and rc 130, never
    'pure virtual method called' / a segfault from XLA threads torn down by the interpreter's exit.
    Interrupted during compilation (XLA threads busy), so it takes seconds, not a training run."""
    exe = os.path.join(os.path.dirname(sys.executable), "swarm-bench")
    # No persistent compilation cache (tests/conftest.py shares one): this test is about an
    # interrupt *during* compilation, and a cached program would skip it (and let a short run
    # finish before the signal). Steps enough that training cannot end first.
    env = {**os.environ, "JAX_PLATFORMS": "cpu", "PYTHONUNBUFFERED": "1",
           "JAX_ENABLE_COMPILATION_CACHE": "false"}
    proc = subprocess.Popen([exe, "train", "catmouse-continuous", "--steps", "100000000", "--no-progress",
                             "--eval-episodes", "0", "--out", str(tmp_path / "run"), *TINY],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env,
                            preexec_fn=_sigint_default)
    for line in proc.stdout:
        if "compiling the training step" in line:
            break
    time.sleep(1.0)
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=300)
    assert proc.returncode == 130, err
    assert "pure virtual" not in err and "terminate called" not in err and "Traceback" not in err
    assert err.strip().splitlines() == [err.strip()] and "interrupted" in err, err


def _signals_default() -> None:
    """In the child before exec: SIGINT and SIGTERM back to their defaults (see :func:`_sigint_default`)."""
    signal.signal(signal.SIGINT, signal.SIG_DFL)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)


def test_sigterm_ends_training_like_ctrl_c_with_143(tmp_path):
    """SIGTERM (kill, schedulers, containers) mid-training: exit 143 with the one line naming
    --resume, through the same clean path as Ctrl-C (train's ``finally`` closes the loggers; the
    CSV logger's file is whole) and the checkpoints kept. Was: rc -15, no message, unclosed
    loggers."""
    exe = os.path.join(os.path.dirname(sys.executable), "swarm-bench")
    run_dir = tmp_path / "run"
    env = {**os.environ, "JAX_PLATFORMS": "cpu", "PYTHONUNBUFFERED": "1"}
    proc = subprocess.Popen([exe, "train", "catmouse-grid", *TINY, "--steps", "100000000", "--no-progress",
                             "--eval-episodes", "0", "--logger", "csv", "--out", str(run_dir)],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env,
                            preexec_fn=_signals_default)
    for line in proc.stdout:
        if "first chunk done" in line:  # training, past the compile
            break
    while not list_checkpoints(run_dir / "checkpoints"):
        time.sleep(0.05)
    proc.send_signal(signal.SIGTERM)
    _, err = proc.communicate(timeout=300)
    assert proc.returncode == 143, err
    assert err.strip().splitlines() == [err.strip()] and "Traceback" not in err, err
    assert "terminated (SIGTERM)" in err and f"swarm-bench train --resume {run_dir}" in err, err
    csv = (run_dir / "scalars.csv").read_text()
    assert csv.endswith("\n") and len(csv.splitlines()) >= 2, csv  # header and rows, flushed on close
    assert list_checkpoints(run_dir / "checkpoints")


def test_type_and_range_errors_quote_the_algorithms_own_defaults(capsys, tmp_path):
    """IPPO's lr default is 5e-4 (configs/ippo.toml), not AlgoConfig's 3e-4: every kind of
    override error says so."""
    for bad in ("lr=abc", "lr=5", "algo.lr=-1"):
        assert cli.main(["train", "catmouse-grid", bad, "--out", str(tmp_path / "x")]) == 2
        err = capsys.readouterr().err
        assert "lr: float in [1e-07, 1.0] (default 0.0005)" in err and "0.0003" not in err, (bad, err)
    assert not (tmp_path / "x").exists()


@pytest.mark.parametrize("argv, hint", [
    (["train", "catmouse-grid", "n_cat=3"], "Did you mean 'n_cats'?"),
    (["train", "catmouse-grid", "algo.lrr=1e-3"], "Did you mean 'lr'?"),
    (["train", "catmouse-gird"], "Did you mean 'catmouse-grid'?"),
    (["eval", "catmouse-gird", "--policy", "greedy", "--out", "{tmp}"], "Did you mean 'catmouse-grid'?"),
])
def test_typos_get_did_you_mean(capsys, tmp_path, argv, hint):
    argv = [a.replace("{tmp}", str(tmp_path / "e")) for a in argv]
    assert cli.main([*argv, *([] if argv[0] == "eval" else ["--out", str(tmp_path / "x")])]) == 2
    assert hint in capsys.readouterr().err


def test_the_start_line_says_how_steps_were_rounded(capsys, tmp_path, monkeypatch):
    """--steps 1000 with 64 steps per update trains 16 updates = 1,024 steps: the start line says so."""
    from swarm_bench.baselines import driver

    monkeypatch.setattr(driver, "start_run", lambda *a, **k: None)  # the banner is the point, not training
    assert cli.main(["train", "catmouse-grid", *TINY, "--steps", "1000", "--eval-episodes", "0",
                     "--no-progress", "--out", str(tmp_path / "r")]) == 0
    out = capsys.readouterr().out
    assert "16 updates x 64 steps = 1,024 steps per seed (--steps 1,000 rounded up to whole updates)" in out
    assert cli.main(["train", "catmouse-grid", *TINY, "--steps", "1024", "--eval-episodes", "0",
                     "--no-progress", "--out", str(tmp_path / "s")]) == 0
    assert "rounded" not in capsys.readouterr().out
