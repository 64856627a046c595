"""GPU jobs (docs/gpu-jobs.md): the state folder, the output folder, the reductions, and each
job's experiment file.

The state crosses machines, so it is unpacked as data: these tests build hostile archives
(absolute paths, ``..``, links, devices, oversize, gaps between parts) from a seeded
generator and check each is refused with a line saying to start afresh, and that a valid
state round-trips byte for byte through :func:`pack_state` / :func:`unpack_state` with its
priority order (groups dropped whole, the first ones kept first).
"""

from __future__ import annotations

import io
import json
import random
import subprocess
import tarfile
from pathlib import Path

import numpy as np
import pytest

from swarm_bench.experiments import reduce
from swarm_bench.jobs import state

ROOT = Path(__file__).resolve().parent.parent


def _tree(root: Path, rng: random.Random, n: int) -> dict[str, bytes]:
    files = {}
    for i in range(n):
        rel = f"exp/runs/r{i % 5}/f{i}.json"
        data = json.dumps({"i": i, "x": [rng.random() for _ in range(rng.randint(0, 50))]}).encode()
        (root / rel).parent.mkdir(parents=True, exist_ok=True)
        (root / rel).write_bytes(data)
        files[rel] = data
    return files


def test_state_round_trips_in_parts_and_drops_whole_groups_in_priority_order(tmp_path, monkeypatch):
    rng = random.Random(0)
    src = tmp_path / "src"
    files = _tree(src, rng, 40)
    # Incompressible groups, so that the cap decides: 3 groups of ~40 kB after ~50 kB of runs
    # (estimated with 1 kB of tar header per file) under a 150 kB cap.
    for g in range(3):
        (src / f"jax-cache/g{g}").parent.mkdir(parents=True, exist_ok=True)
        (src / f"jax-cache/g{g}").write_bytes(rng.randbytes(40_000))
    groups = [("runs", sorted(p for p in (src / "exp").rglob("*") if p.is_file()))]
    groups += [(f"cache g{g}", [src / f"jax-cache/g{g}"]) for g in range(3)]
    monkeypatch.setattr(state, "PART_SIZE", 30_000)  # several parts
    out = tmp_path / "out"
    out.mkdir()
    packed = state.pack_state(src, groups, out, cap=150_000)
    assert packed["kept"] == ["runs", "cache g0", "cache g1"]
    assert packed["dropped"][-1] == "cache g2"
    parts = state.state_parts(out)
    assert len(parts) >= 2 and [p.name for p in parts] == packed["parts"]
    assert all(p.stat().st_size <= 30_000 for p in parts)
    dest = tmp_path / "dest"
    n = state.unpack_state(parts, dest)
    assert n == len(files) + len(packed["kept"]) - 1
    for rel, data in files.items():
        assert (dest / rel).read_bytes() == data
    assert not (dest / "jax-cache/g2").exists()
    # A missing middle part is a gap, named.
    parts[1].unlink()
    with pytest.raises(ValueError, match="gap"):
        state.state_parts(out)


def test_no_state_is_a_fresh_start(tmp_path):
    assert state.state_parts(None) == []
    assert state.state_parts("") == []
    assert state.state_parts(tmp_path / "missing") == []
    assert state.state_parts(tmp_path) == []


def _hostile_archive(kind: str, rng: random.Random) -> bytes:
    buf = io.BytesIO()
    with tarfile.open(fileobj=buf, mode="w:xz") as tar:
        ok = tarfile.TarInfo("exp/plan.json")
        ok.size = 2
        tar.addfile(ok, io.BytesIO(b"{}"))
        name = f"x{rng.randint(0, 999)}"
        if kind == "absolute":
            m = tarfile.TarInfo(f"/tmp/{name}")
        elif kind == "dotdot":
            m = tarfile.TarInfo(f"exp/{'../' * rng.randint(1, 4)}{name}")
        elif kind == "symlink":
            m = tarfile.TarInfo(f"exp/{name}")
            m.type, m.linkname = tarfile.SYMTYPE, "/etc/passwd"
        elif kind == "hardlink":
            m = tarfile.TarInfo(f"exp/{name}")
            m.type, m.linkname = tarfile.LNKTYPE, "exp/plan.json"
        elif kind == "device":
            m = tarfile.TarInfo(f"exp/{name}")
            m.type = rng.choice([tarfile.CHRTYPE, tarfile.BLKTYPE, tarfile.FIFOTYPE])
        else:
            raise AssertionError(kind)
        tar.addfile(m, io.BytesIO(b"") if m.isfile() else None)
    return buf.getvalue()


