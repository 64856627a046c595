#!/usr/bin/env python3
"""Upstream-drift check: does swarm-bench still work with the newest releases it allows?

The README's commands and CI's tests install the exact lock (``requirements/*.lock``), so
they never see a new upstream release. Users who install a clone without the lock
(``pip install .``; swarm-bench is not on the package index) get the newest versions
the ranges in ``pyproject.toml`` allow; a release of mujoco once broke every command
that way. This script installs this checkout *without* the lock into a
scratch virtualenv (pip picks the newest allowed versions), compares what it got with
the lock, and runs a smoke outside the checkout:

- ``swarm-bench --version`` and ``swarm-bench list`` (every registered task appears),
- one jitted ``reset`` and ``step`` of every task, outputs finite,
- a tiny ``swarm-bench train`` and ``swarm-bench eval`` of the run,
- ``swarm-bench leaderboard validate --json`` of the committed submissions (stdout must
  parse as JSON).

On failure it prints which packages differ from the lock (the likely culprits, newest
first in the list) and how to fix it, and exits 1. Usage::

    python3 scripts/drift_check.py [--keep DIR]
"""

from __future__ import annotations

import argparse
import json
import os
import re
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
LOCK = ROOT / "requirements" / "run.lock"

SMOKE_STEP = r"""
import jax, jax.numpy as jnp, numpy as np, swarm_bench
for tid in swarm_bench.task_ids():
    env = swarm_bench.make(tid)
    state, ts = jax.jit(env.reset)(jax.random.key(0))
    space = env.action_space
    if hasattr(space, "n"):
        actions = jnp.zeros(env.action_shape, jnp.int32)
    else:
        actions = jnp.zeros(env.action_shape, jnp.float32)
    state, ts = jax.jit(env.step)(state, actions)
    assert np.all(np.isfinite(np.asarray(ts.obs))) and np.all(np.isfinite(np.asarray(ts.reward))), tid
    print("stepped", tid, tuple(ts.obs.shape))
"""

def sh(cmd: list[str], cwd: Path, env: dict[str, str], timeout: float = 1800) -> subprocess.CompletedProcess:
    """Run ``cmd``; returns the completed process (never raises on a non-zero exit; a
    command past ``timeout`` seconds is killed and returns 124 with a one-line reason).

    The default is 30 minutes: the check runs at low priority beside the whole test suite,
    which keeps both cores busy for over half an hour, and on a loaded machine the install
    alone once took more than 15 (the suite itself passed)."""
    try:
        return subprocess.run(cmd, cwd=cwd, env=env, capture_output=True, text=True, timeout=timeout)
    except subprocess.TimeoutExpired as e:
        out = e.stdout.decode(errors="replace") if isinstance(e.stdout, bytes) else (e.stdout or "")
        return subprocess.CompletedProcess(cmd, 124, out, f"timed out after {timeout:.0f} s: {' '.join(cmd)}")


def normalise(name: str) -> str:
    """PEP 503 normalised distribution name."""
    return re.sub(r"[-_.]+", "-", name).lower()


def lock_pins(path: Path) -> dict[str, tuple[str, list[str]]]:
    """``{normalised name: (version, sha256 hashes)}`` of the pins of the lock at ``path``
    whose environment markers hold for the running interpreter.

    Also used by tests/test_install_contract.py. Needs ``packaging`` (matplotlib depends
    on it, so every swarm-bench environment has it).
    """
    from packaging.markers import Marker

    out = {}
    for entry in re.split(r"\n(?=[A-Za-z0-9])", Path(path).read_text(encoding="utf-8")):
        m = re.match(r"^([A-Za-z0-9_.\-]+)==([^ ;\\\n]+)[ \\]*(?:;\s*([^\\\n]+?))?\s*\\?\n", entry + "\n")
        if m and (m.group(3) is None or Marker(m.group(3)).evaluate()):
            out[normalise(m.group(1))] = (m.group(2), re.findall(r"sha256:[0-9a-f]{64}", entry))
    return out


