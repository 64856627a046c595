"""Run every cell of a :class:`~.spec.Plan`, resumably, into one output directory.

Layout of ``OUT``::

    plan.json             the validated plan (what the report reads)
    runs/<run_id>/        one ordinary run directory per distinct cell (swarm-bench train's
                          layout); all seeds of the cell train vmapped in this one run
    runs/<run_id>/experiment_done.json   written atomically when the run finished
    jax-cache/            JAX's persistent compilation cache (unless --cache-dir)

What makes a rerun cheap:

- a finished cell (``experiment_done.json`` naming its run id) is skipped;
- an interrupted cell (``config.json`` but no marker) continues from its newest checkpoint
  through :func:`swarm_bench.baselines.driver.resume_run`, so its numbers are those of an
  uninterrupted run;
- identical cells of different experiments share one run directory (one training);
- cells run in an order that keeps those of one task and algorithm together, and every
  compiled program goes to the persistent compilation cache, so a second process (a
  resume, a rerun after adding seeds elsewhere) loads it instead of compiling again.
"""

from __future__ import annotations

import json
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

from swarm_bench.core.io import append_jsonl, atomic_write_json, try_lock, unlock
from swarm_bench.experiments.reduce import write_reductions
from swarm_bench.experiments.spec import Cell, Plan

DONE_NAME = "experiment_done.json"
#: One line per ``experiment run`` process (a single process, a worker, or the parent of workers).
SESSIONS_NAME = "sessions.jsonl"
#: Folder of the per-run claim locks of ``--jobs`` workers (:func:`try_claim`).
CLAIMS_DIR = "claims"


def enable_compilation_cache(cache_dir: str | Path) -> Path:
    """Point JAX's persistent compilation cache at ``cache_dir`` (created if needed).

    Programs that took at least 0.5 s to compile are kept; the cache is keyed by the
    program and the jax/XLA versions, so a stale entry is never used.
    """
    import jax

    path = Path(cache_dir).absolute()
    path.mkdir(parents=True, exist_ok=True)
    jax.config.update("jax_compilation_cache_dir", str(path))
    jax.config.update("jax_persistent_cache_min_compile_time_secs", 0.5)
    return path


def log_session(out: str | Path, row: dict[str, Any]) -> None:
    """Append one ``experiment run`` session's summary to ``OUT/sessions.jsonl`` (with its end time)."""
    append_jsonl(Path(out) / SESSIONS_NAME, [{"ended": time.strftime("%Y-%m-%dT%H:%M:%S%z"), **row}])


def try_claim(out: str | Path, run_id: str) -> int | None:
    """Take ``run_id``'s claim lock ``OUT/claims/<run_id>.lock`` (:func:`swarm_bench.core.io.try_lock`).

    Returns the descriptor holding it, or None when another worker holds it. It lives here,
    beside the loop that uses it, so :mod:`.workers` imports the runner and not the reverse.
    """
    d = Path(out) / CLAIMS_DIR
    d.mkdir(parents=True, exist_ok=True)
    return try_lock(d / f"{run_id}.lock")


def release(fd: int | None) -> None:
    """Release a claim taken by :func:`try_claim` (None is a no-op)."""
    unlock(fd)


def run_dir_of(out: Path, run_id: str) -> Path:
    """Run directory of ``run_id`` inside the experiment output ``out``."""
    return Path(out) / "runs" / run_id


def status(out: Path, run_id: str) -> str:
    """``"done"``, ``"partial"`` (started, not finished) or ``"todo"``."""
    d = run_dir_of(out, run_id)
    try:
        if json.loads((d / DONE_NAME).read_text()).get("run_id") == run_id:
            return "done"
    except (OSError, ValueError, AttributeError):
        pass
    return "partial" if (d / "config.json").is_file() else "todo"


def ordered_runs(plan: Plan) -> list[tuple[str, Cell]]:
    """Distinct runs ``(run_id, first cell)``, grouped by task, algorithm and rule set.

    Runs of one task and algorithm build the same kind of program, so keeping them
    adjacent keeps the in-process caches (compiled steps, evaluators) warm.
    """
    runs = [(rid, cells[0]) for rid, cells in plan.runs().items()]
    return sorted(runs, key=lambda rc: (rc[1].task, rc[1].algo, rc[1].rules, rc[0]))


def parse_shard(text: str | None) -> tuple[int, int] | None:
    """``"K/N"`` -> ``(K, N)`` with ``0 <= K < N`` (``ValueError`` naming the fix); None stays None."""
    if text is None:
        return None
    try:
        k, n = (int(x) for x in text.split("/"))
    except ValueError:
        raise ValueError(f"--shard {text!r} must be K/N, e.g. 0/8 for the first of 8 processes") from None
    if not 0 <= k < n:
        raise ValueError(f"--shard {text!r}: need 0 <= K < N, e.g. 0/8 .. 7/8")
    return k, n


def shard_runs(runs: list[tuple[str, Cell]], shard: tuple[int, int] | None) -> list[tuple[str, Cell]]:
    """The runs of shard ``(K, N)``: every N-th run from the K-th, in :func:`ordered_runs` order.

    N processes with K = 0..N-1 (one per GPU: ``CUDA_VISIBLE_DEVICES=K``) share out the
    grid without overlap; each run directory's lock keeps two processes off one run anyway.
    """
    if shard is None:
        return runs
    k, n = shard
    return runs[k::n]


