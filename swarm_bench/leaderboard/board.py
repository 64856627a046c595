"""Leaderboard boards: ``leaderboard/boards/<name>.toml``, loaded and strictly checked.

A board fixes what a submission is compared on: its tasks (with their config hashes and
env-step budgets), the evaluation protocol, the minimum number of seeds, the accepted
swarm-bench versions and the fixed normalisation references
``score = (x - random) / (reference - random)``. See ``docs/leaderboard.md`` and the
board file itself for the meaning of each field.

:func:`load_board` rejects anything unexpected (unknown or missing keys, wrong types,
bad names, ``reference == random``, duplicate tasks) with a ``ValueError`` that names
the key and the fix, so a typo in a board file never silently changes a ranking.

The board is also where the maintainers' trust lives: ``[[pinned]]`` tables name the
submission folders the maintainers checked (``tier = "baseline"`` or ``"verified"``)
together with the sha256 of their ``submission.json`` (which itself pins every
parameter file by sha256) and of the ``verification.json`` that ``verify`` wrote. A
folder whose files no longer hash to its pin loses its tier (see ``docs/leaderboard.md``,
"What the board guarantees").
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import math
import os
import re
import tomllib
from pathlib import Path
from typing import Any

from swarm_bench.core import numbers

#: The board ``submit`` and ``build`` use when none is named.
DEFAULT_BOARD = "swarm-300k"
#: Board names, method slugs and reference names: lowercase words joined by single hyphens.
SLUG_RE = re.compile(r"^[a-z0-9]+(-[a-z0-9]+)*$")
#: Longest board name (the submission schema's limit; longer names cannot be file names).
MAX_NAME_LENGTH = 64
#: Versioned task ids, e.g. ``catmouse-grid-v0``.
TASK_ID_RE = re.compile(r"^[a-z0-9]+(-[a-z0-9]+)*-v[0-9]+$")
#: Task config hashes (``swarm_bench.registry.config_hash`` writes 12 hex digits).
CONFIG_HASH_RE = re.compile(r"^[0-9a-f]{12,64}$")
#: Submission folder names ``<yyyymmdd>_<slug>``.
SUBMISSION_DIR_RE = re.compile(r"^(?P<date>[0-9]{8})_(?P<slug>[a-z0-9]+(-[a-z0-9]+)*)$")
#: The only metric boards rank by (what eval.json's ``team_return`` holds).
METRICS = ("team_return",)
#: Tiers a board pin can grant (everything unpinned is "reported").
PIN_TIERS = ("baseline", "verified")
#: Lowercase hex SHA-256 digests.
SHA256_RE = re.compile(r"^[0-9a-f]{64}$")


@dataclasses.dataclass(frozen=True)
class Pin:
    """A maintainer-checked entry: folder, tier and the sha256 of its files.

    ``verification_sha256`` is None for a pin without a verification record (allowed
    for baselines only: their code is the package's own).
    """

    folder: str
    tier: str
    submission_sha256: str
    verification_sha256: str | None = None


@dataclasses.dataclass(frozen=True)
class Reference:
    """Normalisation of one task: ``score = (x - random) / (reference - random)``."""

    random: float
    reference: float
    reference_name: str


@dataclasses.dataclass(frozen=True)
class BoardTask:
    """One task of a board: id, config hash, env-step budget per seed, references, and
    ``return_range``: the lowest and highest team return one episode of the task can pay
    (:mod:`.bounds`; every submitted return must lie inside it)."""

    id: str
    config_hash: str
    env_steps: int
    reference: Reference
    return_range: tuple[float, float] = (-math.inf, math.inf)


@dataclasses.dataclass(frozen=True)
class Protocol:
    """Evaluation protocol: episodes per seed on ``eval_keys(eval_seed, episodes_per_seed)``."""

    episodes_per_seed: int
    eval_seed: int
    verify_tolerance: float


@dataclasses.dataclass(frozen=True)
class Board:
    """A loaded, validated board (see the module docstring)."""

    name: str
    version: int
    description: str
    metric: str
    metric_doc: str
    min_seeds: int
    swarm_bench_versions: tuple[str, ...]
    protocol: Protocol
    tasks: tuple[BoardTask, ...]
    pins: tuple[Pin, ...] = ()
    source: str = ""
    #: sha256 of the board's content (:func:`content_digest`) and ``{version: digest}`` recorded
    #: in its ``[[versions]]`` tables (:func:`check_digest`).
    digest: str = ""
    recorded: tuple[tuple[int, str], ...] = ()
    #: The board's ``pins_digest`` key: sha256 of its ``[[pinned]]`` tables (:func:`pins_digest`).
    pins_recorded: str | None = None

    @property
    def baseline_submissions(self) -> tuple[str, ...]:
        """Folders pinned with tier ``baseline``, in board order."""
        return tuple(p.folder for p in self.pins if p.tier == "baseline")

    def pin(self, folder: str) -> Pin | None:
        """The :class:`Pin` of submission folder ``folder``, None when the board pins nothing there."""
        for p in self.pins:
            if p.folder == folder:
                return p
        return None

    @property
    def task_ids(self) -> tuple[str, ...]:
        """Task ids in board order."""
        return tuple(t.id for t in self.tasks)

    def task(self, task_id: str) -> BoardTask:
        """The :class:`BoardTask` with id ``task_id``; ``KeyError`` when not on the board."""
        for t in self.tasks:
            if t.id == task_id:
                return t
        raise KeyError(task_id)


# --- where boards live ---------------------------------------------------------------

def repo_root() -> Path | None:
    """The swarm-bench checkout holding ``leaderboard/boards``, or None.

    Looks beside the package first (source checkout / editable install), then in the
    current directory and its parents (an installed wheel run inside a checkout).
    """
    here = Path(__file__).resolve().parents[2]
    cwd = Path.cwd().resolve()
    for c in (here, cwd, *cwd.parents):
        if (c / "leaderboard" / "boards").is_dir():
            return c
    return None


def boards_dir() -> Path:
    """Folder of the board TOML files; ``ValueError`` if none.

    **One rule for every shipped data folder** (boards here, task files in
    :func:`swarm_bench.resources.tasks_dir`): a command reads the data of the swarm-bench
    that runs it. An installed wheel reads the copy it ships as package data
    (``swarm_bench/boards``); a source checkout (editable install) reads its own
    ``<repo>/leaderboard/boards``. A checkout's edited board is therefore used only by the
    checkout's own (editable) install; under a wheel, reinstall or pass the board's path.
    ``validate``, ``verify`` and ``build`` all resolve names here (``build`` used to prefer
    a board beside the submissions folder, so the two ranked by different boards; it now
    only notes when that file differs).
    """
    shipped = Path(__file__).resolve().parents[1] / "boards"
    if shipped.is_dir():
        return shipped
    checkout = Path(__file__).resolve().parents[2] / "leaderboard" / "boards"
    if checkout.is_dir():
        return checkout
    raise ValueError("this swarm-bench installation ships no leaderboard boards: reinstall it from your "
                     "clone (pip install --force-reinstall --no-deps .), or give the path of a board .toml "
                     "file")


def submissions_dir() -> Path:
    """Default folder of submissions: ``leaderboard/submissions`` of the checkout in use.

    That is the package's own checkout, else the current directory or its nearest parent
    holding ``leaderboard/``, else ``./leaderboard/submissions`` (may not exist yet).
    """
    root = repo_root()
    return (root if root is not None else Path.cwd()) / "leaderboard" / "submissions"


def board_names() -> list[str]:
    """Names of the boards in :func:`boards_dir`, sorted."""
    return sorted(p.stem for p in boards_dir().glob("*.toml"))


# --- loading -------------------------------------------------------------------------

def load_board(path_or_name: str | os.PathLike) -> Board:
    """Load and validate a board from a ``.toml`` path or by name (``"swarm-300k"``).

    A name is looked up in :func:`boards_dir`. Raises ``ValueError`` naming the problem
    and the fix for an unknown board, invalid TOML or any invalid field.
    """
    text = os.fspath(path_or_name)
    path = Path(text)
    if not (text.endswith(".toml") or os.sep in text or "/" in text):
        if len(text) > MAX_NAME_LENGTH or not SLUG_RE.match(text):
            raise ValueError(f"board name {text[:80]!r} is not valid: use at most {MAX_NAME_LENGTH} "
                             "lowercase letters, digits and single hyphens, or give the path of a .toml file")
        path = boards_dir() / f"{text}.toml"
        if not path.is_file():
            raise ValueError(f"unknown board {text!r}; known boards: {', '.join(board_names()) or 'none'} "
                             f"(in {boards_dir()})")
    if not path.is_file():
        raise ValueError(f"board file {path} does not exist")
    try:
        raw = tomllib.loads(path.read_text(encoding="utf-8"))
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
        raise ValueError(f"board file {path} is not valid TOML ({exc}); fix its syntax") from None
    board = parse_board(raw, source=str(path))
    if path.stem != board.name:
        raise ValueError(f"board file {path} declares name {board.name!r}; rename the file to "
                         f"{board.name}.toml or fix its name so lookups by name find it")
    return board


_TOP_REQUIRED = ("name", "version", "description", "metric", "min_seeds", "swarm_bench_versions",
                 "protocol", "tasks")
_TOP_OPTIONAL = ("metric_doc", "pinned", "versions", "pins_digest")
_PIN_REQUIRED = ("folder", "tier", "submission_sha256")
_PIN_OPTIONAL = ("verification_sha256",)
_PROTOCOL_KEYS = ("episodes_per_seed", "eval_seed", "verify_tolerance")
_TASK_KEYS = ("id", "config_hash", "env_steps", "reference", "return_range")
_VERSION_KEYS = ("version", "digest")
#: Keys left out of a board's content digest: pins grant tiers but change no score, and the
#: digest records cannot hash themselves.
_NOT_DIGESTED = ("pinned", "versions", "pins_digest")
_REFERENCE_KEYS = ("random", "reference", "reference_name")


def _keys(obj: Any, where: str, required: tuple[str, ...], optional: tuple[str, ...] = ()) -> dict:
    if not isinstance(obj, dict):
        raise ValueError(f"{where}: expected a table, got {type(obj).__name__}")
    unknown = sorted(set(obj) - set(required) - set(optional))
    if unknown:
        raise ValueError(f"{where}: unknown key(s) {unknown}; valid keys: {sorted(required + optional)}")
    missing = [k for k in required if k not in obj]
    if missing:
        raise ValueError(f"{where}: missing key(s) {missing}; add them")
    return obj


def _int(v: Any, where: str, lo: int) -> int:
    if isinstance(v, bool) or not isinstance(v, int):
        raise ValueError(f"{where}: expected an integer, got {numbers.shown(v)}")
    if v < lo:
        raise ValueError(f"{where}: must be >= {lo}, got {numbers.shown(v)}")
    return int(numbers.check(v, where))  # the numeric gate: no integer beyond 1e300


def _float(v: Any, where: str) -> float:
    try:
        return numbers.as_float(v, where) if not isinstance(v, str) else numbers.check(v, where)
    except numbers.NumberError as exc:
        raise ValueError(f"{where}: expected a finite number, {exc.reason}") from None


def _str(v: Any, where: str, pattern: re.Pattern[str] | None = None, what: str = "") -> str:
    if not isinstance(v, str) or not v.strip():
        raise ValueError(f"{where}: expected a non-empty string, got {v!r}")
    if pattern is not None and not pattern.match(v):
        raise ValueError(f"{where}: {v!r} is not a valid {what} (must match {pattern.pattern})")
    return v


def parse_board(raw: dict[str, Any], source: str = "<board>") -> Board:
    """Validate a parsed board TOML object and build a :class:`Board` (``ValueError`` if invalid)."""
    w = lambda k: f"{source}: {k}"
    if isinstance(raw, dict) and "baseline_submissions" in raw:  # the key of board files before pins
        raise ValueError(f"{w('baseline_submissions')}: replaced by [[pinned]] tables (folder, tier, "
                         "submission_sha256, verification_sha256) so a baseline is pinned by content; "
                         "see docs/leaderboard.md")
    _keys(raw, source, _TOP_REQUIRED, _TOP_OPTIONAL)
    name = _str(raw["name"], w("name"), SLUG_RE, "board name")
    metric = _str(raw["metric"], w("metric"))
    if metric not in METRICS:
        raise ValueError(f"{w('metric')}: unsupported metric {metric!r}; boards rank by {list(METRICS)}")
    versions = raw["swarm_bench_versions"]
    if not isinstance(versions, list) or not versions:
        raise ValueError(f"{w('swarm_bench_versions')}: expected a non-empty list of version strings")
    versions = [_str(v, w(f"swarm_bench_versions[{i}]")) for i, v in enumerate(versions)]
    pins = _parse_pins(raw.get("pinned", []), w)

    proto = _keys(raw["protocol"], w("protocol"), _PROTOCOL_KEYS)
    tol = _float(proto["verify_tolerance"], w("protocol.verify_tolerance"))
    if tol <= 0:
        raise ValueError(f"{w('protocol.verify_tolerance')}: must be > 0, got {tol}")
    episodes = _int(proto["episodes_per_seed"], w("protocol.episodes_per_seed"), 1)
    protocol = Protocol(episodes_per_seed=episodes,
                        eval_seed=_int(proto["eval_seed"], w("protocol.eval_seed"), 0),
                        verify_tolerance=tol)

    if not isinstance(raw["tasks"], list) or not raw["tasks"]:
        raise ValueError(f"{w('tasks')}: expected at least one [[tasks]] table")
    tasks = []
    for i, t in enumerate(raw["tasks"]):
        tw = lambda k, i=i: w(f"tasks[{i}].{k}")
        _keys(t, w(f"tasks[{i}]"), _TASK_KEYS)
        ref = _keys(t["reference"], tw("reference"), _REFERENCE_KEYS)
        rnd = _float(ref["random"], tw("reference.random"))
        top = _float(ref["reference"], tw("reference.reference"))
        if top == rnd:
            raise ValueError(f"{tw('reference')}: reference == random ({top}) makes the normalised score "
                             "undefined (division by zero); choose a reference policy that differs "
                             "from random")
        rr = t["return_range"]
        if not isinstance(rr, list) or len(rr) != 2:
            raise ValueError(f"{tw('return_range')}: expected [lowest, highest] team return of one episode "
                             "(swarm_bench.leaderboard.bounds.task_return_range gives it)")
        lo, hi = _float(rr[0], tw("return_range[0]")), _float(rr[1], tw("return_range[1]"))
        if not lo < hi:
            raise ValueError(f"{tw('return_range')}: lowest {lo} must be below highest {hi}")
        for what, v in (("reference.random", rnd), ("reference.reference", top)):
            if not lo <= v <= hi:
                raise ValueError(f"{tw(what)}: {v} lies outside the task's return_range [{lo}, {hi}]; no "
                                 "policy can score it: fix the reference or the range")
        tasks.append(BoardTask(
            id=_str(t["id"], tw("id"), TASK_ID_RE, "versioned task id (name-vN)"),
            config_hash=_str(t["config_hash"], tw("config_hash"), CONFIG_HASH_RE,
                             "config hash (lowercase hex)"),
            env_steps=_int(t["env_steps"], tw("env_steps"), 1),
            reference=Reference(random=rnd, reference=top,
                                reference_name=_str(ref["reference_name"], tw("reference.reference_name"),
                                                    SLUG_RE, "reference name")),
            return_range=(lo, hi),
        ))
    ids = [t.id for t in tasks]
    dup = sorted({x for x in ids if ids.count(x) > 1})
    if dup:
        raise ValueError(f"{w('tasks')}: task(s) {dup} listed more than once")
    return Board(
        name=name,
        version=_int(raw["version"], w("version"), 1),
        description=_str(raw["description"], w("description")),
        metric=metric,
        metric_doc=_str(raw["metric_doc"], w("metric_doc")).strip() if "metric_doc" in raw else "",
        min_seeds=_int(raw["min_seeds"], w("min_seeds"), 1),
        swarm_bench_versions=tuple(versions),
        protocol=protocol,
        tasks=tuple(tasks),
        pins=pins,
        source=source,
        digest=content_digest(raw),
        recorded=_parse_versions(raw.get("versions", []), w),
        pins_recorded=(_str(raw["pins_digest"], w("pins_digest"), SHA256_RE,
                            "sha256 (64 lowercase hex digits)") if "pins_digest" in raw else None),
    )


def content_digest(raw: dict[str, Any]) -> str:
    """sha256 (hex) of a parsed board's content: canonical JSON (sorted keys) of every key but
    the ``[[pinned]]`` and ``[[versions]]`` tables, so comments and layout do not count."""
    body = {k: v for k, v in raw.items() if k not in _NOT_DIGESTED}
    text = json.dumps(body, sort_keys=True, separators=(",", ":"), ensure_ascii=True, allow_nan=False)
    return hashlib.sha256(text.encode("ascii")).hexdigest()


def pins_digest(pins: tuple[Pin, ...]) -> str:
    """sha256 (hex) of a board's pins: canonical JSON of every pin's four fields, in folder order.

    Recorded in the board as ``pins_digest``, so a changed hex digit of a pin, or a pin
    removed, is a refused board (:func:`check_digest`), never a silently demoted baseline.
    """
    rows = sorted([p.folder, p.tier, p.submission_sha256, p.verification_sha256] for p in pins)
    return hashlib.sha256(json.dumps(rows, separators=(",", ":")).encode("ascii")).hexdigest()


def _parse_versions(raw: Any, w) -> tuple[tuple[int, str], ...]:
    """The ``[[versions]]`` tables: ``((version, digest), ...)`` in increasing version order."""
    if not isinstance(raw, list):
        raise ValueError(f"{w('versions')}: expected [[versions]] tables (version, digest)")
    out = []
    for i, t in enumerate(raw):
        _keys(t, w(f"versions[{i}]"), _VERSION_KEYS)
        out.append((_int(t["version"], w(f"versions[{i}].version"), 1),
                    _str(t["digest"], w(f"versions[{i}].digest"), SHA256_RE,
                         "sha256 (64 lowercase hex digits)")))
    nums = [v for v, _ in out]
    if nums != sorted(set(nums)):
        raise ValueError(f"{w('versions')}: versions {nums} must increase, each recorded once (the list only "
                         "grows: a bumped board adds a table)")
    return tuple(out)


def check_digest(board: Board) -> None:
    """``ValueError`` unless ``board``'s content hashes to the digest recorded for its version.

    Changing anything that scores entries (tasks, budgets, protocol, references, ranges)
    re-ranks the board, so it must come with a version bump: the new version and its digest
    are added as a ``[[versions]]`` table. Pins are not content (they change no score).
    """
    recorded = dict(board.recorded)
    table = f'[[versions]]\nversion = {board.version}\ndigest = "{board.digest}"'
    if board.version not in recorded:
        raise ValueError(f"board {board.name} ({board.source}) records no content digest for version "
                         f"{board.version}: add the table  {table}  (and only with a version that no "
                         "published build used)")
    if recorded[board.version] != board.digest:
        raise ValueError(f"board {board.name} ({board.source}): its content changed since version "
                         f"{board.version} was recorded (digest {board.digest}, recorded "
                         f"{recorded[board.version]}): a change of tasks, budgets, protocol, references or "
                         f"ranges re-ranks every entry, so bump `version` to {max(recorded) + 1} and add "
                         "its [[versions]] table, or undo the change")
    got = pins_digest(board.pins)
    if (board.pins or board.pins_recorded is not None) and board.pins_recorded != got:
        what = "records none" if board.pins_recorded is None else f"records {board.pins_recorded}"
        raise ValueError(f"board {board.name} ({board.source}): its [[pinned]] tables hash to {got}, but "
                         f"its pins_digest {what}: a pin was changed or removed since the maintainers "
                         f"recorded them; restore the pins, or (a maintainer, on purpose) set "
                         f'pins_digest = "{got}"')
    if board.version != max(recorded):
        raise ValueError(f"board {board.name} ({board.source}) is at version {board.version}, but version "
                         f"{max(recorded)} is recorded: a version never goes back; restore the newer content")


def _parse_pins(raw: Any, w) -> tuple[Pin, ...]:
    """The ``[[pinned]]`` tables of a board (``ValueError`` naming the table and the fix)."""
    if not isinstance(raw, list):
        raise ValueError(f"{w('pinned')}: expected [[pinned]] tables")
    pins = []
    for i, t in enumerate(raw):
        where = f"pinned[{i}]"
        _keys(t, w(where), _PIN_REQUIRED, _PIN_OPTIONAL)
        folder = _str(t["folder"], w(f"{where}.folder"), SUBMISSION_DIR_RE,
                      "submission folder name <yyyymmdd>_<slug>")
        tier = _str(t["tier"], w(f"{where}.tier"))
        if tier not in PIN_TIERS:
            raise ValueError(f"{w(where + '.tier')}: {tier!r} is not one of {list(PIN_TIERS)} (unpinned "
                             "entries are 'reported' without a pin)")
        sub = _str(t["submission_sha256"], w(f"{where}.submission_sha256"), SHA256_RE,
                   "sha256 (64 lowercase hex digits)")
        ver = t.get("verification_sha256")
        if ver is not None:
            ver = _str(ver, w(f"{where}.verification_sha256"), SHA256_RE, "sha256 (64 lowercase hex digits)")
        elif tier == "verified":
            raise ValueError(f"{w(where)}: a verified pin needs verification_sha256 (the sha256 of the "
                             "verification.json that 'swarm-bench leaderboard verify' wrote)")
        pins.append(Pin(folder, tier, sub, ver))
    folders = [p.folder for p in pins]
    dup = sorted({f for f in folders if folders.count(f) > 1})
    if dup:
        raise ValueError(f"{w('pinned')}: folder(s) {dup} pinned more than once; keep one pin each")
    return tuple(pins)


def pin_toml(pin: Pin) -> str:
    """The ``[[pinned]]`` table of ``pin`` as TOML text (what maintainers paste into a board)."""
    lines = ["[[pinned]]", f'folder = "{pin.folder}"', f'tier = "{pin.tier}"',
             f'submission_sha256 = "{pin.submission_sha256}"']
    if pin.verification_sha256 is not None:
        lines.append(f'verification_sha256 = "{pin.verification_sha256}"')
    return "\n".join(lines) + "\n"


def installed_config_hash(task_id: str) -> str | None:
    """``swarm_bench.make(task_id).config_hash`` of the installed task, None if not registered."""
    return _installed_hash(task_id)


def _installed_hash(task_id: str) -> str | None:
    if task_id not in _HASH_CACHE:
        import swarm_bench
        from swarm_bench.registry import task_ids

        _HASH_CACHE[task_id] = swarm_bench.make(task_id).config_hash if task_id in task_ids() else None
    return _HASH_CACHE[task_id]


_HASH_CACHE: dict[str, str | None] = {}


def board_problems(board: Board) -> list[str]:
    """Everything wrong with ``board`` itself, one line each: its recorded digests
    (:func:`check_digest`: content and pins) and the installed tasks (:func:`check_installed_hashes`).

    ``validate`` and ``verify`` run this as ``build`` does, so all three judge by the same board.
    The digests are required of the installation's own boards (:func:`boards_dir`) and of any
    board that records them; a draft board given by path that records none (a maintainer's
    local board, a test's) is held to them by ``build`` only. Cached per board content.
    """
    key = (board.source, board.digest, pins_digest(board.pins), board.pins_recorded, board.recorded)
    if key not in _BOARD_CACHE:
        out = []
        if _installed(board) or board.recorded or board.pins_recorded is not None:
            try:
                check_digest(board)
            except ValueError as exc:
                out.append(str(exc))
        out += check_installed_hashes(board)
        _BOARD_CACHE[key] = out
    return list(_BOARD_CACHE[key])


_BOARD_CACHE: dict[tuple, list[str]] = {}


def _installed(board: Board) -> bool:
    try:
        return Path(board.source).resolve().parent == boards_dir().resolve()
    except (OSError, ValueError):
        return False


def check_installed_hashes(board: Board) -> list[str]:
    """Messages for every board task whose config hash differs from the installed task's.

    Empty when the installed swarm-bench defines every board task exactly as the board
    does. A task missing from the registry is reported too.
    """
    out = []
    for t in board.tasks:
        got = installed_config_hash(t.id)
        if got is None:
            out.append(f"board {board.name}: task {t.id} is not registered in this swarm-bench installation "
                       "(see 'swarm-bench list'); install a swarm-bench version the board accepts "
                       f"({', '.join(board.swarm_bench_versions)})")
        elif got != t.config_hash:
            out.append(f"board {board.name}: task {t.id} has config hash {t.config_hash} on the board but "
                       f"{got} in this installation; the task definition changed: install a swarm-bench "
                       f"version the board accepts ({', '.join(board.swarm_bench_versions)}) or bump "
                       "the board")
        else:
            from swarm_bench.leaderboard.bounds import task_return_range

            want = task_return_range(t.id)
            if tuple(t.return_range) != want:
                out.append(f"board {board.name}: task {t.id} has return_range {list(t.return_range)} on the "
                           f"board, but the installed task can pay {list(want)} per episode "
                           "(swarm_bench.leaderboard.bounds); write that range and bump the board")
    return out
