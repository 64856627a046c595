"""One run of an experiment job: continue a grid for at most a time budget, then pack it.

``python -m swarm_bench.jobs experiment FILE --state S --out O`` (scripts/gpu/paper.sh,
flagship.sh, swarm-train.sh) does, on a fresh machine:

1. unpack the previous run's state (``S/state.tar.xz``: the finished runs, reduced, the
   interrupted runs with their newest checkpoint, the compilation cache) into a work folder;
2. ``swarm-bench experiment run FILE`` into it, in its own process group, for at most
   ``--budget-s`` seconds; then stop it (SIGTERM to the group, SIGKILL 20 s later): finished
   runs are kept, a run cut mid-way resumes from its newest checkpoint next time;
3. ``swarm-bench experiment report`` of what is finished;
4. write into ``O``: ``state.tar.xz.part0`` (``.part1``: the next state, at most 30 MB in
   parts of at most 15 MB: finished runs slimmed
   to the files the report reads, :mod:`swarm_bench.experiments.reduce`, then interrupted
   runs, then the compilation cache, each kept whole or dropped), ``report.md``,
   ``summary.json`` (the report's numbers), ``figures.tar`` (the report's PNGs),
   ``progress.json`` and ``log.txt``; and print what is done and what is left.

The exit code is 0 when the run did its work (finished or not), 1 on an error.
"""

from __future__ import annotations

import os
import shutil
import signal
import subprocess
import sys
import tarfile
import time
from pathlib import Path
from typing import Any

from swarm_bench.jobs.state import STATE_NAME, check_outputs, pack_state, state_parts, unpack_state

#: The log that comes back is cut to its last this many bytes.
LOG_TAIL = 8 * 2**20


def _files(d: Path) -> list[Path]:
    return sorted(p for p in d.rglob("*") if p.is_file() and not p.is_symlink())


def _partial_files(run_dir: Path) -> list[Path]:
    """What an interrupted run needs to resume: every file but older checkpoints."""
    from swarm_bench.baselines.checkpoint import list_checkpoints

    try:
        ckpts = list_checkpoints(run_dir / "checkpoints")
    except (OSError, ValueError):
        ckpts = []
    older = set(ckpts[:-1])
    return [p for p in _files(run_dir) if p not in older and p.name != ".lock"]


def state_groups(work: Path, exp: Path) -> list[tuple[str, list[Path]]]:
    """The next state's groups in priority order (see :func:`swarm_bench.jobs.state.pack_state`).

    One group for the plan and sessions log, one per finished run (slimmed), one per
    interrupted run that has a checkpoint, then one per compilation-cache entry.
    """
    from swarm_bench.experiments.reduce import slim_copy
    from swarm_bench.experiments.runner import status

    slim = work / "slim"
    shutil.rmtree(slim, ignore_errors=True)
    groups: list[tuple[str, list[Path]]] = []
    top = [exp / n for n in ("plan.json", "sessions.jsonl") if (exp / n).is_file()]
    groups.append(("plan", top))
    runs = sorted(p for p in (exp / "runs").iterdir() if p.is_dir()) if (exp / "runs").is_dir() else []
    partial = []
    for d in runs:
        st = status(exp, d.name)
        if st == "done":
            dest = slim / "exp" / "runs" / d.name
            slim_copy(d, dest)
            groups.append((f"run {d.name}", _files(dest)))
        elif st == "partial" and (d / "checkpoints").is_dir():
            partial.append((f"partial {d.name}", _partial_files(d)))
    groups += partial
    cache = work / "jax-cache"
    if cache.is_dir():
        groups += [(f"cache {p.name}", [p]) for p in _files(cache)]
    return groups


def _relocate(groups: list[tuple[str, list[Path]]], work: Path) -> list[tuple[str, list[Path]]]:
    """Slimmed copies live under ``work/slim``; give every file its path relative to the
    state's root (``exp/...`` or ``jax-cache/...``) by packing from a mirror folder."""
    mirror = work / "pack"
    shutil.rmtree(mirror, ignore_errors=True)
    out = []
    for name, files in groups:
        mapped = []
        for f in files:
            rel = f.relative_to(work / "slim") if (work / "slim") in f.parents else f.relative_to(work)
            dst = mirror / rel
            dst.parent.mkdir(parents=True, exist_ok=True)
            if not dst.exists():
                os.link(f, dst) if f.stat().st_dev == mirror.stat().st_dev else shutil.copyfile(f, dst)
            mapped.append(dst)
        out.append((name, mapped))
    return out


