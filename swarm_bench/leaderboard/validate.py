"""Validate leaderboard submission folders: list EVERY problem, each with its fix.

A submission folder ``<yyyymmdd>_<slug>/`` holds ``submission.json`` (structure: the
JSON Schema of :mod:`.schema`), optionally ``verification.json`` (written by
``verify``) and ``params/<task_id>/seed_<k>.safetensors`` files referenced by the JSON.
:func:`validate_submission` checks, without stopping at the first problem; each concern
lives in its own module and this one runs them in order:

- the folder (:mod:`.files`): name ``<yyyymmdd>_<slug>`` (a real date), only allowed
  files, no symlinks or special files, size limits; every file read through the bounded
  reader (:mod:`swarm_bench.core.bounded`);
- ``submission.json`` (:mod:`.jsonparse`): UTF-8 JSON, no duplicate keys, every number
  through the numeric gate (:mod:`swarm_bench.core.numbers`: no ``NaN``/``Infinity``, no
  magnitude beyond 1e300), then the JSON Schema (:mod:`.schema_check`) at every level;
- against the board (here): board name, accepted swarm-bench version, exactly the board's
  tasks, config hashes equal to the board's AND the installed task's, ``env_steps``
  within the budget, the board's evaluation protocol, exactly ``episodes_per_seed``
  returns per seed, seeds exactly ``"0".."N-1"`` with ``N >= min_seeds`` and the same
  ``N`` for every task, ``method.slug`` equal to the folder's slug, a safe https URL;
- returns a task cannot pay (:mod:`.claims`): outside the task's range, fractions on a task
  whose rewards are whole numbers, every episode of a task identical;
- parameter files (:mod:`.files`): named ``params/<task>/seed_<k>.safetensors`` for a
  task/seed of the results, inside the folder, present, sha256 as claimed, parseable
  safetensors (never pickle) of float32 tensors with the right metadata; every file under
  ``params/`` must be referenced;
- trust (:mod:`.trust`): a ``verification.json`` only where the board pins one (a
  submitter's own record is rejected), and a pinned folder's files unchanged;
- a folder that cannot be checked at all is one folder's problem, and a folder of
  submissions is also checked for entries copying another's parameters or returns
  (:mod:`.duplicates`); every report is capped (:mod:`.problems`).

:func:`validate_path` runs it on one folder or on every folder inside a path
(``swarm-bench leaderboard validate PATH [--json] [--board B]``, :mod:`swarm_bench.cli.leaderboard`).
The names this module had before the split (``Problem``, ``Problems``, ``check_schema``,
``parse_json_strict``, ``format_report``, ``report_json``, the size limits, ...) are
re-exported here.
"""

from __future__ import annotations

import json
import os
import re
import urllib.parse
from pathlib import Path
from typing import Any

from swarm_bench.leaderboard import duplicates, files, trust
from swarm_bench.leaderboard import schema as schema_mod
from swarm_bench.leaderboard.board import (
    SUBMISSION_DIR_RE,
    Board,
    board_problems,
    installed_config_hash,
    load_board,
)
from swarm_bench.leaderboard.files import (  # noqa: F401  (re-exported: the pre-split names)
    MAX_DIR_BYTES,
    MAX_PARAMS_BYTES,
    MAX_SUBMISSION_BYTES,
    MAX_VERIFICATION_BYTES,
    MIB,
    TOP_FILES,
    Scan,
)
from swarm_bench.leaderboard.jsonparse import MAX_LISTED_NUMBER_PROBLEMS, parse_json_strict  # noqa: F401
from swarm_bench.leaderboard.problems import (  # noqa: F401
    MAX_PROBLEM_TEXT,
    Problem,
    Problems,
    format_report,
    one_line,
    report_json,
)
from swarm_bench.leaderboard.problems import child as _child
from swarm_bench.leaderboard.schema_check import (  # noqa: F401
    MAX_LISTED_SCHEMA_PROBLEMS,
    MAX_SCHEMA_ERRORS,
    check_schema,
)

VERIFICATION_FORMAT = trust.VERIFICATION_FORMAT


def _check_url(url: str, probs: Problems) -> None:
    where = "$.code.url"
    fix = "give the https:// URL of the public code, without user name, password or spaces"
    if any(c.isspace() or ord(c) < 32 or ord(c) == 127 for c in url):
        probs.add(where, "URL contains whitespace or control characters", fix)
        return
    try:
        parts = urllib.parse.urlsplit(url)
    except ValueError as exc:
        probs.add(where, f"URL does not parse ({exc})", fix)
        return
    if parts.scheme.lower() != "https":
        probs.add(where, f"URL scheme is {parts.scheme or 'missing'!r}, not https", fix)
    if "@" in parts.netloc or parts.username or parts.password:
        probs.add(where, "URL carries credentials (user@ or user:password@)", fix)
    if not parts.hostname:
        probs.add(where, "URL has no host name", fix)


