"""The XLA CPU deadlock workaround (swarm_bench/_xla_cpu.py) is applied and effective."""

import os
import subprocess
import sys
from importlib.metadata import version

from swarm_bench import _xla_cpu


def _run(code: str, env_extra: dict[str, str]) -> str:
    env = {k: v for k, v in os.environ.items() if k != "XLA_FLAGS"}
    env.update(env_extra)
    out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    return out.stdout.strip()


def test_flag_added_on_import_only_for_jaxlib_010_and_respects_user_choice():
    code = "import os, swarm_bench; print(os.environ.get('XLA_FLAGS', ''))"
    flags = _run(code, {"JAX_PLATFORMS": "cpu"})
    assert (_xla_cpu.FLAG in flags) == version("jaxlib").startswith("0.10.")
    assert _run(code, {"SWARM_BENCH_NO_XLA_WORKAROUND": "1"}) == ""
    mine = "--xla_cpu_enable_concurrency_optimized_scheduler=true"
    assert _run(code, {"XLA_FLAGS": mine}) == mine


def test_program_that_deadlocked_without_the_flag_finishes(tmp_path):
    # Without the workaround this exact command hung forever on jaxlib 0.10.2 (2-core CPU).
    cmd = [sys.executable, "-m", "swarm_bench.cli", "train", "catmouse-grid", "--algo", "ppo",
           "--seeds", "5", "--steps", "20000", "--eval-episodes", "0", "--no-progress",
           "--out", str(tmp_path / "run")]
    env = {k: v for k, v in os.environ.items() if k != "XLA_FLAGS"}
    env["JAX_PLATFORMS"] = "cpu"
    done = subprocess.run(cmd, env=env, capture_output=True, text=True, timeout=240)
    assert done.returncode == 0, done.stderr[-2000:]
    assert (tmp_path / "run" / "metrics.jsonl").exists()
