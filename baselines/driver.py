"""The host loop of ``swarm-bench train``: chunks of jitted updates, eval, checkpoints.

:func:`start_run` creates a run directory, :func:`resume_run` reopens one; both hand
over to :func:`drive`, whose ``while`` over chunks is the only Python loop of
training. Chunk boundaries depend only on the update count (``chunk_updates`` from the
config), and evaluation uses its own keys, so a resumed run computes exactly the same
updates as an uninterrupted one.
"""

from __future__ import annotations

import contextlib
import json
import math
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from swarm_bench.baselines.checkpoint import (
    check_checkpoint,
    checkpoint_meta,
    list_checkpoints,
    load_latest,
    save_checkpoint,
)
from swarm_bench.baselines.loading import build_from_config, seed_slice, state_template
from swarm_bench.baselines.loggers import Loggers, eval_scalars, train_scalars
from swarm_bench.baselines.parallel import Placement, is_writer, place, state_shardings, to_host
from swarm_bench.baselines.run_dir import check_new_run_dir, read_run_config, run_lock
from swarm_bench.baselines.run_eval import run_evaluator
from swarm_bench.baselines.train import (
    Setup,
    seed_keys,
    vmapped_chunk,
    vmapped_init,
    with_placement,
)
from swarm_bench.core.io import append_jsonl, atomic_write_text, read_jsonl

#: One line per training session (a start or a resume): where its wall time went.
TIMING_FILE = "timing.jsonl"
#: Every training episode's team return, per seed, one JSON line per chunk (the paper's metric).
EPISODES_FILE = "train_episodes.jsonl"

#: Training metrics written to metrics.jsonl (per seed, mean over the chunk's updates).
LOGGED = ("team_return", "episode_length", "episodes", "reward_per_step", "loss", "policy_loss",
          "value_loss", "entropy", "approx_kl", "clip_frac", "grad_norm")


def default_eval_every(total_steps: int) -> int:
    """About 10 evaluations over a run."""
    return max(1, math.ceil(total_steps / 10))


def evaluate_params(env, setup: Setup, params: Any, seeds: list[int], episodes: int,
                    eval_seed: int = 0) -> dict[int, dict[str, np.ndarray]]:
    """Deterministic evaluation of every seed's params on the same evaluation keys.

    ``params`` is seed-vmapped (leading axis over ``seeds``); returns ``{seed: metrics}``
    with one value per episode (:func:`swarm_bench.evaluation.evaluate`).
    """
    from swarm_bench import evaluation

    runner = run_evaluator(env, setup)
    keys = evaluation.eval_keys(eval_seed, episodes)
    return {s: runner(seed_slice(params, i), keys) for i, s in enumerate(seeds)}


def _write_jsonl(path: Path, rows: list[dict[str, Any]]) -> None:
    atomic_write_text(path, "".join(json.dumps(r, allow_nan=False) + "\n" for r in rows))


def read_log(path: Path, key: str, chunk: int | None = None,
             total: int | None = None) -> list[dict[str, Any]]:
    """The rows of one of a run's JSON-lines logs, checked before a resume builds on them.

    Every row must be an object with an integer ``key`` (``update`` or ``step``); with
    ``chunk`` the ``update`` values must be exactly the chunk schedule ``chunk, 2 chunk,
    ..., total`` from the start (what :func:`drive` writes). A row edited away, a ``{}``
    line or a hole (lines cut out) is a ``ValueError`` naming the file and the fix, never a
    ``KeyError`` or a silently shorter curve. A last line cut short by a kill is dropped
    (:func:`swarm_bench.core.io.read_jsonl`).
    """
    rows = read_jsonl(path, what="run log")
    fix = ("the run's log was edited or damaged; restore it from a copy, or train again into a new --out "
           "(a resume cannot recompute logged chunks it did not redo)")
    for i, r in enumerate(rows):
        v = r.get(key) if isinstance(r, dict) else None
        if isinstance(v, bool) or not isinstance(v, int):
            raise ValueError(f"{path}: row {i + 1} has no integer {key!r} ({json.dumps(r)[:60]}); {fix}")
    if chunk is not None:
        got = [r[key] for r in rows]
        bad = next((k for k, g in enumerate(got) if g != chunk_end(k, chunk, total)), None)
        if bad is not None:
            shown = got if len(got) <= 12 else got[:6] + ["..."] + got[-3:]
            raise ValueError(f"{path}: {key}s {shown} are not the chunks {chunk}, {2 * chunk}, ... (row "
                             f"{bad + 1} has {got[bad]}, expected {chunk_end(bad, chunk, total)}: rows are "
                             f"missing or repeated); {fix}")
    return rows