def _check_architecture(arch: dict[str, Any], where: str, probs: Problems) -> None:
    from swarm_bench.baselines.config import ALGORITHMS, AlgoConfig
    from swarm_bench.core.config import apply_overrides

    algo = arch.get("algo")
    if not isinstance(algo, str):
        return
    if algo not in ALGORITHMS:
        probs.add(_child(where, "algo"), f"{algo!r} is not a swarm-bench baseline ({', '.join(ALGORITHMS)})",
                  "omit 'architecture' for other methods (it only serves 'verify' for the baselines)")
        return
    if isinstance(arch.get("belief"), bool) and arch["belief"] != ALGORITHMS[algo][2]:
        probs.add(_child(where, "belief"), f"{algo} {'uses' if ALGORITHMS[algo][2] else 'does not use'} the "
                  "belief wrapper", f"set belief to {json.dumps(ALGORITHMS[algo][2])}")
    cfg = arch.get("algo_config")
    if isinstance(cfg, dict):
        try:
            apply_overrides(AlgoConfig(), cfg, owner=f"{algo} algo_config")
        except (ValueError, TypeError) as exc:
            probs.add(_child(where, "algo_config"), f"not a valid {algo} config: {exc}".splitlines()[0],
                      "write the algo_config of the run's config.json unchanged")



def _check_against_board(sub: dict[str, Any], board: Board, root: Path, slug: str | None, scan: Scan,
                         probs: Problems, referenced: set[str]) -> None:
    ver = sub.get("swarm_bench_version")
    if isinstance(ver, str) and ver not in board.swarm_bench_versions:
        probs.add("$.swarm_bench_version", f"swarm-bench {ver} is not accepted by board {board.name}",
                  f"train and evaluate with one of: {', '.join(board.swarm_bench_versions)}")
    results = sub.get("results")
    if not isinstance(results, dict):
        return
    for t in board.task_ids:
        if t not in results:
            probs.add(_child("$.results", t), f"board {board.name} task {t} has no results",
                      "add results for every task of the board (one run per task)")
    n_seeds: dict[str, int] = {}
    proto = board.protocol
    for task, res in results.items():
        where = _child("$.results", task)
        if task not in board.task_ids:
            probs.add(where, f"task {task!r} is not on board {board.name}",
                      f"remove it; the board's tasks are {', '.join(board.task_ids)}")
            continue
        if not isinstance(res, dict):
            continue
        bt = board.task(task)
        h = res.get("config_hash")
        if isinstance(h, str):
            if h != bt.config_hash:
                probs.add(_child(where, "config_hash"), f"{h} differs from the board's {bt.config_hash}",
                          "train and evaluate the task with its default parameters (no task overrides) "
                          "on a swarm-bench version the board accepts")
            installed = installed_config_hash(task)
            if installed is None:
                probs.add(_child(where, "config_hash"), f"task {task} is not installed here",
                          "install a swarm-bench version the board accepts "
                          f"({', '.join(board.swarm_bench_versions)})")
            elif h != installed:
                probs.add(_child(where, "config_hash"), f"{h} differs from the installed task's {installed}",
                          "evaluate with the installed task definition (default parameters), or install a "
                          f"swarm-bench version the board accepts ({', '.join(board.swarm_bench_versions)})")
        steps = res.get("env_steps")
        if isinstance(steps, int) and not isinstance(steps, bool) and steps > bt.env_steps:
            probs.add(_child(where, "env_steps"), f"{steps} env steps per seed exceed the board budget "
                      f"{bt.env_steps}", f"train for at most {bt.env_steps} env steps per seed")
        ev = res.get("eval")
        if isinstance(ev, dict):
            ew = _child(where, "eval")
            if isinstance(ev.get("episodes"), int) and ev["episodes"] != proto.episodes_per_seed:
                probs.add(_child(ew, "episodes"), f"{ev['episodes']} episodes, the board's protocol "
                          f"uses {proto.episodes_per_seed}",
                          f"evaluate with 'swarm-bench eval RUN_DIR --episodes {proto.episodes_per_seed} "
                          f"--eval-seed {proto.eval_seed}'")
            if isinstance(ev.get("eval_seed"), int) and ev["eval_seed"] != proto.eval_seed:
                probs.add(_child(ew, "eval_seed"), f"evaluation key set {ev['eval_seed']}, the "
                          f"board's protocol uses {proto.eval_seed}",
                          f"evaluate with --eval-seed {proto.eval_seed}")
        arch = res.get("architecture")
        algo = arch.get("algo") if isinstance(arch, dict) else None
        if isinstance(arch, dict):
            _check_architecture(arch, _child(where, "architecture"), probs)
        seeds = res.get("seeds")
        if not isinstance(seeds, dict) or not seeds:
            continue
        _check_returns(task, seeds, _child(where, "seeds"), bt.return_range, probs)
        swhere = _child(where, "seeds")
        nums = sorted(int(k) for k in seeds if re.fullmatch(schema_mod.SEED_PATTERN, k))
        n = len(seeds)
        n_seeds[task] = n
        if nums != list(range(n)):
            missing = sorted(set(range(n)) - set(nums))
            probs.add(swhere, f"seeds are {nums}, not exactly 0..{n - 1}" +
                      (f" (missing {missing})" if missing else ""),
                      "submit every seed you trained, numbered 0..N-1 (no cherry-picking)")
        if n < board.min_seeds:
            probs.add(swhere, f"{n} seed(s), board {board.name} needs at least {board.min_seeds}",
                      f"train and submit at least {board.min_seeds} seeds (0..{board.min_seeds - 1})")
        for k, entry in seeds.items():
            if not isinstance(entry, dict) or not re.fullmatch(schema_mod.SEED_PATTERN, k):
                continue
            ewhere = _child(swhere, k)
            rets = entry.get("returns")
            if isinstance(rets, list) and len(rets) != proto.episodes_per_seed:
                probs.add(_child(ewhere, "returns"), f"{len(rets)} returns, the board's protocol needs "
                          f"exactly {proto.episodes_per_seed}", f"report the team_return of all "
                          f"{proto.episodes_per_seed} evaluation episodes of the final policy")
            if "params" in entry:
                files.check_params_ref(root, entry["params"], _child(ewhere, "params"), task, int(k), algo,
                                       scan, referenced, probs)
    if len(set(n_seeds.values())) > 1:
        probs.add("$.results", f"tasks have different numbers of seeds: {n_seeds}",
                  "submit the same seeds 0..N-1 for every task")