def write_plan(out: Path, plan: Plan) -> None:
    """Write ``out/plan.json``; an existing plan's runs must all be in ``plan``.

    Extending a grid (more variants, algorithms, tasks) into the same directory is fine: run
    directories are named by what they compute. A plan that drops runs (another budget,
    other seeds) is refused, so a report never silently loses finished runs.
    """
    out.mkdir(parents=True, exist_ok=True)
    path = out / "plan.json"
    new = plan.to_json()
    if path.is_file():
        try:
            old = json.loads(path.read_text())
        except ValueError:
            old = {}
        old_ids = {c["run_id"] for c in old.get("cells", [])}
        dropped = old_ids - {c["run_id"] for c in new["cells"]}
        if dropped:
            raise ValueError(f"{out} holds another experiment grid: {len(dropped)} of its {len(old_ids)} "
                             f"runs are not in this one (e.g. {sorted(dropped)[0]}); use another --out, or "
                             "the same seeds and budget")
    atomic_write_json(path, new)


def run_plan(plan: Plan, out: str | Path, progress: bool = True, log: Callable[[str], Any] = print,
             cache_dir: str | Path | None = None, shard: tuple[int, int] | None = None,
             claim: bool = False) -> dict[str, int]:
    """Train every run of ``plan`` (of ``shard``, see :func:`shard_runs`) not yet finished.

    Returns counts of what happened.

    ``{"runs": N, "skipped": finished before, "resumed": continued, "started": new,
    "claimed": taken by another worker}``. With ``claim`` (one of several workers, see
    :mod:`.workers`) a run whose claim lock another process holds is left to it.
    Each run's own progress bar shows its env steps; one line per run shows where the
    whole grid stands (runs done / total, elapsed, an estimate of what is left).
    """
    out = Path(out)
    write_plan(out, plan)
    enable_compilation_cache(cache_dir if cache_dir is not None else out / "jax-cache")
    runs = shard_runs(ordered_runs(plan), shard)
    counts = {"runs": len(runs), "skipped": 0, "resumed": 0, "started": 0, "claimed": 0}
    todo_steps = {rid: cell.env_steps * len(cell.seeds) for rid, cell in runs if status(out, rid) != "done"}
    total_steps, done_steps, t0 = sum(todo_steps.values()), 0, time.time()
    for i, (rid, cell) in enumerate(runs, 1):
        st = status(out, rid)
        where = f"[{i}/{len(runs)}] {cell.task} {cell.algo} ({cell.rules}; {cell.experiment}: {cell.variant})"
        if st == "done":
            counts["skipped"] += 1
            log(f"{where}: done before, skipped")
            continue
        fd = try_claim(out, rid) if claim else None
        if claim and fd is None:
            counts["claimed"] += 1
            continue
        try:
            _run_one(out, rid, cell, where, progress, log, done_steps, total_steps, t0, counts)
        finally:
            release(fd)
        done_steps += todo_steps[rid]
    log_session(out, {"process": "worker" if claim else "single", "wall_s": round(time.time() - t0, 1),
                      **counts})
    log(f"experiment: {counts['runs']} runs ({counts['skipped']} already done, {counts['resumed']} resumed, "
        f"{counts['started']} started, {counts['claimed']} left to other workers) "
        f"in {time.time() - t0:.0f} s -> {out}")
    return counts


def _run_one(out: Path, rid: str, cell: Cell, where: str, progress: bool, log: Callable[[str], Any],
             done_steps: int, total_steps: int, t0: float, counts: dict[str, int]) -> None:
    """Start or resume one run and mark it done."""
    from swarm_bench.baselines.driver import resume_run, start_run
    from swarm_bench.baselines.run import new_run

    st = status(out, rid)  # again under the claim: another worker may have finished or started it
    if st == "done":
        counts["skipped"] += 1
        return
    elapsed = time.time() - t0
    left = elapsed / max(done_steps, 1) * (total_steps - done_steps) / 60
    eta = f", about {left:.1f} min left" if done_steps else ""
    log(f"{where}: {'resuming' if st == 'partial' else 'starting'} "
        f"({done_steps:,}/{total_steps:,} env steps of this session done{eta})")
    d = run_dir_of(out, rid)
    if st == "partial":
        resume_run(d, progress=progress, log=log)
        counts["resumed"] += 1
    else:
        run_cfg, env, setup = new_run(cell.task, dict(cell.task_overrides), cell.algo,
                                      dict(cell.algo_overrides), list(cell.seeds), cell.env_steps,
                                      cell.eval_every, cell.eval_episodes)
        run_cfg["experiment_run_id"] = rid
        start_run(d, run_cfg, env, setup, progress=progress, log=log)
        counts["started"] += 1
    # Reduced before the marker: a run marked done always has its reductions, so the big
    # episode log and the checkpoints may be left behind (swarm_bench.jobs carries runs so).
    write_reductions(d)
    atomic_write_json(d / DONE_NAME, {"run_id": rid, "finished": time.strftime("%Y-%m-%dT%H:%M:%S%z")})