def run_job(file: str, state: str | None, out: str, budget_s: float, jobs: str = "auto",
            seeds: int | None = None, steps: int | None = None, work: str | None = None,
            name: str = "experiment") -> int:
    """One run of an experiment job (module docstring); returns the exit code."""
    out_dir = Path(out)
    out_dir.mkdir(parents=True, exist_ok=True)
    work_dir = Path(work) if work else Path(f"/tmp/swarm-bench-job-{name}")
    shutil.rmtree(work_dir, ignore_errors=True)
    work_dir.mkdir(parents=True)
    exp = work_dir / "exp"
    log_path = work_dir / "log.txt"
    t0 = time.time()

    def say(msg: str) -> None:
        line = f"[{name} {time.time() - t0:5.0f} s] {msg}"
        print(line, flush=True)
        with open(log_path, "a") as f:
            f.write(line + "\n")

    parts = state_parts(state)
    if not parts:
        say(f"fresh start (no {STATE_NAME}.part0 in {state!r})")
    else:
        n = unpack_state(parts, work_dir)
        say(f"state: {n} files unpacked from {len(parts)} part(s) in {state}")
    cmd = [sys.executable, "-m", "swarm_bench.cli", "experiment", "run", file, "--out", str(exp),
           "--jobs", jobs, "--no-progress", "--cache-dir", str(work_dir / "jax-cache")]
    cmd += [f"--seeds={seeds}"] if seeds is not None else []
    cmd += [f"--steps={steps}"] if steps is not None else []
    say("running: " + " ".join(cmd[2:]) + f" (budget {budget_s:.0f} s)")
    with open(log_path, "a") as logf:
        proc = subprocess.Popen(cmd, stdout=logf, stderr=subprocess.STDOUT, start_new_session=True)
        try:
            rc = proc.wait(timeout=max(1.0, budget_s - (time.time() - t0)))
            stopped = False
        except subprocess.TimeoutExpired:
            stopped = True
            os.killpg(proc.pid, signal.SIGTERM)
            try:
                rc = proc.wait(timeout=20)
            except subprocess.TimeoutExpired:
                os.killpg(proc.pid, signal.SIGKILL)
                rc = proc.wait()
        # Workers of the group that outlived their parent are ended too.
        try:
            os.killpg(proc.pid, signal.SIGKILL)
        except ProcessLookupError:
            pass
    say(f"experiment run {'stopped at the budget' if stopped else f'ended with exit code {rc}'}")
    progress = _progress(file, exp, seeds, steps)
    report_rc = _report(exp, out_dir, say)
    groups = _relocate(state_groups(work_dir, exp), work_dir)
    packed = pack_state(work_dir / "pack", groups, out_dir)
    dropped_runs = [g for g in packed["dropped"] if not g.startswith("cache ")]
    cache_kept = sum(g.startswith("cache ") for g in packed["kept"])
    say(f"state: {len(packed['kept'])} groups kept ({cache_kept} cache entries), "
        f"{len(packed['dropped'])} dropped{': ' + ', '.join(dropped_runs[:5]) if dropped_runs else ''}")
    progress.update(wall_s=round(time.time() - t0, 1), stopped_at_budget=stopped, run_exit_code=rc,
                    report_exit_code=report_rc, state_dropped=packed["dropped"][:50])
    from swarm_bench.core.io import atomic_write_json

    left = progress["runs"] - progress["done"]
    # Only an interrupted run that reached a checkpoint travels; the others start again.
    resumable = sum(g.startswith("partial ") for g in packed["kept"])
    progress["resumable"] = resumable
    atomic_write_json(out_dir / "progress.json", progress)
    say(f"done {progress['done']}/{progress['runs']} runs"
        + (f"; left: {left} ({progress['partial']} interrupted: {resumable} resume from a checkpoint, "
           f"{progress['partial'] - resumable} start again). Run the job again with "
           f"{', '.join(packed['parts'])} of {out_dir} in its state folder" if left
           else "; the grid is complete"))
    _copy_log(log_path, out_dir / "log.txt")
    probs = check_outputs(out_dir)
    if probs:
        print(f"warning: the output folder would not come back whole: {'; '.join(probs)}", file=sys.stderr)
    failed = (not stopped and rc != 0 and left) or report_rc != 0
    return 1 if failed else 0


def _progress(file: str, exp: Path, seeds: int | None, steps: int | None) -> dict[str, Any]:
    from swarm_bench.experiments.runner import status
    from swarm_bench.experiments.spec import load_plan

    plan = load_plan(file, seeds=seeds, env_steps=steps)
    sts = [status(exp, rid) for rid in plan.runs()]
    return {"file": file, "runs": len(sts), "done": sts.count("done"), "partial": sts.count("partial"),
            "todo": sts.count("todo")}


def _report(exp: Path, out_dir: Path, say) -> int:
    """``experiment report`` of what is done, copied into ``out_dir`` (report.md, summary.json,
    figures.tar with the PNGs); its exit code (0 when nothing is finished yet)."""
    if not (exp / "plan.json").is_file():
        say("no plan yet: no report")
        return 0
    from swarm_bench.experiments.report import write_report

    try:
        md = write_report(exp, figures=True)
    except Exception as exc:  # the report must not cost the state: say it, pack anyway
        say(f"report failed: {type(exc).__name__}: {exc}")
        return 1
    shutil.copyfile(md, out_dir / "report.md")
    shutil.copyfile(md.parent / "summary.json", out_dir / "summary.json")
    with tarfile.open(out_dir / "figures.tar", "w") as tar:
        for p in sorted((md.parent / "figures").glob("*.png")):
            tar.add(p, arcname=p.name)
    say(f"report: {md}")
    return 0


def _copy_log(src: Path, dst: Path) -> None:
    size = src.stat().st_size
    with open(src, "rb") as f:
        if size > LOG_TAIL:
            f.seek(size - LOG_TAIL)
        data = f.read()
    from swarm_bench.core.io import atomic_write_bytes

    atomic_write_bytes(dst, data)
