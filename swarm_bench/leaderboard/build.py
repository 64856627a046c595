"""Score every submission of a board and write the site (``swarm-bench leaderboard build``).

Reads ``<submissions>/<yyyymmdd>_<slug>/submission.json`` (+ ``verification.json``) for
the board, scores them (:mod:`.scoring`) and writes into ``--out``:

- ``index.html``: self-contained page (inline CSS/JS, images as data: URIs, sortable table);
- ``leaderboard.md``, ``leaderboard.json``, ``leaderboard.csv``;
- ``aggregate_iqm.png``, ``performance_profiles.png``.

Outputs are deterministic: a rebuild from the same files gives byte-identical outputs
(fixed bootstrap seed, sorted folders, no timestamps, PNGs without version metadata).
Everything is rendered in memory first and each file is then replaced atomically, so a
failing build leaves the previous site untouched. Submitted files are only *read* as
JSON; no submitted code is imported or run, and JAX is never imported.
"""

from __future__ import annotations

import dataclasses
import os
from pathlib import Path

from swarm_bench.core.bounded import UnsafeFile
from swarm_bench.core.io import atomic_write_bytes
from swarm_bench.leaderboard import board as board_mod
from swarm_bench.leaderboard import claims, duplicates, files, plots, render, scoring, trust
from swarm_bench.leaderboard.board import DEFAULT_BOARD, SUBMISSION_DIR_RE, Board
from swarm_bench.leaderboard.jsonparse import parse_json_bytes

#: Unusable folders listed one by one in build's refusal; the rest are counted.
MAX_LISTED_FOLDERS = 50
#: Files a build writes (names inside ``--out``).
OUTPUT_FILES = ("index.html", "leaderboard.md", "leaderboard.json", "leaderboard.csv",
                "aggregate_iqm.png", "performance_profiles.png")


def _read_bounded(d: Path, name: str) -> bytes | None:
    """The bytes of ``d/name`` through the bounded reader (:func:`.files.read_file`), None when absent.

    ``ValueError`` (one line) for a symlink, a FIFO or other special file, or a file over
    its size limit: nothing is opened before ``lstat`` says it is a regular file.
    """
    try:
        return files.read_file(d, name)
    except UnsafeFile as exc:
        if exc.kind == "missing":
            return None
        raise ValueError(f"{exc}; run 'swarm-bench leaderboard validate' on {d}") from None


def _load_one(d: Path, board: Board) -> tuple[scoring.SubmissionInput | None, list[str]]:
    """``(submission, notes)`` of one folder (None: another board's); ``ValueError`` if unusable."""
    if not SUBMISSION_DIR_RE.match(d.name):
        raise ValueError(f"{d}: submission folders must be named <yyyymmdd>_<slug>; rename it")
    raw = _read_bounded(d, "submission.json")
    if raw is None:
        raise ValueError(f"{d}: no submission.json; remove the folder or add the file")
    data = parse_json_bytes(raw, str(d / "submission.json"))
    if not isinstance(data, dict):
        raise ValueError(f"{d / 'submission.json'}: expected a JSON object at the top level")
    if data.get("board") != board.name:
        return None, [f"{d.name}: skipped (board {data.get('board')!r}, not {board.name!r})"]
    ver = _read_bounded(d, "verification.json")
    tier, findings = trust.check_pin(d.name, board, raw, ver)
    if board.pin(d.name) is not None and findings:
        # A pinned entry whose files no longer hash to its pin: the board and the tree disagree
        # (one changed byte, a trailing newline). Demoting it would re-rank the board silently.
        raise ValueError(f"{d}: pinned as {board.pin(d.name).tier} by board {board.name}, but "
                         + "; ".join(f"{f.where} {f.problem}" for f in findings)
                         + "; restore the pinned files (git checkout) or update the pin on purpose")
    notes = [f"{d.name}: {f.where} {f.problem} (tier {tier})" for f in findings]
    retrained = tier in trust.RANKED_TIERS and ver is not None and _retrained(ver, board)
    return scoring.SubmissionInput(folder=d.name, data=data, tier=tier, retrained=retrained), notes


