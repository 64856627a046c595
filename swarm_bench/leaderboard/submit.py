"""Write a leaderboard submission from finished training runs (``swarm-bench leaderboard submit``).

::

    swarm-bench leaderboard submit --board swarm-300k --name NAME --slug SLUG --code-url URL \\
        --commit HEX --licence L [--description TEXT] [--date YYYYMMDD] [--out DIR] \\
        [--with-params | --no-params] [--force] RUN_DIR [RUN_DIR ...]

One ``swarm-bench train`` run directory per board task. For each run the evaluation
returns of the final checkpoint come from its ``eval.json`` when that was made with the
board's protocol (episodes, evaluation key set, task config hash, final step), else the
final checkpoint is re-evaluated exactly as ``swarm-bench eval RUN_DIR`` does
(:func:`swarm_bench.baselines.run.evaluate_run_dir`; the run directory is not modified).
Runs whose seeds are not exactly ``0..N-1`` are refused: results are never renumbered
or selected. The folder ``DIR/<date>_<slug>/`` (``DIR`` defaults to the repository's
``leaderboard/submissions``) is built in a temporary sibling, validated with
:func:`swarm_bench.leaderboard.validate.validate_submission`, and only then moved into
place, so a failure never leaves a half-written submission.
"""

from __future__ import annotations

import datetime
import json
import os
import shutil
import tempfile
from pathlib import Path
from typing import Any

from swarm_bench.leaderboard.board import SLUG_RE, Board, submissions_dir

#: Package versions copied from the runs' config.json into ``software``.
_RUN_VERSION_KEYS = ("jax", "flax", "optax", "numpy", "python", "mujoco")


def _eval_json_returns(run_dir: Path, task: str, algo: str, seeds: list[int], step: int, board: Board,
                       config_hash: str) -> dict[int, list[float]] | None:
    """Final-policy team returns from ``eval.json`` if made with the board's protocol, else None."""
    from swarm_bench.evaluation import ENV_NAME

    proto = board.protocol
    try:
        obj = json.loads((run_dir / "eval.json").read_text())
        meta = obj["metadata"]
        runs = obj[ENV_NAME][task][algo]
    except (OSError, ValueError, KeyError, TypeError):
        return None
    if (meta.get("episodes"), meta.get("eval_seed"), meta.get("config_hash")) != \
            (proto.episodes_per_seed, proto.eval_seed, config_hash):
        return None
    out = {}
    for s in seeds:
        try:
            rets = runs[f"run_{s}"][f"step_{step}"]["team_return"]
        except (KeyError, TypeError):
            return None  # no evaluation of the final checkpoint
        if not isinstance(rets, list) or len(rets) != proto.episodes_per_seed:
            return None
        out[s] = [float(x) for x in rets]
    return out


def _wall_clock(run_dir: Path, update: int) -> float:
    """Training wall-clock seconds (all seeds, incl. compilation and in-run evaluation) up to ``update``.

    From the ``time_s`` of ``metrics.jsonl``'s row for that update (cumulative over resumes).
    """
    path = run_dir / "metrics.jsonl"
    if not path.is_file():
        raise ValueError(f"{run_dir} has no metrics.jsonl, so its training wall-clock is unknown")
    for line in reversed(path.read_text().splitlines()):
        try:
            row = json.loads(line)
        except json.JSONDecodeError:
            continue
        if isinstance(row, dict) and row.get("update") == update \
                and isinstance(row.get("time_s"), int | float):
            return round(float(row["time_s"]), 3)
    raise ValueError(f"{path} has no row for update {update} (the final checkpoint); cannot tell the "
                     "training wall-clock")


