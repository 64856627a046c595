"""What a new user meets first: the README's commands, the lock, the version, clean stdout.

These tests read the files a user reads (README.md, pyproject.toml, requirements/*.lock,
.ci/run) and check that they agree with each other and with the code.
"""

from __future__ import annotations

import importlib.metadata as md
import importlib.util
import json
import os
import re
import signal
import subprocess
import sys
import time
import tomllib
from pathlib import Path

import pytest
from packaging.requirements import Requirement
from packaging.version import Version

import swarm_bench

ROOT = Path(__file__).resolve().parents[1]
README = (ROOT / "README.md").read_text(encoding="utf-8")
PYPROJECT = tomllib.loads((ROOT / "pyproject.toml").read_text(encoding="utf-8"))
SWARM_BENCH = str(Path(sys.executable).parent / "swarm-bench")
# The lock reader of scripts/drift_check.py (a script, not a package module).
_spec = importlib.util.spec_from_file_location("drift_check", ROOT / "scripts" / "drift_check.py")
_drift = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(_drift)


def _section(title: str) -> str:
    start = README.index(f"## {title}")
    end = README.find("\n## ", start + 1)
    return README[start:end if end > 0 else None]


def _blocks(text: str, lang: str) -> list[str]:
    return [b.strip() for b in re.findall(rf"```{lang}\n(.*?)```", text, flags=re.S)]


def _lock(name: str) -> dict[str, tuple[str, list[str]]]:
    """``{package: (version, hashes)}`` of the pins in requirements/<name> that apply here."""
    return _drift.lock_pins(ROOT / "requirements" / name)


# --- the two commands -----------------------------------------------------------------

def test_quickstart_has_exactly_two_commands_and_ci_runs_the_test_one_verbatim():
    commands = _blocks(_section("Quickstart"), "bash")
    assert len(commands) == 2, commands
    main_job, tests = commands
    assert "swarm-bench train catmouse-continuous" in main_job and "requirements/run.lock" in main_job
    ci = (ROOT / ".ci" / "run").read_text(encoding="utf-8").splitlines()
    assert tests in [line.strip() for line in ci], f"{tests!r} is not a line of .ci/run"
    # The two commands install into different virtualenvs, so neither reuses the other's.
    script = (ROOT / "scripts" / "test.sh").read_text(encoding="utf-8")
    assert "python3 -m venv .venv " in main_job and "VENV=.venv-test" in script
    assert "--require-hashes -r requirements/dev.lock" in script
    # CI also runs the upstream-drift check.
    assert any("scripts/drift_check.py" in line for line in ci)


def test_readme_library_snippet_runs_verbatim():
    (snippet,) = _blocks(_section("Using it"), "python")
    scope: dict = {}
    exec(compile(snippet, "README.md", "exec"), scope)  # noqa: S102 - our own README
    ts = scope["ts"]
    env = scope["env"]
    assert ts.obs.shape == (env.num_agents, *env.observation_space.shape[-1:])
    assert ts.reward.shape == (env.num_agents,)


# --- the lock -------------------------------------------------------------------------

@pytest.mark.parametrize("lock", ["run.lock", "dev.lock"])
def test_lock_pins_every_dependency_within_the_pyproject_ranges_with_hashes(lock):
    pins = _lock(lock)
    reqs = [Requirement(r) for r in PYPROJECT["project"]["dependencies"]]
    # Both locks carry the render extra: the Quickstart writes the .mp4/.gif/.png the docs show.
    reqs += [Requirement(r) for r in PYPROJECT["project"]["optional-dependencies"]["render"]]
    if lock == "dev.lock":
        reqs += [Requirement(r) for r in PYPROJECT["project"]["optional-dependencies"]["dev"]
                 if not r.startswith("swarm-bench")]
    for req in reqs:
        name = re.sub(r"[-_.]+", "-", req.name).lower()
        assert name in pins, f"{lock} does not pin {name}: regenerate it with scripts/lock.sh"
        version, hashes = pins[name]
        assert Version(version) in req.specifier, f"{lock}: {name}=={version} is outside {req.specifier}"
    assert all(h for _, h in pins.values()), f"{lock} has pins without hashes"


def test_run_lock_agrees_with_dev_lock_and_with_this_environment():
    run, dev = _lock("run.lock"), _lock("dev.lock")
    assert {k: v[0] for k, v in run.items()} == {k: dev[k][0] for k in run}
    # The tests run on the locked set (scripts/test.sh installs dev.lock): if this fails, the
    # environment drifted from the lock and our numbers are not the ones we measured.
    for name in ("jax", "jaxlib", "mujoco", "mujoco-mjx", "flax", "optax", "numpy"):
        assert md.version(name) == dev[name][0], f"{name} {md.version(name)} installed, {dev[name][0]} locked"


#: A line may name the index install only to say that it fails.
_SAYS_NOT_THERE = re.compile(r"not on the package index|finds nothing|find nothing|cannot be the")