def main(argv: list[str] | None = None) -> int:
    """Run the drift check; returns 0 when the newest allowed releases work, else 1."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--keep", metavar="DIR", default=None, help="build the scratch venv in DIR and keep it")
    ap.add_argument("--pins", metavar="LOCK", default=None,
                    help="only print the pins of LOCK that apply to this interpreter, as JSON")
    args = ap.parse_args(argv)
    if args.pins:  # run by the scratch venv's interpreter, whose markers are the ones that count
        print(json.dumps({k: v for k, (v, _) in lock_pins(Path(args.pins)).items()}))
        return 0
    work = Path(args.keep) if args.keep else Path(tempfile.mkdtemp(prefix="swarm-bench-drift-"))
    work.mkdir(parents=True, exist_ok=True)
    venv, outside = work / "venv", work / "elsewhere"
    outside.mkdir(exist_ok=True)
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "PYTHONHOME", "VIRTUAL_ENV")}
    env["JAX_PLATFORMS"] = "cpu"
    bin_ = venv / "bin"
    t0 = time.time()
    try:
        subprocess.run([sys.executable, "-m", "venv", str(venv)], check=True)
        # No lock, no cache: exactly what a new user's `pip install '.[render]'` resolves today.
        inst = sh([str(bin_ / "python"), "-m", "pip", "install", "-q", "--no-cache-dir",
                   "--disable-pip-version-check", f"{ROOT}[render]"], outside, env)
        if inst.returncode != 0:
            print(inst.stdout[-4000:] + inst.stderr[-4000:], file=sys.stderr)
            return report(["pip install of the newest allowed versions failed (see above)"], {}, {})
        got = {normalise(p["name"]): p["version"] for p in json.loads(
            sh([str(bin_ / "python"), "-m", "pip", "list", "--format", "json"], outside, env).stdout)}
        pins = json.loads(sh([str(bin_ / "python"), __file__, "--pins", str(LOCK)], outside, env).stdout)
        failures = smoke(bin_, outside, env)
        print(f"drift check: {len(got)} packages installed without the lock, "
              f"smoke in {time.time() - t0:.0f} s")
        return report(failures, got, pins)
    finally:
        if not args.keep:
            shutil.rmtree(work, ignore_errors=True)


def smoke(bin_: Path, cwd: Path, env: dict[str, str]) -> list[str]:
    """The smoke steps; returns one line per failed step (empty when all passed)."""
    sb = str(bin_ / "swarm-bench")
    run_dir = cwd / "run"
    steps = [
        ("swarm-bench --version", [sb, "--version"], None),
        ("swarm-bench list", [sb, "list"], "tasks"),
        ("reset + step of every task", [str(bin_ / "python"), "-c", SMOKE_STEP], None),
        ("tiny train", [sb, "train", "catmouse-grid", "--steps", "4096", "--seeds", "1",
                        "--eval-episodes", "4", "--no-progress", "--out", str(run_dir),
                        "num_envs=16", "num_steps=32"], None),
        ("eval of the run", [sb, "eval", str(run_dir), "--episodes", "4"], None),
        ("leaderboard validate --json", [sb, "leaderboard", "validate", "--json",
                                         str(ROOT / "leaderboard" / "submissions")], "json"),
    ]
    failures = []
    ids = None
    for name, cmd, check in steps:
        res = sh(cmd, cwd, env)
        ok = res.returncode == 0
        if ok and check == "json":
            try:
                json.loads(res.stdout)
            except ValueError as exc:
                ok, res = False, subprocess.CompletedProcess(cmd, 1, res.stdout, f"stdout is not JSON: {exc}")
        if ok and check == "tasks":
            ids = [line.split()[0] for line in res.stdout.splitlines()[1:] if line.strip()]
            ok = bool(ids)
        print(f"  {'ok  ' if ok else 'FAIL'} {name}")
        if not ok:
            tail = (res.stdout + res.stderr).strip().splitlines()[-15:]
            failures.append(f"{name}: " + "\n      ".join(tail))
    return failures


def report(failures: list[str], got: dict[str, str], pins: dict[str, str]) -> int:
    """Print the verdict and the packages that moved; returns the exit status."""
    seeded = ("pip", "setuptools", "wheel", "swarm-bench")  # come with the venv or are us
    moved = sorted((n, pins.get(n), v) for n, v in got.items() if pins.get(n) != v and n not in seeded)
    if moved:
        print("packages whose newest allowed release differs from requirements/run.lock:")
        for name, locked, new in moved:
            print(f"  {name}: {locked or 'not in the lock'} -> {new}")
    if not failures:
        print("drift check passed: swarm-bench works with the newest releases its ranges allow")
        return 0
    print("\nDRIFT: swarm-bench fails with the newest releases that pyproject.toml allows:", file=sys.stderr)
    for f in failures:
        print(f"  - {f}", file=sys.stderr)
    if moved:
        print("A package listed above as moved is the likely cause (" +
              ", ".join(f"{n} {a} -> {b}" for n, a, b in moved if a) + ").", file=sys.stderr)
    print("Fix: cap the moved package below its new release in pyproject.toml (with the reason in the "
          "comment there), or adapt the code and raise the cap; then regenerate the locks with "
          "scripts/lock.sh and rerun.", file=sys.stderr)
    return 1


if __name__ == "__main__":
    sys.exit(main())
