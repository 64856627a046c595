"""Share an experiment grid out to several worker processes on one machine.

Why workers: XLA compiles one program at a time per process, on the host CPU. A grid of
a hundred distinct configurations (the paper's) compiled one after another spends longer
compiling than its whole training takes on a GPU. ``N`` workers on one GPU compile ``N``
programs at once on the host's cores while the others train, and they interleave their
(small, launch-bound) GPU work.

How they share: every worker walks the same ordered list of runs and takes a run only if
it can take its claim lock, ``OUT/claims/<run_id>.lock`` (an exclusive, non-blocking
``flock``). A lock dies with its process, so a killed worker never leaves a stale claim:
rerunning the same command resumes its run. Finished runs are skipped as in a single
process (:func:`.runner.run_plan`), so results do not depend on the number of workers:
each run is still one process's seed-vmapped training.
"""

from __future__ import annotations

import os
import subprocess
import sys
import threading
import time
from collections.abc import Callable, Sequence
from typing import Any

# The claim locks and the sessions log belong to the runner's loop; re-exported here, where
# the workers' side of the protocol is described. (The runner does not import this module.)
from swarm_bench.experiments.runner import CLAIMS_DIR, log_session, release, try_claim  # noqa: F401

#: Share of the GPU's memory the workers may take in all (each gets ``1 / N`` of it).
GPU_MEMORY_SHARE = 0.9


def auto_jobs() -> int:
    """Workers for ``--jobs auto``: half the host's cores (at most 8) with an NVIDIA GPU, else 1.

    On a CPU the workers would compete for the same cores that train; on a GPU host the
    cores are idle while the device trains, so they compile. Detected without importing
    JAX (which would claim GPU memory in the parent process).
    """
    if not os.path.exists("/dev/nvidiactl"):
        return 1
    return max(1, min(8, (os.cpu_count() or 2) // 2))


def parse_jobs(text: str) -> int:
    """``--jobs`` value: ``"auto"`` (:func:`auto_jobs`) or a positive integer."""
    if text == "auto":
        return auto_jobs()
    try:
        n = int(text)
    except ValueError:
        n = 0
    if n < 1:
        raise ValueError(f"--jobs {text!r} must be 'auto' or a positive number of worker processes, e.g. 8")
    return n


def worker_env(jobs: int, base: dict[str, str] | None = None) -> dict[str, str]:
    """Environment of one of ``jobs`` workers: an equal share of the accelerator's memory.

    JAX preallocates 75% of a GPU per process by default, so a second worker would run
    out of memory; a user's own ``XLA_PYTHON_CLIENT_*`` settings win.
    """
    env = dict(os.environ if base is None else base)
    if "XLA_PYTHON_CLIENT_MEM_FRACTION" not in env and "XLA_PYTHON_CLIENT_PREALLOCATE" not in env:
        env["XLA_PYTHON_CLIENT_MEM_FRACTION"] = f"{GPU_MEMORY_SHARE / jobs:.3f}"
    return env


def worker_command(file: str, out: str, extra: Sequence[str] = ()) -> list[str]:
    """Command line of one worker: ``swarm-bench experiment run FILE --out OUT --worker``."""
    return [sys.executable, "-m", "swarm_bench.cli", "experiment", "run", str(file), "--out", str(out),
            "--worker", "--no-progress", *extra]


def _pump(stream, prefix: str, log: Callable[[str], Any]) -> None:
    for line in iter(stream.readline, ""):
        log(f"{prefix}{line.rstrip()}")
    stream.close()


def run_workers(file: str, out: str, jobs: int, extra: Sequence[str] = (),
                log: Callable[[str], Any] = print, count_done: Callable[[], tuple[int, int]] | None = None,
                poll_s: float = 30.0) -> int:
    """Run ``jobs`` workers over the grid of ``file`` into ``out``; the largest exit code.

    Each worker's lines are logged with a ``[wK]`` prefix; every ``poll_s`` seconds one
    line says how many runs of the whole grid are done (``count_done() -> (done, total)``).
    """
    if jobs < 1:
        raise ValueError(f"--jobs {jobs}: need at least 1 worker")
    procs, pumps = [], []
    t0 = time.time()
    for k in range(jobs):
        p = subprocess.Popen(worker_command(file, out, extra), env=worker_env(jobs), text=True,
                             stdout=subprocess.PIPE, stderr=subprocess.STDOUT, bufsize=1)
        th = threading.Thread(target=_pump, args=(p.stdout, f"[w{k}] ", log), daemon=True)
        th.start()
        procs.append(p)
        pumps.append(th)
    next_report = t0 + poll_s
    try:
        while any(p.poll() is None for p in procs):
            time.sleep(min(poll_s, 1.0))
            if count_done is not None and time.time() >= next_report:
                next_report += poll_s
                done, total = count_done()
                log(f"grid: {done}/{total} runs done after {time.time() - t0:.0f} s ({jobs} workers)")
    except KeyboardInterrupt:
        for p in procs:
            p.terminate()
        raise
    for th in pumps:
        th.join(timeout=5)
    rc = max(p.wait() for p in procs)
    log_session(out, {"process": "parent", "workers": jobs, "wall_s": round(time.time() - t0, 1),
                      "exit_code": rc})
    return rc