def test_no_file_tells_a_user_to_install_swarm_bench_from_the_package_index():
    # swarm-bench is not on PyPI: `pip install swarm-bench` or `swarm-bench[render]` fails.
    from_index = re.compile(r"pip install (?:-{1,2}[\w-]+ )*['\"]?swarm[-_]bench\b")
    files = [ROOT / "README.md", *sorted((ROOT / "docs").rglob("*.md")),
             *sorted((ROOT / "swarm_bench").rglob("*.py")), *sorted((ROOT / "baselines").rglob("*.py")),
             *sorted((ROOT / "scripts").glob("*"))]
    bad = [f"{p.relative_to(ROOT)}:{n}" for p in files if p.is_file()
           for n, line in enumerate(p.read_text(encoding="utf-8", errors="replace").splitlines(), 1)
           if (from_index.search(line) or "'swarm-bench[" in line) and not _SAYS_NOT_THERE.search(line)]
    assert bad == [], f"install from the index named at {bad}: say how it installs from a clone instead"
    assert from_index.search("pip install 'swarm-bench[render]'")  # the pattern catches the old hint


def test_the_google_cloud_chain_documented_as_unused_is_never_imported():
    # docs/install.md: orbax-checkpoint, gcsfs, google-cloud-storage, grpcio and aiohttp come
    # with flax but are never imported. Import what train, eval and render use, and look.
    code = ("import sys, swarm_bench, swarm_bench.gymnasium, swarm_bench.pettingzoo\n"
            "import swarm_bench.rendering.episodes, swarm_bench.baselines.train\n"
            "import swarm_bench.baselines.checkpoint, swarm_bench.leaderboard.validate\n"
            "print(sorted({m.split('.')[0] for m in sys.modules}))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    loaded = set(json.loads(out.stdout.strip().splitlines()[-1].replace("'", '"')))
    assert "jax" in loaded and "flax" in loaded
    assert not loaded & {"orbax", "gcsfs", "aiohttp", "grpc", "google"}, loaded & {"orbax", "gcsfs", "grpc"}
    install = (ROOT / "docs" / "install.md").read_text(encoding="utf-8")
    for heavy in ("gcsfs", "google-cloud-storage", "grpcio", "aiohttp", "orbax-checkpoint"):
        assert heavy in install and heavy in {n for n in _lock("run.lock")}, heavy


def test_mujoco_and_mjx_can_only_be_a_matching_pair():
    deps = {Requirement(r).name: Requirement(r).specifier for r in PYPROJECT["project"]["dependencies"]}
    # mujoco-mjx 3.17 declares only mujoco >= 3.17.0.dev0; our caps are what keep pip from
    # pairing it with mujoco 4.1 (MjModel.geom_solmix AttributeError in mjx.put_model).
    assert Version("4.1.0") not in deps["mujoco"] and Version("4.0.1") in deps["mujoco"]
    assert Version("4.1.0") not in deps["mujoco-mjx"] and Version("3.17.0") in deps["mujoco-mjx"]


# --- version, stdout, interrupts ------------------------------------------------------

def test_version_lives_in_one_place():
    assert md.version("swarm-bench") == swarm_bench.__version__
    out = subprocess.run([SWARM_BENCH, "--version"], capture_output=True, text=True, timeout=60)
    assert out.returncode == 0 and out.stdout.strip() == f"swarm-bench {swarm_bench.__version__}"


def test_json_output_is_the_only_thing_on_stdout(tmp_path):
    # mujoco-mjx prints "Failed to import warp" on import when warp-lang is absent; that
    # must never reach our stdout (swarm_bench/_mjx.py captures it).
    subs = str(ROOT / "leaderboard" / "submissions")
    res = subprocess.run([SWARM_BENCH, "leaderboard", "validate", "--json", subs],
                         capture_output=True, text=True, timeout=300, cwd=tmp_path)
    report = json.loads(res.stdout)
    assert res.returncode == 0, res.stderr
    assert report and isinstance(report, (list, dict))
    lst = subprocess.run([SWARM_BENCH, "list"], capture_output=True, text=True, timeout=300, cwd=tmp_path)
    assert "Failed to import" not in lst.stdout and lst.stdout.splitlines()[0].startswith("id")


def _sigint_default() -> None:
    """In the child before exec: SIGINT back to its default. A test run started in the
    background of a non-interactive shell inherits SIGINT ignored, and Python then installs no
    KeyboardInterrupt handler, so the signal this test sends would do nothing."""
    signal.signal(signal.SIGINT, signal.SIG_DFL)


def test_ctrl_c_during_train_exits_cleanly_with_the_resume_command(tmp_path):
    run_dir = tmp_path / "run"
    # Steps enough that training cannot end before the signal (with the suite's shared
    # compilation cache the program may load instead of compiling).
    env = {**os.environ, "JAX_PLATFORMS": "cpu", "PYTHONUNBUFFERED": "1"}
    proc = subprocess.Popen([SWARM_BENCH, "train", "catmouse-grid", "--steps", "100000000", "--no-progress",
                             "--eval-episodes", "0", "--out", str(run_dir), "num_envs=8"],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env,
                            preexec_fn=_sigint_default)
    deadline = time.time() + 240
    seen = []
    for line in proc.stdout:  # wait until training has really started
        seen.append(line)
        if "compiled" in line or time.time() > deadline:
            break
    proc.send_signal(signal.SIGINT)
    out, err = proc.communicate(timeout=120)
    assert any("compiling the training step" in s for s in seen), "".join(seen)
    assert proc.returncode == 130, err
    assert "Traceback" not in err
    assert f"swarm-bench train --resume {run_dir}" in err
    assert len(err.strip().splitlines()) == 1, err