@pytest.mark.parametrize("seed", range(3))
def test_hostile_states_are_refused_and_write_nothing_outside(tmp_path, seed):
    rng = random.Random(seed)
    for kind in ("absolute", "dotdot", "symlink", "hardlink", "device"):
        d = tmp_path / f"{kind}-{seed}"
        d.mkdir()
        (d / "state.tar.xz.part0").write_bytes(_hostile_archive(kind, rng))
        dest = tmp_path / f"dest-{kind}"
        with pytest.raises(ValueError, match="start afresh"):
            state.unpack_state(state.state_parts(d), dest)
        # Checked before anything is written: not even the harmless member is unpacked.
        assert not any(p.is_file() for p in dest.rglob("*"))
    garbage = tmp_path / "garbage"
    garbage.mkdir()
    (garbage / "state.tar.xz.part0").write_bytes(rng.randbytes(1000))
    with pytest.raises(ValueError, match="not a readable job state"):
        state.unpack_state(state.state_parts(garbage), tmp_path / "g")


def test_oversize_state_is_refused_before_reading(tmp_path, monkeypatch):
    monkeypatch.setattr(state, "STATE_CAP", 1000)
    (tmp_path / "state.tar.xz.part0").write_bytes(b"\0" * 1001)
    with pytest.raises(ValueError, match="over the"):
        state.unpack_state(state.state_parts(tmp_path), tmp_path / "d")


def test_check_outputs_names_what_would_not_come_back(tmp_path, monkeypatch):
    monkeypatch.setattr(state, "MAX_OUT_FILE", 100)
    for i in range(9):
        (tmp_path / f"f{i}").write_bytes(b"x" * (101 if i == 0 else 10))
    probs = state.check_outputs(tmp_path)
    assert any("f0" in p for p in probs) and any("9 files > 8" in p for p in probs)


def test_reductions_are_the_paper_metric_of_the_episode_log(tmp_path):
    rng = np.random.default_rng(0)
    run = tmp_path / "run"
    run.mkdir()
    (run / "config.json").write_text(json.dumps({"seeds": [3, 7]}))
    per_seed = [rng.normal(size=1234).round(3), rng.normal(size=321).round(3)]
    with open(run / "train_episodes.jsonl", "w") as f:
        # Episodes arrive in rows of uneven sizes, as chunks end.
        i = [0, 0]
        while i[0] < per_seed[0].size or i[1] < per_seed[1].size:
            row = []
            for s in range(2):
                k = int(rng.integers(0, 40))
                row.append(per_seed[s][i[s]:i[s] + k].tolist())
                i[s] += k
            f.write(json.dumps({"update": 0, "team_return": row}) + "\n")
    red = reduce.write_reductions(run)
    for s, r in enumerate(per_seed):
        w = min(500, r.size)
        brute = max(r[j:j + w].mean() for j in range(r.size - w + 1))
        assert red["train_max"][s] == pytest.approx(brute, abs=1e-9)
        assert red["train_episodes"][s] == r.size
    assert np.allclose(reduce.read_train_max(run), red["train_max"])
    # The report reads the reduction when the episode log stayed behind.
    from swarm_bench.experiments.report import train_max

    from_log = train_max(run)
    (run / "train_episodes.jsonl").unlink()
    assert np.allclose(train_max(run), from_log)
    # Another window, or a damaged file, is not used.
    assert reduce.read_train_max(run, window=100) is None
    (run / reduce.REDUCTIONS_FILE).write_text('{"format": "swarm-bench-reductions-v1", "window": 500, '
                                              '"train_max": [1.0, NaN]}')
    assert reduce.read_train_max(run) is None