def _retrained(verification: bytes, board: Board) -> bool:
    """True when a (pinned) verification record ran ``--retrain`` and every board task's
    re-trained mean fell inside its public-key interval: the env steps were trained again."""
    try:
        rec = parse_json_bytes(verification, "verification.json")
    except ValueError:
        return False
    tasks = rec.get("tasks") if isinstance(rec, dict) else None
    return (rec.get("retrain") is True and isinstance(tasks, dict)
            and all(isinstance(tasks.get(t), dict) and isinstance(tasks[t].get("retrain"), dict)
                    and tasks[t]["retrain"].get("within_claimed_interval") is True for t in board.task_ids))


def load_submissions(submissions_dir: str | os.PathLike, board: Board) -> tuple[list[scoring.SubmissionInput],
                                                                              list[str]]:
    """Read every submission of ``board`` under ``submissions_dir`` (folders in name order).

    Returns ``(submissions, notes)``: ``notes`` lists folders skipped because they belong
    to another board, and every reason a folder did not get the tier a pin would give
    (:func:`.trust.check_pin`: such entries are ``reported``). Entries copying another
    entry's parameters or returns carry a duplicate flag. ``ValueError`` listing every
    unusable folder (bad name, no or oversized ``submission.json``, invalid or too deeply
    nested JSON), after all folders were read.
    """
    root = Path(submissions_dir)
    if not root.is_dir():
        raise ValueError(f"submissions folder {root} does not exist; pass --submissions DIR")
    subs, notes, errors = [], [], []
    for d in sorted(p for p in root.iterdir() if p.is_dir() and not p.name.startswith(".")):
        try:
            sub, more = _load_one(d, board)
        except ValueError as exc:
            errors.append(str(exc))
            continue
        notes += more
        if sub is not None:
            subs.append(sub)
    present = {d.name for d in root.iterdir() if d.is_dir()}
    errors += [f"{root / p.folder}: pinned as {p.tier} by board {board.name} but missing; restore the "
               "folder, or remove its pin (and update pins_digest) on purpose" for p in board.pins
               if p.folder not in present]
    if errors:
        # Capped like every report: 20,000 broken folders are not 20,000 lines.
        shown = errors[:MAX_LISTED_FOLDERS] + ([f"... and {len(errors) - MAX_LISTED_FOLDERS} more"]
                                               if len(errors) > MAX_LISTED_FOLDERS else [])
        raise ValueError(f"{len(errors)} submission folder(s) cannot be built (fix them, or check them "
                         "with 'swarm-bench leaderboard validate'):\n  " + "\n  ".join(shown))
    flags = duplicates.duplicate_flags([(s.folder, s.data, s.tier in trust.RANKED_TIERS,
                                         duplicates.tensor_digests(root / s.folder, s.data)) for s in subs])
    subs = [dataclasses.replace(s, flags=tuple(flags.get(s.folder, ())) + _plausibility(board, s.data))
            for s in subs]
    return subs, notes


def _plausibility(board: Board, data: dict) -> tuple[str, ...]:
    """:func:`.claims.plausibility_flags` of every board task of one submission."""
    results = data.get("results") if isinstance(data.get("results"), dict) else {}
    return tuple(f for t in board.tasks
                 for f in claims.plausibility_flags(t.id, results.get(t.id), t.return_range))


def build_outputs(board: Board, submissions: list[scoring.SubmissionInput]) -> dict[str, bytes]:
    """Render every output file in memory: ``{file name: bytes}`` (:data:`OUTPUT_FILES`)."""
    entries = scoring.score_entries(board, submissions)
    # The plots show ranked entries only: an unverified claim is never drawn above them. A board
    # that ranks nothing (the practice board pins no entry) shows its claims instead, labelled
    # "unverified", so a practice build shows the user their own entry (issue 34).
    shown = [e for e in entries if e["rank"] is not None] or list(entries)
    profiles = scoring.performance_profiles(shown, scoring.profile_taus(shown))
    agg_png = plots.plot_aggregate(board.name, shown)
    prof_png = plots.plot_profiles(board.name, shown, profiles)
    images = {"Aggregate IQM of the normalised score per entry, with 95% stratified bootstrap intervals":
              agg_png,
              "Performance profiles: fraction of seed x task normalised scores above each threshold, "
              "with 95% bands": prof_png}
    return {
        "index.html": render.render_html(board, entries, images).encode("utf-8"),
        "leaderboard.md": render.render_markdown(board, entries).encode("utf-8"),
        "leaderboard.json": render.render_json(board, entries).encode("utf-8"),
        "leaderboard.csv": render.render_csv(board, entries).encode("utf-8"),
        "aggregate_iqm.png": agg_png,
        "performance_profiles.png": prof_png,
    }