def chunk_end(k: int, chunk: int, total: int) -> int | None:
    """The update count after the ``k``-th chunk (from 0) of a run of ``total`` updates in chunks of
    ``chunk``: ``min((k + 1) * chunk, total)``; None past the last chunk. O(1): a resume of a run
    of ``10**12`` steps never builds its schedule."""
    last = -(-total // chunk) - 1  # index of the last (possibly shorter) chunk
    if k < last:
        return (k + 1) * chunk
    return total if k == last else None


def _clean(x: float) -> float | None:
    return None if not math.isfinite(x) else float(x)


def _chunk_row(metrics: dict[str, Any], update: int, setup: Setup, elapsed: float, sps: float) -> dict:
    """Per-seed chunk means of the training metrics (NaN-free; None when undefined)."""
    row: dict[str, Any] = {"update": update, "env_steps": update * setup.steps_per_update,
                           "time_s": round(elapsed, 3), "steps_per_s": round(sps, 1)}
    # LOGGED, then the task's reward terms (reward_per_step/<term>: which ones depends on the task).
    for name in (*LOGGED, *sorted(k for k in metrics if k.startswith("reward_per_step/"))):
        v = np.asarray(metrics[name], np.float64)  # [seeds, U]
        with np.errstate(all="ignore"):
            per_seed = np.nansum(v, 1) if name == "episodes" else _nanmean(v)
        row[name] = [_clean(float(x)) for x in per_seed]
    return row


def _episode_row(metrics: dict[str, Any], update: int) -> dict[str, Any]:
    """``{"update", "team_return": [[...] per seed]}``: the training episodes that ended in the
    chunk, in (update, time step, env) order, undiscounted team returns rounded to 1e-3."""
    ret = np.asarray(metrics["episode_return_all"], np.float64)  # [seeds, U, T, E]
    done = np.asarray(metrics["episode_done_all"], bool)
    per_seed = [np.round(r[d], 3).tolist() for r, d in zip(ret, done, strict=True)]
    return {"update": update, "team_return": per_seed}


def _nanmean(v: np.ndarray) -> np.ndarray:
    ok = np.isfinite(v)
    return np.where(ok.any(1), np.where(ok, v, 0).sum(1) / np.maximum(ok.sum(1), 1), np.nan)


def write_eval(run_dir: Path, run_cfg: dict[str, Any], env, history: list[dict[str, Any]]) -> None:
    """(Re)write eval.json from the evaluation history (via swarm_bench.evaluation)."""
    from swarm_bench import evaluation

    if not history:
        return
    by_seed: dict[int, dict[int, dict[str, list[float]]]] = {}
    for row in history:
        by_seed.setdefault(int(row["seed"]), {})[int(row["step"])] = row["metrics"]
    meta = {"source": "train", "config_hash": run_cfg["task_config_hash"],
            "task_config": run_cfg["task_params"], "episodes": run_cfg["eval_episodes"],
            "eval_seed": run_cfg["eval_seed"], "belief": run_cfg["belief"]}
    evaluation.write_eval_json(str(run_dir / "eval.json"), evaluation.ENV_NAME, run_cfg["task_id"],
                               run_cfg["algo"], by_seed, meta)


def plot_learning_curve(run_dir: Path, rows: list[dict[str, Any]], title: str,
                        history: list[dict[str, Any]] | None = None,
                        references: dict[str, float] | None = None) -> None:
    """``learning_curve.png``: evaluation curve with its interval over seeds and the random
    and greedy reference lines, beside the training curve (:mod:`.curves`)."""
    from swarm_bench.baselines.curves import write_learning_curve

    if rows or history:
        write_learning_curve(run_dir, rows, history or [], references or {}, title)


def start_run(run_dir: Path, run_cfg: dict[str, Any], env, setup: Setup, progress: bool = True,
              log=print, loggers: Callable[[int | None], Loggers] | None = None) -> Any:
    """Write ``config.json`` into a fresh ``run_dir`` and train; returns the final TrainState.

    ``loggers(None)`` makes the loggers (:func:`.loggers.make_loggers`) that mirror the
    metrics into CSV, TensorBoard or W&B, once ``config.json`` owns the directory; the
    caller closes them.

    ``setup.placement`` (see :func:`.train.with_placement`) spreads the run over devices.
    ``run_dir`` must be absent or empty (:func:`.run_dir.check_new_run_dir`); the run holds
    its lock (:func:`.run_dir.run_lock`) until it returns.
    """
    check_new_run_dir(run_dir)
    created = not run_dir.exists()
    if is_writer():
        run_dir.mkdir(parents=True, exist_ok=True)
    with _writing(run_dir):
        if is_writer():
            check_new_run_dir(run_dir)  # again under the lock: another process may have started here
            atomic_write_text(run_dir / "config.json", json.dumps(run_cfg, indent=1) + "\n")
        try:
            made = None if loggers is None else loggers(None)
            state = vmapped_init(setup, seed_keys(run_cfg["seeds"]))
        except Exception:
            # Nothing was trained: leave the directory as it was (absent or empty), so the
            # same command works once the cause (a missing logger extra, ...) is fixed,
            # instead of being refused because config.json now owns the directory.
            if is_writer():
                _undo_start(run_dir, created)
            raise
        return drive(run_dir, run_cfg, env, setup, state, [], [], progress=progress, log=log, loggers=made)


def _undo_start(run_dir: Path, created: bool) -> None:
    """Remove what :func:`start_run` wrote before training began (the lock file included);
    the directory itself too when :func:`start_run` created it."""
    import shutil

    for p in run_dir.iterdir():
        shutil.rmtree(p) if p.is_dir() and not p.is_symlink() else p.unlink()
    if created:
        run_dir.rmdir()


def _writing(run_dir: Path):
    """The run directory's lock on the writing process (several hosts: only process 0 writes)."""
    return run_lock(run_dir) if is_writer() else contextlib.nullcontext()


def resume_run(run_dir: Path, progress: bool = True, log=print, placement: Placement | None = None,
               loggers: Callable[[int | None], Loggers] | None = None, total_steps: int | None = None) -> Any:
    """Continue a run from its newest checkpoint (or from scratch if it saved none).

    ``total_steps`` (env steps per seed, ``train --resume DIR --steps S``) extends the run to
    that budget first (:func:`extend_run_config`); fewer steps than the run's own is an error.

    ``placement`` may differ from the original run's: a checkpoint holds whole arrays.
    A corrupt newest checkpoint is skipped with a warning (the next older intact one is
    used); one that belongs to another run (:func:`.checkpoint.check_checkpoint`) is an error.
    ``loggers(resume_step)`` makes the loggers once the resume step (env steps per seed)
    is known, so they can drop what the interrupted run logged after it.
    """
    with _writing(run_dir):
        return _resume_run(run_dir, progress, log, placement, loggers, total_steps)


def extend_run_config(run_dir: Path, run_cfg: dict[str, Any], total_steps: int, log=print) -> dict[str, Any]:
    """``run_cfg`` extended to ``total_steps`` env steps per seed, rewritten into ``config.json``.

    The run's updates so far stay exactly what they were, so extending is refused (one line,
    the fix) when it would change them: fewer updates than the run's own, a learning rate
    annealed over the old length (``anneal_lr``), or a finished run whose last chunk was a
    short one (the chunk schedule of the longer run differs from there). Unchanged when the
    budget rounds to the run's own update count.
    """
    spu, old = int(run_cfg["steps_per_update"]), int(run_cfg["num_updates"])
    new = max(1, -(-int(total_steps) // spu))
    if new == old:
        return run_cfg
    fix = f"leave --steps out to continue the run as it is, or train a new run with --steps {total_steps}"
    if new < old:
        raise ValueError(f"--steps {total_steps} is {new} updates, fewer than the {old} updates ({old * spu} "
                         f"steps per seed) of the run in {run_dir}; a resume can only extend a run: {fix}")
    algo_cfg = run_cfg["algo_config"]
    if algo_cfg.get("anneal_lr"):
        raise ValueError(f"the run in {run_dir} anneals its learning rate to 0 over its {old} updates "
                         f"(anneal_lr=true), so extending it would change the updates already made; {fix}")
    chunk = int(algo_cfg.get("chunk_updates") or 1)
    if old % chunk and any(r.get("update") == old
                           for r in read_jsonl(run_dir / "metrics.jsonl", what="run log")
                           if isinstance(r, dict)):
        raise ValueError(f"the run in {run_dir} ended on a short last chunk (update {old}, "
                         f"chunks of {chunk}), so "
                         f"its logs cannot continue on the chunk schedule of a longer run; {fix}")
    ext = {**run_cfg, "total_steps": int(total_steps), "num_updates": new,
           "extended": [*run_cfg.get("extended", []), {"from_steps": int(run_cfg["total_steps"]),
                                                       "to_steps": int(total_steps)}]}
    if is_writer():
        atomic_write_text(run_dir / "config.json", json.dumps(ext, indent=1) + "\n")
    rounded = f" (--steps {total_steps:,} rounded up to whole updates)" if new * spu != total_steps else ""
    log(f"extending {run_dir} from {old} to {new} updates = {new * spu:,} env steps per seed{rounded}")
    return ext


#: The run's JSON-lines logs, which a resume keeps (up to its checkpoint) and appends to.
LOGS = ("metrics.jsonl", EPISODES_FILE, "eval_history.jsonl")


def check_run_files(run_dir: Path, run_cfg: dict[str, Any]) -> None:
    """``ValueError`` (one line, naming the file and the fix) before a resume touches anything,
    when the run's files are not what training wrote: a log that is not a regular file, or
    ``checkpoints/`` missing, not a folder or empty while the logs hold more than the first
    chunk (starting from scratch would rewrite those logs: a resume never loses logged data
    it cannot recompute from a checkpoint). A run killed before its first checkpoint logged
    at most that first chunk, which the restart recomputes exactly."""
    for name in LOGS:
        path = run_dir / name
        if path.is_symlink() or (path.exists() and not path.is_file()):
            kind = "a directory" if path.is_dir() else "not a regular file"
            raise ValueError(f"{path} is {kind}, not the run's log; move it away and restore the file "
                             "from a copy, or start afresh into a new --out")
    ckpts = run_dir / "checkpoints"
    if ckpts.is_symlink() or (ckpts.exists() and not ckpts.is_dir()):
        raise ValueError(f"{ckpts} is not the run's checkpoint folder (a file or a link); move it away and "
                         "restore the folder from a copy, or start afresh into a new --out")
    if list_checkpoints(ckpts):
        return
    first = chunk_end(0, int(run_cfg["algo_config"].get("chunk_updates") or 1), int(run_cfg["num_updates"]))
    first_step = first * int(run_cfg["steps_per_update"])
    past = [name for name, key, limit in (("metrics.jsonl", "update", first),
                                          (EPISODES_FILE, "update", first),
                                          ("eval_history.jsonl", "step", first_step))
            if any(not isinstance(r, dict) or not isinstance(r.get(key), int) or r[key] > limit
                   for r in read_jsonl(run_dir / name, what="run log"))]
    if past:
        state = "holds no checkpoint" if ckpts.is_dir() else "is missing"
        raise ValueError(f"{ckpts} {state} but {', '.join(past)} log(s) training past the first chunk; "
                         "refusing to start over and lose them: restore checkpoints/ from a copy, or start "
                         f"afresh into a new --out (or remove {run_dir} first)")


def _resume_run(run_dir: Path, progress: bool, log, placement: Placement | None,
                loggers: Callable[[int | None], Loggers] | None, total_steps: int | None = None) -> Any:
    run_cfg = read_run_config(run_dir)
    check_run_files(run_dir, run_cfg)  # before building anything: refusals cost nothing
    if total_steps is not None:
        run_cfg = extend_run_config(run_dir, run_cfg, total_steps, log)
    env, setup = build_from_config(run_cfg)
    setup = with_placement(setup, placement)
    seeds = run_cfg["seeds"]
    if list_checkpoints(run_dir / "checkpoints"):
        template = state_template(setup, seeds)
        state, meta, path = load_latest(run_dir / "checkpoints", template, fallback=True,
                                        warn=lambda msg: log(f"warning: {msg}"))
        check_checkpoint(meta, run_cfg, path)
        state = place(state, state_shardings(placement or Placement(), template))
        update = int(meta["update"])
        log(f"resuming {run_dir} from {path.name} (update {update}/{setup.num_updates})")
    else:
        state, update = vmapped_init(setup, seed_keys(seeds)), 0
        log(f"{run_dir} has no checkpoint yet; starting it from scratch")
    # Drop what was logged after the checkpoint: those updates are recomputed. What is kept
    # must be whole (read_log refuses holes and broken rows).
    chunk, total = setup.cfg.chunk_updates, setup.num_updates
    rows = [r for r in read_log(run_dir / "metrics.jsonl", "update", chunk, total) if r["update"] <= update]
    if rows and rows[-1]["update"] != update:
        raise ValueError(f"{run_dir / 'metrics.jsonl'} ends at update {rows[-1]['update']} but the "
                         f"checkpoint is at update {update}: rows are missing; restore the file, or train "
                         "again into a new --out")
    history = [r for r in read_log(run_dir / "eval_history.jsonl", "step")
               if r["step"] <= update * setup.steps_per_update]
    read_log(run_dir / EPISODES_FILE, "update", chunk, total)  # checked here, rewritten by drive
    return drive(run_dir, run_cfg, env, setup, state, rows, history, progress=progress, log=log,
                 loggers=None if loggers is None else loggers(update * setup.steps_per_update))


def drive(run_dir: Path, run_cfg: dict[str, Any], env, setup: Setup, state: Any,
          rows: list[dict[str, Any]], history: list[dict[str, Any]], progress: bool = True,
          log=print, loggers: Loggers | None = None) -> Any:
    """Run the remaining chunks; checkpoint, log, evaluate and plot along the way."""
    from tqdm import tqdm

    loggers = loggers if loggers is not None and is_writer() else Loggers([])

    seeds = run_cfg["seeds"]
    total = setup.num_updates
    chunk = setup.cfg.chunk_updates
    spu = setup.steps_per_update
    eval_every = int(run_cfg["eval_every"])
    update = int(np.asarray(state.update)[0])
    if is_writer():
        # What was logged after the resumed checkpoint is recomputed: keep the rest (one
        # rewrite, which also drops a line cut short by a kill), then append per chunk.
        for name, kept in (("metrics.jsonl", rows), ("eval_history.jsonl", history),
                           (EPISODES_FILE, [r for r in read_jsonl(run_dir / EPISODES_FILE)
                                            if r["update"] <= update])):
            if (run_dir / name).exists():
                _write_jsonl(run_dir / name, kept)
    ckpt_dir = run_dir / "checkpoints"
    title = f"{run_cfg['task_id']} {run_cfg['algo']}"
    bar = tqdm(total=total * spu, initial=update * spu, unit="step", disable=not progress,
               dynamic_ncols=True, desc=title)
    t0 = time.time()
    elapsed_before = rows[-1]["time_s"] if rows else 0.0
    first = True
    # Where this session's wall time goes (TIMING_FILE): the first chunk's time includes
    # compiling the training program; the evaluations include compiling the evaluator.
    spent = {"chunk_s": [], "eval_s": 0.0, "checkpoint_s": 0.0}
    while update < total:
        n = min(chunk, total - update)
        if first:  # the first chunk compiles: say so, a silent minute looks like a hang
            msg = "compiling the training step (the first chunk waits for it; about a minute on a CPU) ..."
            bar.write(msg) if progress else log(msg)
        t = time.time()
        if total % chunk:
            # One program for every chunk, the shorter last one included: compiled once.
            state, metrics = vmapped_chunk(setup, state, chunk, active=n)
            metrics = {k: v[:, :n] for k, v in to_host(metrics).items()}
        else:
            state, metrics = vmapped_chunk(setup, state, n)
            metrics = to_host(metrics)
        dt = time.time() - t
        spent["chunk_s"].append(dt)
        if first:
            msg = f"compiled; first chunk done in {dt:.1f} s"
            bar.write(msg) if progress else log(msg)
            first = False
        prev, update = update, update + n
        sps = n * spu * len(seeds) / max(dt, 1e-9)
        rows.append(_chunk_row(metrics, update, setup, elapsed_before + time.time() - t0, sps))
        writer = is_writer()  # several hosts: only process 0 writes run files
        if writer:
            # Appended per chunk (fsynced): a rewrite per chunk cost O(chunks^2).
            append_jsonl(run_dir / "metrics.jsonl", rows[-1:])
            append_jsonl(run_dir / EPISODES_FILE, [_episode_row(metrics, update)])
        loggers.scalars(update * spu, train_scalars(rows[-1]))
        ret = [v for v in rows[-1]["team_return"] if v is not None]
        bar.set_postfix({"return": f"{np.mean(ret):.2f}" if ret else "n/a", "sps(all seeds)": f"{sps:.3g}"})
        bar.update(n * spu)
        crossed = (update * spu) // eval_every > (prev * spu) // eval_every
        if (crossed or update == total) and run_cfg["eval_episodes"] > 0:
            step = update * spu
            t = time.time()
            res = evaluate_params(env, setup, to_host(state.params), seeds, run_cfg["eval_episodes"],
                                  run_cfg["eval_seed"])
            spent["eval_s"] += time.time() - t
            from swarm_bench.evaluation import metric_lists

            new = [{"step": step, "seed": int(s), "metrics": metric_lists(res[s])} for s in seeds]
            history.extend(new)
            if writer:
                append_jsonl(run_dir / "eval_history.jsonl", new)
                write_eval(run_dir, run_cfg, env, history)
            loggers.scalars(step, eval_scalars({s: metric_lists(res[s]) for s in seeds}))
            team = np.array([np.mean(res[s]["team_return"]) for s in seeds])
            # Python floats, rounded: float32 values print as -37.099998474121094 otherwise.
            per_seed = [round(float(v), 2) for v in team]
            # A line stays short at any seed count: each seed's value up to 8 seeds, else the range.
            each = (f"seeds {per_seed}" if len(per_seed) <= 8 else
                    f"{len(per_seed)} seeds, from {min(per_seed)} to {max(per_seed)}")
            msg = f"eval @ {step} steps: team_return {team.mean():.2f} ({each})"
            if "catch_rate" in res[seeds[0]]:
                msg += f", catch_rate {np.mean([np.mean(res[s]['catch_rate']) for s in seeds]):.3f}"
            bar.write(msg) if progress else log(msg)
        meta = checkpoint_meta(run_cfg, update)
        t = time.time()
        host_state = to_host(state)  # every process joins the gather; process 0 writes
        if writer:
            save_checkpoint(ckpt_dir, host_state, meta)
        spent["checkpoint_s"] += time.time() - t
        if writer and (crossed or update == total):
            from swarm_bench.baselines.curves import reference_returns

            plot_learning_curve(run_dir, rows, title, history, reference_returns(run_dir, run_cfg, env))
    bar.close()
    if is_writer() and spent["chunk_s"]:
        append_jsonl(run_dir / TIMING_FILE, [timing_row(spent, time.time() - t0)])
    return state


def timing_row(spent: dict[str, Any], wall_s: float) -> dict[str, Any]:
    """One session's time split (seconds): the first chunk's surplus over the median later
    chunk estimates compilation; the rest of the chunk time is training."""
    chunks = spent["chunk_s"]
    steady = float(np.median(chunks[1:])) if len(chunks) > 1 else None
    compile_s = max(0.0, chunks[0] - steady) if steady is not None else None
    return {"wall_s": round(wall_s, 3), "chunks": len(chunks), "first_chunk_s": round(chunks[0], 3),
            "steady_chunk_s": None if steady is None else round(steady, 4),
            "compile_s": None if compile_s is None else round(compile_s, 3),
            "train_s": round(sum(chunks) - (compile_s or 0.0), 3), "eval_s": round(spent["eval_s"], 3),
            "checkpoint_s": round(spent["checkpoint_s"], 3)}
