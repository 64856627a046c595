"""Experiment files, the resumable grid driver and its report (swarm_bench.experiments)."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from swarm_bench.cli import main
from swarm_bench.experiments import load_plan
from swarm_bench.experiments.runner import DONE_NAME, run_dir_of, status
from swarm_bench.stats import iqm

ROOT = Path(__file__).resolve().parents[1]

TINY = """
format = "swarm-bench-experiment-v1"
title = "smoke"
seeds = 2
env_steps = 64
eval_episodes = 3
eval_every = 32
tasks = ["catmouse-grid"]
rules = ["swarm"]
algorithms = ["ippo"]
[algo_overrides]
num_envs = 4
num_steps = 8
num_minibatches = 1
update_epochs = 1
hidden_layers = 1
hidden_size = 8
chunk_updates = 1
[aliases.catmouse-grid]
targets = "n_mice"
[[experiment]]
name = "mice"
base = { grid_size = 3 }
variants = [{ targets = 2 }, { targets = 3 }]
labels = ["2 mice", "3 mice"]
[[claim]]
text = "more mice, more return"
x = { variant = "3 mice" }
y = { variant = "2 mice" }
"""


def write(tmp_path: Path, text: str, name: str = "e.toml") -> Path:
    p = tmp_path / name
    p.write_text(text)
    return p


def test_paper_file_expands_to_the_papers_grid():
    plan = load_plan(ROOT / "experiments" / "paper.toml")
    assert [e.name for e in plan.experiments] == ["agents", "complexity", "communication"]
    # 2 tasks x 2 rule sets x 3 variants x (5 algorithms, 5, 2); Tables 1 and 2 share a cell
    # (2 x 2 x 5 runs), and IPPO's "no comm" and "comm 1" cells are one run (2 x 2): IPPO
    # reads nothing from communication (spec._for_algorithm).
    assert len(plan.cells) == 2 * 2 * 3 * (5 + 5 + 2)
    assert len(plan.runs()) == len(plan.cells) - 2 * 2 * 5 - 2 * 2
    for task in ("catmouse-grid-v0", "lumberjacks-grid-v0"):
        for rules in ("swarm", "paper-code"):
            cells = {c.variant: c for c in plan.cells if c.experiment == "communication" and c.task == task
                     and c.rules == rules and c.algo == "ippo"}
            assert cells["no comm (obs 1)"].run_id == cells["comm 1 (obs 1)"].run_id
            assert dict(cells["comm 2 (obs 2)"].task_overrides)["comm_radius"] == 1
            belief = {c.variant: c.run_id for c in plan.cells if c.experiment == "communication"
                      and c.task == task and c.rules == rules and c.algo == "ippo-belief"}
            assert len(set(belief.values())) == 3  # the belief reads communication: three runs
    by = {(c.experiment, c.task, c.rules, c.variant, c.algo): c for c in plan.cells}
    two = by[("agents", "catmouse-grid-v0", "swarm", "2 agents", "ppo-joint")]
    same = by[("complexity", "catmouse-grid-v0", "swarm", "grid 4, 6 targets", "ppo-joint")]
    assert two.run_id == same.run_id
    want = {"grid_size": 4, "n_cats": 2, "n_mice": 6, "obs_radius": 1, "comm_radius": 1}
    assert dict(two.task_overrides) == want
    paper = dict(by[("agents", "lumberjacks-grid-v0", "paper-code", "4 agents", "ppo")].task_overrides)
    assert paper["rules"] == "paper-code" and paper["max_steps"] == 50 and paper["n_agents"] == 4
    comm = dict(by[("communication", "catmouse-grid-v0", "swarm", "comm 2 (obs 2)",
                    "ippo-belief")].task_overrides)
    assert (comm["comm_radius"], comm["obs_radius"], comm["grid_size"], comm["n_mice"]) == (2, 2, 5, 8)
    assert {c.algo for c in plan.cells if c.experiment == "communication"} == {"ippo", "ippo-belief"}
    assert all(c.seeds == tuple(range(10)) and c.env_steps == 1_500_000 for c in plan.cells)
    assert len(plan.claims) == 5 and plan.claims[3].metric == "auc"
    quick = load_plan(ROOT / "experiments" / "paper.toml", seeds=2, env_steps=1000)
    assert all(c.seeds == (0, 1) and c.env_steps == 1000 for c in quick.cells)


@pytest.mark.parametrize("edit,message", [
    (("seeds = 2", "seedz = 2"), r"unknown key 'seedz'; valid keys: "),
    (('algorithms = ["ippo"]', 'algorithms = ["ipo"]'), r"algorithms: unknown algorithm 'ipo'; choose from"),
    (('tasks = ["catmouse-grid"]', 'tasks = ["mice"]'), r"tasks: unknown task 'mice'"),
    (("{ targets = 3 }", "{ n_mouse = 3 }"), r"experiment 'mice', task catmouse-grid, rules swarm, variant "
                                            r"'3 mice': catmouse-grid-v0: unknown key 'n_mouse'.*Valid keys: "
                                            r"grid_size, n_cats, n_mice"),
    (("{ targets = 3 }", "{ targets = 30 }"), r"variant '3 mice': .*exceeds the 9 cells"),
    (('y = { variant = "2 mice" }', 'y = { algo = "ippo" }'), r"claim 1: x and y must select on the same"),
    (('format = "swarm-bench-experiment-v1"', 'format = "v0"'), r"format must be 'swarm-bench-experiment-v1"),
    (("num_envs = 4", "num_env = 4"), r"ippo: unknown key 'num_env'"),
    (('name = "mice"', 'name = "Mice!"'), r"experiment 1: name must match"),
    (('base = { grid_size = 3 }', 'base = { grid_size = 3, n_cats = 6 }\nalgorithms = ["ppo-joint"]'),
     r"variant '2 mice': ppo-joint: 9\^6 = 531441 joint actions exceed the limit of 65536"),
])
def test_bad_experiment_files_fail_with_one_line_naming_the_place(tmp_path, edit, message):
    path = write(tmp_path, TINY.replace(*edit))
    with pytest.raises(ValueError, match=message) as exc:
        load_plan(path)
    assert "\n" not in str(exc.value) and str(path) in str(exc.value)


def _cli(*args: str, cwd: Path) -> subprocess.CompletedProcess:
    """``swarm-bench ARGS`` in a fresh process (its own JAX compilation cache setting).

    XLA's backend optimisation is off: it halves the compile time that dominates these tiny
    runs (38 s instead of 83 s for the first run on a loaded 2-core CPU); this test checks
    the driver's bookkeeping, and compares numbers only between runs made the same way.
    """
    flags = f"{os.environ.get('XLA_FLAGS', '')} --xla_backend_optimization_level=0".strip()
    env = dict(os.environ, JAX_PLATFORMS="cpu", XLA_FLAGS=flags)
    return subprocess.run([sys.executable, "-m", "swarm_bench.cli", *args], cwd=cwd, env=env,
                          capture_output=True, text=True, timeout=300)


def test_driver_runs_resumes_and_reports_a_two_cell_grid_on_cpu(tmp_path):
    path = write(tmp_path, TINY)
    out = tmp_path / "out"
    plan = load_plan(path)
    (ra, a), (rb, b) = plan.runs().items()
    # Two worker processes share the grid (they compile in parallel on a GPU host): each run
    # is trained by exactly one of them, and the resume below must reproduce its bytes.
    first = _cli("experiment", "run", str(path), "--out", str(out), "--jobs", "2", cwd=tmp_path)
    assert first.returncode == 0, first.stdout[-3000:] + first.stderr[-3000:]
    assert "[w0] " in first.stdout and "[w1] " in first.stdout
    started = [ln for ln in first.stdout.splitlines() if ": starting (" in ln]
    assert len(started) == 2
    assert sorted(sum(f"{c.variant})" in ln for ln in started) for c in (a[0], b[0])) == [1, 1]
    assert status(out, ra) == status(out, rb) == "done"
    assert len(list((out / "claims").iterdir())) == 2  # one claim lock per run, released
    assert any((out / "jax-cache").iterdir())  # the persistent compilation cache was written
    for rid, n_mice in ((ra, 2), (rb, 3)):
        cfg = json.loads((run_dir_of(out, rid) / "config.json").read_text())
        assert cfg["seeds"] == [0, 1] and cfg["task_params"]["n_mice"] == n_mice and cfg["num_updates"] == 2

    # Interrupt one run after its first update: drop its last checkpoint and its marker.
    d = run_dir_of(out, ra)
    # Every training episode is logged, as many per chunk and seed as metrics.jsonl counts.
    episodes = (d / "train_episodes.jsonl").read_text()
    metrics = [json.loads(x) for x in (d / "metrics.jsonl").read_text().splitlines()]
    logged = [json.loads(x) for x in episodes.splitlines()]
    assert [r["update"] for r in logged] == [m["update"] for m in metrics] == [1, 2]
    for r, m in zip(logged, metrics, strict=True):
        assert [len(x) for x in r["team_return"]] == m["episodes"]
    assert sum(m["episodes"][0] for m in metrics) > 0
    ckpts = sorted((d / "checkpoints").iterdir())
    final = ckpts[-1].read_bytes()
    ckpts[-1].unlink()
    (d / DONE_NAME).unlink()
    mtime_b = (run_dir_of(out, rb) / "config.json").stat().st_mtime_ns
    again = _cli("experiment", "run", str(path), "--out", str(out), "--no-progress", cwd=tmp_path)
    assert again.returncode == 0, again.stderr[-3000:]
    assert "1 already done, 1 resumed, 0 started" in again.stdout
    assert ckpts[-1].read_bytes() == final  # resumed to the same bytes as the uninterrupted run
    assert (d / "train_episodes.jsonl").read_text() == episodes  # the resumed chunk logged again, once
    assert (run_dir_of(out, rb) / "config.json").stat().st_mtime_ns == mtime_b

    assert main(["experiment", "report", str(out)]) == 0
    md = (out / "report" / "report.md").read_text()
    summary = json.loads((out / "report" / "summary.json").read_text())
    # Where the time went: one timing line per training session (run b once; run a twice,
    # started then resumed), and one session line per process of each `experiment run`.
    timing = {rid: [json.loads(x) for x in (run_dir_of(out, rid) / "timing.jsonl").read_text().splitlines()]
              for rid in (ra, rb)}
    assert [len(timing[ra]), len(timing[rb])] == [2, 1]
    for row in timing[ra] + timing[rb]:
        assert row["train_s"] > 0 and row["eval_s"] > 0 and row["wall_s"] >= row["first_chunk_s"]
    first_b = timing[rb][0]
    assert first_b["chunks"] == 2 and first_b["compile_s"] == pytest.approx(
        max(0.0, first_b["first_chunk_s"] - first_b["steady_chunk_s"]), abs=2e-3)
    sessions = [json.loads(x)["process"] for x in (out / "sessions.jsonl").read_text().splitlines()]
    assert sorted(sessions) == ["parent", "single", "worker", "worker"]
    assert summary["timing"]["runs_timed"] == 2 and "## Where the time went" in md
    assert "(2 processes)" in md and "(1 process)" in md
    assert summary["runs_done"] == summary["runs"] == 2
    rows = {r["variant"]: r for r in summary["tables"][0]["rows"]}
    # The table's IQM is recomputed here from the raw evaluation episodes of the final step.
    for label, rid in (("2 mice", ra), ("3 mice", rb)):
        hist = [json.loads(x) for x in (run_dir_of(out, rid) / "eval_history.jsonl").read_text().splitlines()]
        last = max(h["step"] for h in hist)
        per_seed = [np.mean(h["metrics"]["team_return"]) for h in hist if h["step"] == last]
        assert last == 64 and len(per_seed) == 2
        got = rows[label]["final"]
        assert got["iqm"] == pytest.approx(iqm(np.array(per_seed)))
        assert got["ci"][0] <= got["iqm"] <= got["ci"][1]
        assert f"| {label} | {got['iqm']:.1f} [" in md
    # The paper's metric: with fewer than 500 episodes per seed, the mean of all of them.
    for label, rid in (("2 mice", ra), ("3 mice", rb)):
        text = (run_dir_of(out, rid) / "train_episodes.jsonl").read_text()
        logged = [json.loads(x) for x in text.splitlines()]
        means = [np.mean([v for r in logged for v in r["team_return"][i]]) for i in range(2)]
        assert rows[label]["train_max"]["iqm"] == pytest.approx(iqm(np.array(means)), abs=1e-9)
    assert "best mean over 500 consecutive training episodes:" in md
    claim = summary["claims"][0]["rows"]
    # 2 seeds a side: never a verdict, whatever the (meaningless) bootstrap interval says.
    assert len(claim) == 1 and 0.0 <= claim[0]["p"] <= 1.0 and claim[0]["verdict"] == "not settled (2 seeds)"
    assert "| not settled (2 seeds) |" in md
    assert "| more mice, more return | final |" in md
    for ext in ("png", "svg", "pdf"):  # the panel grid and the aggregates (test_figures reads them back)
        for what in ("curves", "aggregate"):
            assert (out / "report" / "figures" / f"mice-{what}.{ext}").stat().st_size > 1000, (what, ext)
    assert "figures/mice-curves.png" in md and "figures/mice-aggregate.png" in md


def test_train_max_is_the_best_window_of_500_consecutive_training_episodes(tmp_path):
    from swarm_bench.experiments.report import train_max

    (tmp_path / "config.json").write_text(json.dumps({"seeds": [3, 4]}))
    seed3 = [0.0] * 600 + [2.0] * 250 + [1.0] * 250 + [0.0] * 100  # best window: 250 x 2 + 250 x 1
    seed4 = [5.0, 1.0, 3.0]  # fewer than 500: the mean of all
    rows = [{"update": 1, "team_return": [seed3[:700], seed4[:1]]},
            {"update": 2, "team_return": [seed3[700:], seed4[1:]]}]
    (tmp_path / "train_episodes.jsonl").write_text("".join(json.dumps(r) + "\n" for r in rows))
    np.testing.assert_allclose(train_max(tmp_path), [1.5, 3.0])
    rows[1]["team_return"][1], rows[0]["team_return"][1] = [], []
    (tmp_path / "train_episodes.jsonl").write_text("".join(json.dumps(r) + "\n" for r in rows))
    with pytest.raises(ValueError, match="seed 4 finished no training episode"):
        train_max(tmp_path)


def test_a_claimed_run_is_left_to_the_worker_that_holds_it(tmp_path):
    from swarm_bench.experiments.runner import run_plan
    from swarm_bench.experiments.workers import parse_jobs, release, try_claim, worker_env

    plan = load_plan(write(tmp_path, TINY))
    out = tmp_path / "out"
    fds = [try_claim(out, rid) for rid in plan.runs()]
    assert None not in fds and try_claim(out, next(iter(plan.runs()))) is None  # held: not twice
    counts = run_plan(plan, out, progress=False, log=lambda _: None, claim=True)
    assert counts == {"runs": 2, "skipped": 0, "resumed": 0, "started": 0, "claimed": 2}
    assert not (out / "runs").exists()  # nothing trained, nothing written for the claimed runs
    for fd in fds:
        release(fd)
    fd = try_claim(out, next(iter(plan.runs())))  # released claims can be taken again
    assert fd is not None
    release(fd)
    assert worker_env(4, {})["XLA_PYTHON_CLIENT_MEM_FRACTION"] == "0.225"
    assert "XLA_PYTHON_CLIENT_MEM_FRACTION" not in worker_env(4, {"XLA_PYTHON_CLIENT_PREALLOCATE": "false"})
    assert parse_jobs("3") == 3 and parse_jobs("auto") >= 1
    for bad in ("0", "-2", "many"):
        with pytest.raises(ValueError, match="--jobs"):
            parse_jobs(bad)


def test_shards_split_the_paper_grid_without_overlap():
    from swarm_bench.experiments.runner import ordered_runs, parse_shard, shard_runs

    runs = ordered_runs(load_plan(ROOT / "experiments" / "paper.toml"))
    parts = [shard_runs(runs, parse_shard(f"{k}/8")) for k in range(8)]
    ids = [rid for part in parts for rid, _ in part]
    assert sorted(ids) == sorted(rid for rid, _ in runs) and len(ids) == len(set(ids)) == 120
    assert max(map(len, parts)) - min(map(len, parts)) <= 1
    for bad in ("8/8", "1", "a/b", "-1/2"):
        with pytest.raises(ValueError, match="--shard"):
            parse_shard(bad)


def test_an_output_directory_takes_extensions_of_its_grid_but_not_another_grid(tmp_path):
    from swarm_bench.experiments.runner import write_plan

    out = tmp_path / "out"
    write_plan(out, load_plan(write(tmp_path, TINY)))
    bigger = TINY.replace('labels = ["2 mice", "3 mice"]', 'labels = ["2 mice", "3 mice", "4 mice"]').replace(
        "{ targets = 3 }]", "{ targets = 3 }, { targets = 4 }]")
    write_plan(out, load_plan(write(tmp_path, bigger, "big.toml")))
    assert len(json.loads((out / "plan.json").read_text())["cells"]) == 3
    with pytest.raises(ValueError, match=r"holds another experiment grid: 3 of its 3 runs are not in this"):
        write_plan(out, load_plan(write(tmp_path, bigger, "big.toml"), env_steps=128))


def test_cli_reports_bad_input_in_one_line(tmp_path, capsys):
    assert main(["experiment", "run", str(tmp_path / "none.toml"), "--out", str(tmp_path / "o")]) == 2
    assert "none.toml: no such experiment file" in capsys.readouterr().err
    assert main(["experiment", "report", str(tmp_path)]) == 2
    assert "has no plan.json" in capsys.readouterr().err


def test_the_papers_own_numbers_stand_beside_ours_in_the_report(tmp_path):
    from swarm_bench.experiments.report import write_report
    from swarm_bench.experiments.runner import write_plan

    plan = load_plan(ROOT / "experiments" / "paper.toml")
    agents = plan.experiments[0]
    assert agents.paper_score("catmouse-grid-v0", "mappo", "4 agents") == 372.93  # Table 1
    assert agents.paper_score("lumberjacks-grid", "ppo-joint", "3 agents") == 106.57  # Table 3
    assert agents.paper_score("catmouse-grid-v0", "ppo", "2 agents") is None  # the paper ran no such PPO
    out = tmp_path / "out"
    write_plan(out, plan)
    md = write_report(out, figures=False).read_text()
    section = md.split("### catmouse-grid-v0, rules `paper-code`")[1].split("###")[0]
    assert "the paper's numbers" in section
    assert "| 4 agents | 302.4 | 287.8 | 208.7 | — | 372.9 |" in section  # columns in the file's algo order
    assert "the paper's numbers" not in md.split("### catmouse-grid-v0, rules `swarm`")[1].split("###")[0]
    bad = TINY.replace('labels = ["2 mice", "3 mice"]',
                       'labels = ["2 mice", "3 mice"]\npaper_scores = { catmouse-grid = { ippo = [1.0] } }')
    with pytest.raises(ValueError,
                       match=r"paper_scores.catmouse-grid.ippo: expected 2 numbers, one per variant"):
        load_plan(write(tmp_path, bad))
    bad = bad.replace("ippo = [1.0]", "mappo = [1.0, 2.0]")
    with pytest.raises(ValueError, match=r"paper_scores.catmouse-grid: unknown key 'mappo'"):
        load_plan(write(tmp_path, bad))


@pytest.mark.parametrize("n_seeds", [2, 4, 5, 8])
def test_a_claim_needs_five_seeds_a_side_for_a_verdict(n_seeds):
    # experiments/quick.toml's claim (MAPPO beats IPPO) on scores that separate completely:
    # with 5+ seeds that holds; with fewer it is "not settled (N seeds)", never a verdict.
    from swarm_bench.experiments.report import MIN_VERDICT_SEEDS, claim_rows

    plan = load_plan(ROOT / "experiments" / "quick.toml", seeds=n_seeds)
    (claim,) = plan.claims
    rng = np.random.default_rng(n_seeds)
    scores = {(c.run_id, claim.metric): rng.uniform(0, 1, n_seeds) + (10.0 if c.algo == "mappo" else 0.0)
              for c in plan.cells}
    rows = claim_rows(plan, claim, scores)
    assert rows and all(r["p"] == 1.0 for r in rows)
    want = "holds" if n_seeds >= MIN_VERDICT_SEEDS == 5 else f"not settled ({n_seeds} seeds)"
    assert {r["verdict"] for r in rows} == {want}