def _check_returns(task: str, seeds: dict[str, Any], where: str, rng: tuple[float, float],
                   probs: Problems) -> None:
    """Problems for returns task ``task`` cannot produce (:func:`.claims.return_problems`)."""
    from swarm_bench.leaderboard.claims import return_problems

    step = _return_step(task)
    for k, i, problem, fix in return_problems(task, seeds, rng, step):
        at = where if k is None else _child(_child(where, k), "returns")
        probs.add(at if i is None else _child(at, i), problem, fix)


def _return_step(task: str) -> float | None:
    """1.0 when the installed task ``task`` pays whole numbers only (None: fractions, or not installed)."""
    from swarm_bench.leaderboard.bounds import task_return_step
    from swarm_bench.registry import task_ids

    return task_return_step(task) if task in task_ids() else None


def _check_verification(obj: Any, probs: Problems) -> None:
    if not isinstance(obj, dict) or obj.get("format") != VERIFICATION_FORMAT:
        probs.add("verification.json", f"is not a {VERIFICATION_FORMAT} object",
                  "delete it and run 'swarm-bench leaderboard verify' to rewrite it")


def _check_trust(root: Path, board: Board, scan: Scan, probs: Problems) -> None:
    """Pin problems (:func:`.trust.check_pin`): a changed pinned entry, a self-written verification."""
    if board.pin(root.name) is None and "verification.json" not in scan.files:
        return
    sub = files.read_file_or_none(root, "submission.json") if "submission.json" in scan.files else None
    ver = files.read_file_or_none(root, "verification.json") if "verification.json" in scan.files else None
    if sub is None:
        return  # reported by the submission.json checks
    for f in trust.check_pin(root.name, board, sub, ver)[1]:
        probs.add(f.where, f.problem, f.fix)