def write_outputs(out_dir: str | os.PathLike, outputs: dict[str, bytes]) -> None:
    """Write every file of ``outputs`` into ``out_dir``, each replaced atomically (mode 0644)."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    for name in sorted(outputs):
        atomic_write_bytes(out / name, outputs[name])
        # The temporary file is created 0600; a published site must be world-readable.
        os.chmod(out / name, 0o644)


def _resolve_board(spec: str, submissions_dir: Path) -> tuple[Board, list[str]]:
    """The board ``spec`` names, by the one rule of :func:`.board.boards_dir`, and notes.

    A name is looked up where ``validate`` and ``verify`` look it up (the running
    swarm-bench's own boards); a ``.toml`` path is read from that path. A board file of that
    name beside the submissions folder that differs from the one used is named in a note
    (it used to be preferred, so ``build`` and ``validate`` ranked by different boards).
    """
    text = str(spec)
    if text.endswith(".toml") or "/" in text or os.sep in text:
        return board_mod.load_board(text), []
    board = board_mod.load_board(text)
    beside = submissions_dir.parent / "boards" / f"{text}.toml"
    notes = []
    if beside.is_file() and beside.resolve() != Path(board.source).resolve():
        try:
            other = board_mod.load_board(beside)
        except ValueError as exc:
            other, why = None, str(exc)
        if other is None or (other.digest, other.pins) != (board.digest, board.pins):
            notes.append(f"note: {beside} differs from the board used ({board.source}"
                         + (f"; {why}" if other is None else "") + "): boards are read from the installed "
                         "swarm-bench (reinstall it from this checkout), or pass --board PATH")
    return board, notes


def _default_root() -> Path:
    root = board_mod.repo_root()
    return root if root is not None else Path.cwd()


def build(submissions_dir: str | os.PathLike, out_dir: str | os.PathLike,
          board: Board) -> tuple[int, list[str]]:
    """Build the site of ``board`` from ``submissions_dir`` into ``out_dir``.

    Returns ``(number of entries, notes)``. ``ValueError`` when the board's content does
    not hash to the digest recorded for its version (:func:`.board.check_digest`): a
    board edited without a version bump would re-rank every entry silently.
    """
    board_mod.check_digest(board)
    subs, notes = load_submissions(submissions_dir, board)
    write_outputs(out_dir, build_outputs(board, subs))
    return len(subs), notes


def build_site(submissions_dir: str | os.PathLike | None = None, out_dir: str | os.PathLike | None = None,
               board: str = DEFAULT_BOARD) -> tuple[Board, Path, int, list[str]]:
    """What ``swarm-bench leaderboard build`` does: build ``board``'s site, with the repository's defaults.

    ``submissions_dir`` defaults to the repository's ``leaderboard/submissions`` and
    ``out_dir`` to its ``site/`` (the working directory stands in outside a checkout);
    ``board`` is a board name (a ``boards/<name>.toml`` beside the submissions folder
    first) or a ``.toml`` path. Returns ``(board, out_dir, number of entries, notes)``.
    """
    root = _default_root()
    subs_dir = Path(submissions_dir) if submissions_dir else root / "leaderboard" / "submissions"
    out = Path(out_dir) if out_dir else root / "site"
    resolved, board_notes = _resolve_board(board or DEFAULT_BOARD, subs_dir)
    n, notes = build(subs_dir, out, resolved)
    return resolved, out, n, board_notes + notes
