"""Build the wheel, install it into a fresh virtualenv and use it from outside the checkout.

The new venv reuses the heavy dependencies (JAX, MuJoCo, Gymnasium, ...) of the running
interpreter without network: ``--system-site-packages`` covers a system interpreter, and
a ``.pth`` line adds the current venv's site-packages. A ``.pth`` *line* only extends
``sys.path``; it does not run the ``.pth`` hooks found there, so the editable install of
the checkout (a finder hook in the current venv) stays inactive, and the test asserts that
``swarm_bench`` and its data files are imported from the new venv's site-packages.
"""

from __future__ import annotations

import importlib.metadata as md
import json
import os
import site
import subprocess
import sys
import sysconfig
import zipfile
from pathlib import Path

import swarm_bench

ROOT = Path(swarm_bench.__file__).resolve().parent.parent

SCRIPT = r"""
import sys
from pathlib import Path

site_dir = Path(sys.argv[1]).resolve()
expected = sys.argv[2].split(",")
import swarm_bench
from swarm_bench import resources

from swarm_bench.leaderboard.board import boards_dir

# One rule under a non-editable install (docs/leaderboard.md, "Which board a name means"):
# tasks, models and boards all come from the swarm-bench that runs, never from a checkout
# that happens to be nearby (the test runs from a folder beside a copy of the boards).
for p in (swarm_bench.__file__, resources.tasks_dir(), resources.models_dir(), boards_dir()):
    assert site_dir in Path(p).resolve().parents, f"{p} is not inside {site_dir}"
assert swarm_bench.task_ids() == expected, swarm_bench.task_ids()
for tid in expected:
    env = swarm_bench.make(tid)
    assert env.task_id == tid and env.config_hash

import gymnasium
import numpy as np
from swarm_bench.pettingzoo import parallel_env

tid = "catmouse-grid-v0" if "catmouse-grid-v0" in expected else expected[0]
pz = parallel_env(tid, max_steps=3)
obs, infos = pz.reset(seed=0)
steps = 0
while pz.agents:
    obs, rew, term, trunc, infos = pz.step({a: pz.action_space(a).sample() for a in pz.agents})
    steps += 1
assert steps == 3 or any(term.values()), steps

gid = swarm_bench.registry.resolve(tid).gym_id
env = gymnasium.make(gid, max_steps=3)
obs, info = env.reset(seed=0)
done, steps = False, 0
while not done:
    obs, r, te, tr, info = env.step(env.action_space.sample())
    done, steps = te or tr, steps + 1
assert obs.shape == env.observation_space.shape and steps <= 3
print("WHEEL-OK", swarm_bench.__file__)
"""


def _can_build_without_isolation() -> bool:
    try:
        major = int(md.version("setuptools").split(".")[0])
        md.version("wheel")
    except md.PackageNotFoundError:
        return False
    return major >= 69


def _build_wheel(out: Path) -> Path:
    if _can_build_without_isolation():
        cmd = [sys.executable, "-m", "build", "--wheel", "--no-isolation", "--outdir", str(out), str(ROOT)]
    else:  # pip builds in an isolated env with the build requirements of pyproject.toml
        cmd = [sys.executable, "-m", "pip", "wheel", "--no-deps", "-q", "-w", str(out), str(ROOT)]
    subprocess.run(cmd, check=True, capture_output=True, text=True, cwd=out)
    wheels = sorted(out.glob("swarm_bench-*.whl"))
    assert len(wheels) == 1, wheels
    return wheels[0]


def test_wheel_installs_and_runs(tmp_path):
    dist = tmp_path / "dist"
    dist.mkdir()
    wheel = _build_wheel(dist)

    venv = tmp_path / "venv"
    subprocess.run([sys.executable, "-m", "venv", "--without-pip", "--system-site-packages", str(venv)],
                   check=True)
    py = venv / "bin" / "python"
    subprocess.run([sys.executable, "-m", "pip", "--python", str(py), "install", "--no-deps",
                    "--no-index", "-q", str(wheel)], check=True, capture_output=True, text=True)
    purelib = Path(subprocess.run([str(py), "-c", "import sysconfig; print(sysconfig.get_path('purelib'))"],
                                  check=True, capture_output=True, text=True).stdout.strip())
    assert (purelib / "swarm_bench" / "tasks").is_dir(), "wheel lacks the task files"
    # Heavy dependencies come from the current environment (installed after the wheel so
    # pip never saw the checkout's editable install).
    parents = [p for p in {*site.getsitepackages(), sysconfig.get_path("purelib")} if Path(p).is_dir()]
    (purelib / "_swarm_bench_test_parent_env.pth").write_text("\n".join(parents) + "\n")

    run_dir = tmp_path / "elsewhere"
    run_dir.mkdir()
    # A checkout-like layout beside the working folder, with a board and a task file that
    # differ from the installed ones: the installed swarm-bench must not pick them up.
    for sub_dir in ("leaderboard/boards", "tasks"):
        (run_dir / sub_dir).mkdir(parents=True)
    (run_dir / "leaderboard" / "boards" / "swarm-300k.toml").write_text("not = 'a board'\n")
    (run_dir / "tasks" / "catmouse-grid-v0.toml").write_text("not = 'a task'\n")
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "PYTHONHOME")}
    env["JAX_PLATFORMS"] = "cpu"
    ids = swarm_bench.task_ids()
    out = subprocess.run([str(venv / "bin" / "swarm-bench"), "list"], cwd=run_dir, env=env,
                         capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    for tid in ids:
        assert tid in out.stdout
    # The boards ship as package data: a committed submission validates from anywhere.
    sub = ROOT / "leaderboard" / "submissions" / "20261214_ippo"
    val = subprocess.run([str(venv / "bin" / "swarm-bench"), "leaderboard", "validate", "--json", str(sub)],
                         cwd=run_dir, env=env, capture_output=True, text=True, timeout=300)
    assert val.returncode == 0, val.stdout + val.stderr
    assert json.loads(val.stdout), val.stdout
    res = subprocess.run([str(py), "-c", SCRIPT, str(purelib), ",".join(ids)], cwd=run_dir, env=env,
                         capture_output=True, text=True, timeout=240)
    assert res.returncode == 0, res.stdout + res.stderr
    assert "WHEEL-OK" in res.stdout


def test_sdist_and_wheel_pass_twine_check_and_ship_the_data(tmp_path):
    subprocess.run([sys.executable, "-m", "build", "--sdist", "--wheel", "--no-isolation", "--outdir",
                    str(tmp_path), str(ROOT)], check=True, capture_output=True, text=True, cwd=tmp_path)
    dists = sorted(str(p) for p in tmp_path.iterdir() if p.suffix in (".whl", ".gz"))
    assert len(dists) == 2, dists
    res = subprocess.run([sys.executable, "-m", "twine", "check", "--strict", *dists],
                         capture_output=True, text=True, timeout=120)
    assert res.returncode == 0, res.stdout + res.stderr
    (wheel,) = [d for d in dists if d.endswith(".whl")]
    names = set(zipfile.ZipFile(wheel).namelist())
    for data in ("swarm_bench/tasks/catmouse-continuous-v0.toml", "swarm_bench/models/arena.xml",
                 "swarm_bench/boards/swarm-300k.toml", "swarm_bench/py.typed",
                 "swarm_bench/baselines/configs/ippo.toml"):
        assert data in names, f"the wheel lacks {data}"