def validate_submission(path: str | os.PathLike, board: Board | None = None,
                        trust: bool = True) -> list[Problem]:
    """Every problem of the submission folder ``path`` (empty list: valid).

    ``board``: check against this board (its name must equal ``submission.json``'s
    ``board``); None loads the board the submission names from the repository's
    ``leaderboard/boards``. ``trust=False`` skips the board-pin checks
    (:func:`.trust.check_pin`): ``verify`` checks the content it is about to re-record.
    See the module docstring for the checks.
    """
    probs = Problems()
    root = Path(path)
    if root.is_symlink() or not root.is_dir():
        probs.add(".", f"{root} is {'a symbolic link' if root.is_symlink() else 'not a directory'}",
                  "give the submission folder itself")
        return probs.rows()
    slug = files.check_dir_name(root, probs)
    scan = files.scan_folder(root, probs)
    sub = files.read_json_file(root, "submission.json", scan, probs, required=True)
    if "verification.json" in scan.files:
        ver = files.read_json_file(root, "verification.json", scan, probs, required=False)
        if ver is not None:
            _check_verification(ver, probs)
    referenced: set[str] = set()
    if sub is not None:
        check_schema(sub, schema_mod.submission_schema(), "$", probs)
    if isinstance(sub, dict):
        method = sub.get("method")
        if isinstance(method, dict) and isinstance(method.get("slug"), str) and slug is not None \
                and method["slug"] != slug:
            probs.add("$.method.slug", f"{method['slug']!r} differs from the folder's slug {slug!r}",
                      "make method.slug and the folder name <yyyymmdd>_<slug> agree")
        code = sub.get("code")
        if isinstance(code, dict) and isinstance(code.get("url"), str):
            _check_url(code["url"], probs)
        name = sub.get("board")
        if board is None and isinstance(name, str):
            try:
                board = load_board(name) if re.fullmatch(schema_mod.SLUG_PATTERN, name) else None
            except ValueError as exc:
                probs.add("$.board", f"unknown board {name!r} ({exc})", "name a board in leaderboard/boards")
        elif board is not None and name != board.name:
            probs.add("$.board", f"is {name!r}, validating against board {board.name!r}",
                      f"set board to {board.name!r} (or validate against the board it names)")
            board = None
        if board is not None:
            for msg in board_problems(board):  # the board itself: digests and installed tasks
                probs.add("$.board", msg, "fix the board file or the installation as the message says "
                          "(a maintainer's job: the board is the maintainers' file)")
            _check_against_board(sub, board, root, slug, scan, probs, referenced)
            if trust:
                _check_trust(root, board, scan, probs)
    for rel in sorted(scan.params - referenced):
        probs.add(rel, "is not referenced by submission.json (or its entry is invalid)",
                  "reference it in results[task].seeds[k].params, or delete it")
    return probs.rows()


# --- many submissions, reports, CLI -------------------------------------------------------------

def is_submission_dir(path: str | os.PathLike) -> bool:
    """True when ``path`` looks like one submission (has submission.json or a <date>_<slug> name)."""
    p = Path(path)
    return (p / "submission.json").exists() or bool(SUBMISSION_DIR_RE.match(p.name))


def validate_path(path: str | os.PathLike, board: Board | None = None) -> dict[str, list[Problem]]:
    """``{folder: problems}`` for one submission folder or every folder inside ``path``.

    Hidden entries and plain files of a folder of submissions are skipped. Raises
    ``ValueError`` when ``path`` does not exist or holds no folder at all.
    """
    p = Path(path)
    if not p.exists() and not p.is_symlink():
        raise ValueError(f"{path}: no such file or directory")
    if not p.is_dir() or is_submission_dir(p):
        return {str(p): _validate_one(p, board)}
    folders = [c for c in sorted(p.iterdir())
               if not c.name.startswith(".") and (c.is_dir() or c.is_symlink())]
    if not folders:  # "0 checked, 0 invalid" passed a gate that checked nothing
        raise ValueError(f"{path} holds no submission folder (<yyyymmdd>_<slug>/ with a submission.json); "
                         "give a submission folder or the folder holding them")
    reports = {str(c): _validate_one(c, board) for c in folders}
    duplicates.add_duplicates(folders, board, reports)
    return reports


def _validate_one(folder: Path, board: Board | None) -> list[Problem]:
    """:func:`validate_submission`, with any unexpected failure reported as this folder's problem.

    One hostile folder must never stop the gate from reporting on the others.
    """
    try:
        return validate_submission(folder, board)
    except (RecursionError, MemoryError, OSError, ValueError, TypeError) as exc:
        return [Problem(".", one_line(f"could not be checked ({type(exc).__name__}: {exc})".splitlines()[0]),
                        "fix or remove what the message names; a valid submission never triggers this")]