@pytest.mark.parametrize("name", ["paper", "paper-long", "flagship", "swarm-train"])
def test_each_experiment_job_names_a_valid_grid(name):
    from swarm_bench.experiments.spec import load_plan

    script = (ROOT / "scripts" / "gpu" / f"{name}.sh").read_text()
    toml = "experiments/paper.toml" if name == "paper" else f"experiments/{name}.toml"
    assert toml in script
    plan = load_plan(ROOT / toml)
    assert plan.runs() and all(len(c.seeds) == 10 for c in plan.cells)


def test_a_job_without_its_arguments_says_how_to_run_it():
    r = subprocess.run(["bash", str(ROOT / "scripts/gpu/paper.sh")], capture_output=True, text=True,
                       cwd=ROOT, timeout=60)
    assert r.returncode == 2 and "usage: bash scripts/gpu/paper.sh STATE_DIR OUT_DIR" in r.stderr


def test_refresh_references_recomputes_stale_runs_once_per_setting(tmp_path, monkeypatch):
    import swarm_bench
    from swarm_bench.baselines import curves
    from swarm_bench.experiments import report
    from swarm_bench.experiments.runner import DONE_NAME, run_dir_of, write_plan
    from swarm_bench.experiments.spec import load_plan

    toml = tmp_path / "e.toml"
    toml.write_text('format = "swarm-bench-experiment-v1"\ntitle = "t"\nseeds = 2\nenv_steps = 4096\n'
                    'eval_episodes = 4\ntasks = ["catmouse-grid"]\n'
                    'algorithms = ["ippo", "ippo-belief", "mappo"]\n'
                    '[[experiment]]\nname = "x"\nvariants = [{ n_cats = 2 }, { n_cats = 3 }]\n'
                    'labels = ["2", "3"]\n')
    plan = load_plan(toml)
    out = tmp_path / "out"
    write_plan(out, plan)
    for rid, cells in plan.runs().items():
        c = cells[0]
        env = swarm_bench.make(c.task, **dict(c.task_overrides))
        d = run_dir_of(out, rid)
        d.mkdir(parents=True)
        cfg = {"task_id": c.task, "task_overrides": dict(c.task_overrides),
               "task_config_hash": env.config_hash,
               "eval_seed": 0, "eval_episodes": 4, "belief": c.algo == "ippo-belief", "seeds": [0, 1]}
        (d / "config.json").write_text(json.dumps(cfg))
        (d / DONE_NAME).write_text(json.dumps({"run_id": rid}))
        # An older reference policy's cache: no reference_version in its ident.
        (d / curves.REFERENCE_FILE).write_text(json.dumps({"ident": {}, "team_return": {"greedy": -1e9}}))
    calls = []

    def fake(run_dir, run_cfg, env):
        calls.append(run_cfg["task_overrides"]["n_cats"])
        refs = {"greedy": float(run_cfg["task_overrides"]["n_cats"]), "random": 0.0}
        ident = {"task_config_hash": run_cfg["task_config_hash"], "eval_seed": 0, "episodes": 4,
                 "reference_version": curves.REFERENCE_VERSION}
        (Path(run_dir) / curves.REFERENCE_FILE).write_text(json.dumps({"ident": ident, "team_return": refs}))
        return refs

    monkeypatch.setattr(curves, "reference_returns", fake)
    assert report.refresh_references(out, log=lambda s: None) == 6
    assert sorted(calls) == [2, 3]  # one evaluation per setting, belief or not
    for rid, cells in plan.runs().items():
        refs = json.loads((run_dir_of(out, rid) / curves.REFERENCE_FILE).read_text())["team_return"]
        assert refs["greedy"] == dict(cells[0].task_overrides)["n_cats"]
    assert report.refresh_references(out, log=lambda s: None) == 0  # all fresh now