def _task_result(run_dir: Path, board: Board, with_params: bool, staged: Path,
                 batch_size: int | None, log) -> tuple[str, dict[str, Any], dict[str, Any]]:
    """``(task_id, results entry, run config)`` of one run directory; writes its params files."""
    from swarm_bench.baselines.run import evaluate_run_dir, load_policy, read_run_config
    from swarm_bench.leaderboard.params_io import save_params

    run_cfg = read_run_config(run_dir)
    task, algo = run_cfg["task_id"], run_cfg["algo"]
    bt = board.task(task)
    seeds = [int(s) for s in run_cfg["seeds"]]
    env, _, params_by_seed, step = load_policy(run_dir)
    if step != int(run_cfg["num_updates"]) * int(run_cfg["steps_per_update"]):
        raise ValueError(f"{run_dir} changed while it was being read (its checkpoint is at {step} env steps "
                         "per seed); wait for the run to finish and submit again")
    proto = board.protocol
    returns = _eval_json_returns(run_dir, task, algo, seeds, step, board, bt.config_hash)
    if returns is None:
        log(f"{run_dir}: re-evaluating the final checkpoint with the board's protocol "
            f"({proto.episodes_per_seed} episodes, eval seed {proto.eval_seed})")
        ev = evaluate_run_dir(run_dir, episodes=proto.episodes_per_seed, eval_seed=proto.eval_seed,
                              batch_size=batch_size)
        if ev["step"] != step:
            raise ValueError(f"{run_dir} changed while it was being read (checkpoint step {ev['step']} "
                             f"!= {step})")
        params_by_seed = ev["params_by_seed"]
        returns = {s: [float(x) for x in ev["results"][s]["team_return"]] for s in seeds}
    entries: dict[str, Any] = {}
    for s in seeds:
        entry: dict[str, Any] = {"returns": returns[s]}
        if with_params:
            rel = f"params/{task}/seed_{s}.safetensors"
            sha = save_params(staged / rel, params_by_seed[s], {"task_id": task, "algo": algo, "seed": s})
            entry["params"] = {"file": rel, "sha256": sha}
        entries[str(s)] = entry
    result = {
        "config_hash": bt.config_hash,
        "env_steps": int(step),
        "wall_clock_s": _wall_clock(run_dir, step // int(run_cfg["steps_per_update"])),
        "eval": {"episodes": proto.episodes_per_seed, "eval_seed": proto.eval_seed},
        "architecture": {"algo": algo, "belief": bool(run_cfg["belief"]),
                         "algo_config": run_cfg["algo_config"]},
        "seeds": entries,
    }
    return task, result, run_cfg


def _run_problems(run_dir: Path, board: Board) -> tuple[str | None, int | None, list[str]]:
    """``(task, number of seeds, problems)`` of one run directory, without loading its weights."""
    from swarm_bench.baselines.checkpoint import list_checkpoints
    from swarm_bench.baselines.run import read_run_config

    try:
        run_cfg = read_run_config(run_dir)
    except ValueError as exc:
        return None, None, [str(exc)]
    task, out = run_cfg["task_id"], []
    seeds = [int(s) for s in run_cfg["seeds"]]
    if seeds != list(range(len(seeds))):
        out.append(f"{run_dir} has seeds {seeds}; a submission reports exactly seeds 0..N-1 of one run "
                   "(train with --seed 0 --seeds N); results are never renumbered or selected")
    if len(seeds) < board.min_seeds:
        out.append(f"{run_dir} has {len(seeds)} seed(s); board {board.name} needs at least {board.min_seeds} "
                   f"(train with --seeds {board.min_seeds})")
    if task not in board.task_ids:
        out.append(f"{run_dir} trained task {task}, which is not on board {board.name} "
                   f"({', '.join(board.task_ids)})")
        return None, len(seeds), out
    bt = board.task(task)
    if run_cfg["task_config_hash"] != bt.config_hash:
        out.append(f"{run_dir} trained {task} with config hash {run_cfg['task_config_hash']} (task "
                   f"overrides {run_cfg.get('task_overrides')}), board {board.name} requires "
                   f"{bt.config_hash}: train the task with its default parameters")
    planned = int(run_cfg["num_updates"]) * int(run_cfg["steps_per_update"])
    if planned > bt.env_steps:
        per = int(run_cfg["steps_per_update"])
        out.append(f"{run_dir} trains {planned} env steps per seed, more than board {board.name}'s budget "
                   f"{bt.env_steps} for {task}: train with --steps {bt.env_steps // per * per} (a multiple "
                   f"of its {per} env steps per update)")
    ckpts = list_checkpoints(Path(run_dir) / "checkpoints")
    done = int(ckpts[-1].stem.split("_")[1]) if ckpts else 0
    if done < int(run_cfg["num_updates"]):
        out.append(f"{run_dir} is not finished (update {done} of {run_cfg['num_updates']}); finish it with "
                   f"'swarm-bench train --resume {run_dir}'")
    return task, len(seeds), out


def submission_problems(run_dirs: list[str | os.PathLike], board: Board) -> list[str]:
    """Every problem that keeps ``run_dirs`` (one per board task) off ``board``, all at once.

    Checks each run (config.json, task, config hash, seeds 0..N-1, at least
    ``board.min_seeds``, budget, finished) and the set (one run per task, every task,
    equal seed counts) from the files alone: no weights are loaded. Empty when the runs
    can be submitted.
    """
    if not run_dirs:
        return ["give one run directory per board task"]
    problems, tasks, n_seeds = [], [], {}
    for rd in run_dirs:
        task, n, found = _run_problems(Path(rd), board)
        problems += found
        if task is not None:
            if task in tasks:
                problems.append(f"two run directories train {task}; give exactly one per board task")
            tasks.append(task)
            n_seeds[task] = n
    missing = [t for t in board.task_ids if t not in tasks]
    if missing:
        problems.append(f"no run directory for board task(s) {missing}; board {board.name} needs one run "
                        f"per task ({', '.join(board.task_ids)})")
    if len(set(n_seeds.values())) > 1:
        problems.append(f"runs have different numbers of seeds {n_seeds}; train the same seeds 0..N-1 for "
                        "every task")
    return problems


def _joined(values: list[str], sep: str) -> str:
    """Distinct values in first-seen order, joined (runs of one submission may differ)."""
    return sep.join(dict.fromkeys(values))


def _software(run_cfgs: list[dict[str, Any]]) -> dict[str, str]:
    """Training software versions from the runs' config.json (+ jaxlib, not recorded there).

    jaxlib is this process's version when its jax equals the runs' jax, else "unrecorded".
    """
    import jax
    import jaxlib

    out: dict[str, str] = {}
    for k in _RUN_VERSION_KEYS:
        vals = [str(c.get("versions", {}).get(k)) for c in run_cfgs if c.get("versions", {}).get(k)]
        if vals:
            out[k] = _joined(vals, " | ")
    out.setdefault("jax", jax.__version__)
    out["jaxlib"] = jaxlib.__version__ if out["jax"] == jax.__version__ else "unrecorded"
    return {k: out[k] for k in ("jax", "jaxlib", *[k for k in _RUN_VERSION_KEYS if k in out and k != "jax"])}


def _hyperparameters(tasks: list[str], run_cfgs: list[dict[str, Any]]) -> dict[str, Any]:
    """``algo_config`` when every run used the same one, else ``{task: algo_config}``; plus
    ``task_overrides`` (``{task: overrides}``) when any run overrode task parameters."""
    cfgs = [c["algo_config"] for c in run_cfgs]
    same = all(c == cfgs[0] for c in cfgs)
    hp: dict[str, Any] = dict(cfgs[0]) if same else dict(zip(tasks, cfgs, strict=True))
    overrides = {t: c["task_overrides"] for t, c in zip(tasks, run_cfgs, strict=True)
                 if c.get("task_overrides")}
    if overrides:
        hp["task_overrides"] = overrides
    return hp


def write_submission(run_dirs: list[str | os.PathLike], board: Board, *, name: str, slug: str, code_url: str,
                     commit: str, licence: str, description: str = "", date: str | None = None,
                     out: str | os.PathLike | None = None, with_params: bool = True, force: bool = False,
                     batch_size: int | None = None, log=print) -> Path:
    """Write ``<out>/<date>_<slug>/`` from finished run directories (one per board task).

    Returns the folder written. Raises ``ValueError`` (nothing written) for a bad slug
    or date, an existing folder without ``force``, a run that is off the board,
    unfinished, over budget or not seeded ``0..N-1``, a missing/duplicate task, or a
    result that does not validate.
    """
    from swarm_bench import __version__
    from swarm_bench.core.io import atomic_write_json
    from swarm_bench.leaderboard.validate import format_report, validate_submission

    if not SLUG_RE.match(slug) or len(slug) > 40:
        raise ValueError(f"--slug {slug!r}: use lowercase letters, digits and single hyphens, "
                         "<= 40 characters")
    date = date or datetime.date.today().strftime("%Y%m%d")
    try:
        if len(date) != 8:
            raise ValueError
        datetime.datetime.strptime(date, "%Y%m%d")
    except ValueError:
        raise ValueError(f"--date {date!r} is not a valid date YYYYMMDD") from None
    parent = Path(out) if out is not None else submissions_dir()
    folder = parent / f"{date}_{slug}"
    if (folder.exists() or folder.is_symlink()) and not force:
        raise ValueError(f"{folder} already exists; choose another --slug/--date or pass --force to "
                         "replace it")
    problems = submission_problems(run_dirs, board)
    if problems:
        raise ValueError(f"{len(problems)} problem(s) keep these runs off board {board.name}:\n  - "
                         + "\n  - ".join(problems))
    parent.mkdir(parents=True, exist_ok=True)
    work = Path(tempfile.mkdtemp(dir=parent, prefix=f".{folder.name}.tmp-"))
    try:
        staged = work / folder.name
        staged.mkdir()
        results: dict[str, Any] = {}
        run_cfgs, tasks = [], []
        for rd in run_dirs:
            task, result, run_cfg = _task_result(Path(rd), board, with_params, staged, batch_size, log)
            results[task] = result
            tasks.append(task)
            run_cfgs.append(run_cfg)
        sb_versions = [str(c.get("versions", {}).get("swarm_bench", __version__)) for c in run_cfgs]
        if len(set(sb_versions)) > 1:
            raise ValueError(f"runs were made with different swarm-bench versions {sorted(set(sb_versions))}")
        sub = {
            "schema_version": 1,
            "board": board.name,
            "method": {"name": name, "slug": slug, "description": description},
            "code": {"url": code_url, "commit": commit},
            "licence": licence,
            "swarm_bench_version": sb_versions[0],
            "software": _software(run_cfgs),
            "devices": _joined([str(c.get("device", "unknown")) for c in run_cfgs], "; "),
            "hyperparameters": _hyperparameters(tasks, run_cfgs),
            "results": {t: results[t] for t in board.task_ids},
        }
        atomic_write_json(staged / "submission.json", sub, indent=1)
        problems = validate_submission(staged, board)
        if problems:
            raise ValueError("the submission would be invalid:\n" + format_report({str(folder): problems}))
        if folder.exists() or folder.is_symlink():
            if not force:
                raise ValueError(f"{folder} appeared while writing; pass --force to replace it")
            os.replace(folder, work / "replaced")
        os.replace(staged, folder)
    finally:
        shutil.rmtree(work, ignore_errors=True)
    return folder
