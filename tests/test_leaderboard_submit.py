"""``swarm-bench leaderboard submit`` from tiny real training runs, and params round trips."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import jax
import numpy as np
import pytest

from swarm_bench import evaluation
from swarm_bench.baselines import load_policy
from swarm_bench.cli import main
from swarm_bench.leaderboard.board import load_board
from swarm_bench.leaderboard.bounds import task_return_range
from swarm_bench.leaderboard.params_io import flatten_params, load_params, save_params
from swarm_bench.leaderboard.submit import write_submission
from swarm_bench.leaderboard.validate import validate_submission

# The two grid tasks: a board of several tasks without the MJX task's compile time (the
# continuous task's evaluation path is covered by tests/test_eval_cli.py and test_evaluation.py).
TASKS = ("catmouse-grid-v0", "lumberjacks-grid-v0")
HASHES = {"catmouse-grid-v0": "7bffe1dec29f", "lumberjacks-grid-v0": "4231475ce420",
          "catmouse-continuous-v0": "1cd17278054a"}
EPISODES = 3  # evaluation episodes of the tiny runs (= the test board's protocol)
TINY = ["num_envs=2", "num_steps=8", "hidden_layers=1", "hidden_size=8", "update_epochs=1",
        "num_minibatches=1"]
META = dict(name="Tiny IPPO", slug="tiny-ippo", code_url="https://github.com/example/tiny", commit="abc1234",
            licence="Apache-2.0", date="20261214")


@pytest.fixture(scope="session")
def runs(tmp_path_factory) -> dict[str, Path]:
    """One tiny finished IPPO run (seeds 0, 1; 64 env steps) per board task, trained once."""
    root = tmp_path_factory.mktemp("runs")
    out = {}
    for t in TASKS:
        out[t] = root / t
        assert main(["train", t, *TINY, "--algo", "ippo", "--seeds", "2", "--steps", "64", "--out",
                     str(out[t]), "--eval-episodes", str(EPISODES), "--no-progress"]) == 0
    return out


def write_board(path: Path, tasks=TASKS, episodes: int = EPISODES, budget: int = 1000, min_seeds: int = 2):
    body = "".join(f'\n[[tasks]]\nid = "{t}"\nconfig_hash = "{HASHES[t]}"\nenv_steps = {budget}\n'
                   f'return_range = {list(task_return_range(t))}\n'
                   '[tasks.reference]\nrandom = -5.0\nreference = 10.0\nreference_name = "ippo"\n'
                   for t in tasks)
    path.write_text(f'name = "{path.stem}"\nversion = 1\ndescription = "t"\nmetric = "team_return"\n'
                    f'min_seeds = {min_seeds}\nswarm_bench_versions = ["0.1.0"]\n[protocol]\n'
                    f'episodes_per_seed = {episodes}\neval_seed = 0\nverify_tolerance = 1e-3\n{body}')
    return load_board(path)


def test_submit_all_tasks_validates_and_params_round_trip(tmp_path, runs):
    board = write_board(tmp_path / "tiny.toml")
    folder = write_submission([runs[t] for t in TASKS], board, out=tmp_path / "subs", log=lambda *_: None,
                              **META)
    assert folder == tmp_path / "subs" / "20261214_tiny-ippo"
    assert validate_submission(folder, board) == []
    assert sorted(p.name for p in (tmp_path / "subs").iterdir()) == [folder.name]  # no temporary left
    sub = json.loads((folder / "submission.json").read_text())
    assert list(sub["results"]) == list(TASKS)
    for t in TASKS:
        res = sub["results"][t]
        cfg = json.loads((runs[t] / "config.json").read_text())
        assert res["env_steps"] == 64 and res["config_hash"] == HASHES[t]
        assert res["architecture"] == {"algo": "ippo", "belief": False, "algo_config": cfg["algo_config"]}
        assert res["wall_clock_s"] > 0
        ev = json.loads((runs[t] / "eval.json").read_text())["swarm-bench"][t]["ippo"]
        _, _, params_by_seed, _ = load_policy(runs[t])
        for s in (0, 1):
            assert res["seeds"][str(s)]["returns"] == ev[f"run_{s}"]["absolute_metrics"]["team_return"]
            template = jax.eval_shape(lambda p=params_by_seed[s]: p)
            loaded = load_params(folder / res["seeds"][str(s)]["params"]["file"], template)
            want, got = flatten_params(params_by_seed[s]), flatten_params(loaded)
            assert sorted(want) == sorted(got)
            for name in want:
                np.testing.assert_array_equal(got[name], want[name])
    assert sub["hyperparameters"] == cfg["algo_config"]
    assert sub["software"]["jax"] == jax.__version__ and "jaxlib" in sub["software"]


def test_refuses_overwrite_and_force_replaces(tmp_path, runs):
    board = write_board(tmp_path / "one.toml", tasks=TASKS[:1])
    kw = dict(out=tmp_path / "subs", log=lambda *_: None, with_params=False, **META)
    folder = write_submission([runs[TASKS[0]]], board, **kw)
    marker = folder / "verification.json"
    marker.write_text("{}")
    with pytest.raises(ValueError, match="already exists"):
        write_submission([runs[TASKS[0]]], board, **kw)
    assert marker.exists()
    write_submission([runs[TASKS[0]]], board, force=True, **kw)
    assert not marker.exists() and validate_submission(folder, board) == []
    assert not (folder / "params").exists()
    assert sorted(p.name for p in (tmp_path / "subs").iterdir()) == [folder.name]


def test_refuses_non_contiguous_seeds_missing_tasks_and_over_budget(tmp_path, runs):
    board = write_board(tmp_path / "all.toml")
    picked = tmp_path / "picked"
    shutil.copytree(runs[TASKS[0]], picked)
    cfg = json.loads((picked / "config.json").read_text())
    cfg["seeds"] = [0, 2]
    (picked / "config.json").write_text(json.dumps(cfg))
    kw = dict(out=tmp_path / "subs", log=lambda *_: None, **META)
    with pytest.raises(ValueError, match="seeds 0..N-1"):
        write_submission([picked, runs[TASKS[1]]], board, **kw)
    with pytest.raises(ValueError, match="no run directory for board task"):
        write_submission([runs[TASKS[0]]], board, **kw)
    with pytest.raises(ValueError, match="two run directories"):
        write_submission([runs[TASKS[0]], runs[TASKS[0]]], board, **kw)
    small = write_board(tmp_path / "small.toml", tasks=TASKS[:1], budget=32)
    with pytest.raises(ValueError, match="budget"):
        write_submission([runs[TASKS[0]]], small, **kw)
    many = write_board(tmp_path / "many.toml", tasks=TASKS[:1], min_seeds=3)
    with pytest.raises(ValueError, match="at least 3"):
        write_submission([runs[TASKS[0]]], many, **kw)
    with pytest.raises(ValueError, match="--slug"):
        write_submission([runs[TASKS[0]]], small, **{**kw, "slug": "Bad Slug"})
    with pytest.raises(ValueError, match="--date"):
        write_submission([runs[TASKS[0]]], small, **{**kw, "date": "20261340"})
    assert not (tmp_path / "subs").exists() or not any((tmp_path / "subs").iterdir())


def test_submit_lists_every_problem_at_once(tmp_path, runs, capsys):
    # The first-time submitter's case of issue 14: over budget, too few seeds, one task of many.
    write_board(tmp_path / "strict.toml", budget=32, min_seeds=3)
    argv = ["leaderboard", "submit", str(runs[TASKS[0]]), "--board", str(tmp_path / "strict.toml"),
            "--out", str(tmp_path / "subs"), *[f"--{k.replace('_', '-')}={v}" for k, v in META.items()]]
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert "3 problem(s) keep these runs off board strict" in err
    assert "needs at least 3 (train with --seeds 3)" in err
    assert "more than board strict's budget 32" in err
    assert "no run directory for board task(s) ['lumberjacks-grid-v0']" in err
    assert "Traceback" not in err and not (tmp_path / "subs").exists()


def test_practice_board_accepts_a_two_seed_run_of_one_task():
    board = load_board("practice")
    assert board.task_ids == ("catmouse-continuous-v0",) and board.min_seeds == 2 and not board.pins
    # The README Quickstart (--steps 300000 -> 147 updates of 64 envs x 32 steps) fits the budget.
    assert 301_056 <= board.task("catmouse-continuous-v0").env_steps
    assert board.protocol.episodes_per_seed == 100  # train's default evaluation: no re-evaluation


def test_reevaluates_with_the_board_protocol(tmp_path, runs):
    board = write_board(tmp_path / "four.toml", tasks=TASKS[:1], episodes=4)
    before = (runs[TASKS[0]] / "eval.json").read_bytes()
    logs = []
    folder = write_submission([runs[TASKS[0]]], board, out=tmp_path / "subs", log=logs.append, **META)
    assert any("re-evaluating" in m for m in logs)
    assert (runs[TASKS[0]] / "eval.json").read_bytes() == before  # the run is not modified
    sub = json.loads((folder / "submission.json").read_text())
    env, act_fn, params_by_seed, _ = load_policy(runs[TASKS[0]])
    for s in (0, 1):
        want = evaluation.evaluate(env, act_fn, params_by_seed[s], evaluation.eval_keys(0, 4))["team_return"]
        assert sub["results"][TASKS[0]]["seeds"][str(s)]["returns"] == [float(x) for x in want]
    assert sub["results"][TASKS[0]]["eval"] == {"episodes": 4, "eval_seed": 0}


def test_cli_submit_no_params(tmp_path, runs, capsys):
    bpath = tmp_path / "cli.toml"
    write_board(bpath, tasks=TASKS[:1])
    argv = ["leaderboard", "submit", "--board", str(bpath), "--name", "Tiny", "--slug", "tiny",
            "--code-url", "https://github.com/example/tiny", "--commit", "abc1234", "--licence", "MIT",
            "--date", "20261214", "--out", str(tmp_path / "subs"), "--no-params", str(runs[TASKS[0]])]
    assert main(argv) == 0
    folder = tmp_path / "subs" / "20261214_tiny"
    assert "wrote" in capsys.readouterr().out
    assert sorted(p.name for p in folder.iterdir()) == ["submission.json"]
    assert main(["leaderboard", "validate", str(folder), "--board", str(bpath)]) == 0
    assert main(argv) == 2  # refuses to overwrite: a clean error, exit 2
    assert "already exists" in capsys.readouterr().err


def test_params_io_checks_names_shapes_dtypes(tmp_path):
    params = {"actor": {"params": {"Dense_0": {"kernel": np.ones((2, 3), np.float32),
                                               "bias": np.zeros(3, np.float32)}}}}
    path = tmp_path / "p.safetensors"
    save_params(path, params, {"task_id": "catmouse-grid-v0", "algo": "ippo", "seed": 0})
    tmpl = jax.eval_shape(lambda: params)
    back = load_params(path, tmpl)
    np.testing.assert_array_equal(back["actor"]["params"]["Dense_0"]["kernel"], np.ones((2, 3)))
    wrong_shape = {"actor": {"params": {"Dense_0": {"kernel": np.ones((3, 3), np.float32),
                                                    "bias": np.zeros(3, np.float32)}}}}
    with pytest.raises(ValueError, match="actor/params/Dense_0/kernel.*shape"):
        load_params(path, wrong_shape)
    with pytest.raises(ValueError, match="actor/params/Dense_1/kernel.*missing"):
        load_params(path, {**params, "actor": {"params": {**params["actor"]["params"],
                                                          "Dense_1": {"kernel": np.ones(1, np.float32)}}}})
    with pytest.raises(ValueError, match="Dense_0/bias.*not part"):
        load_params(path, {"actor": {"params": {"Dense_0": {"kernel": np.ones((2, 3), np.float32)}}}})
    with pytest.raises(ValueError, match="dtype"):
        load_params(path, jax.tree.map(lambda x: x.astype(np.float16), params))
    with pytest.raises(ValueError, match="float32"):
        save_params(path, {"w": np.ones(2, np.float64)}, {"task_id": "t", "algo": "a", "seed": 0})
    (tmp_path / "bad.safetensors").write_bytes(b"\x00" * 4)
    with pytest.raises(ValueError, match="not a valid safetensors"):
        load_params(tmp_path / "bad.safetensors", tmpl)
