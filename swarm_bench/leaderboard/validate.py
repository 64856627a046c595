"""Validate leaderboard submission folders: list EVERY problem, each with its fix.

A submission folder ``<yyyymmdd>_<slug>/`` holds ``submission.json`` (structure: the
JSON Schema of :mod:`.schema`), optionally ``verification.json`` (written by
``verify``) and ``params/<task_id>/seed_<k>.safetensors`` files referenced by the JSON.
:func:`validate_submission` checks, without stopping at the first problem:

- the folder: name ``<yyyymmdd>_<slug>`` (a real date), only allowed files, no symlinks
  or special files, size limits (:data:`MAX_SUBMISSION_BYTES`, :data:`MAX_PARAMS_BYTES`,
  :data:`MAX_DIR_BYTES`);
- ``submission.json``: UTF-8 JSON, no duplicate keys, no ``NaN``/``Infinity`` (literal or
  overflowing), then the JSON Schema through ``jsonschema`` (unknown/missing keys, types,
  patterns) at every level;
- against the board: board name, accepted swarm-bench version, exactly the board's
  tasks, config hashes equal to the board's AND the installed task's, ``env_steps``
  within the budget, the board's evaluation protocol, exactly ``episodes_per_seed``
  returns per seed, seeds exactly ``"0".."N-1"`` with ``N >= min_seeds`` and the same
  ``N`` for every task, ``method.slug`` equal to the folder's slug, a safe https URL;
- parameter files: named ``params/<task>/seed_<k>.safetensors`` for a task/seed of the
  results, inside the folder, present, sha256 as claimed, parseable safetensors (parsed
  with safetensors, never pickle) of float32 tensors with the right metadata; every
  file under ``params/`` must be referenced;
- trust (:mod:`.trust`): a ``verification.json`` only where the board pins one (a
  submitter's own record is rejected), and a pinned folder's files unchanged;
- bounds: JSON nested at most :data:`.jsonlimits.MAX_JSON_DEPTH` levels; a folder that
  cannot be checked at all is one folder's problem, and a folder of submissions is also
  checked for entries copying another's parameters or returns.

:func:`validate_path` runs it on one folder or on every folder inside a path
(``swarm-bench leaderboard validate PATH [--json] [--board B]``, :mod:`swarm_bench.cli.leaderboard`).
"""

from __future__ import annotations

import dataclasses
import datetime
import hashlib
import itertools
import json
import math
import os
import re
import stat
import urllib.parse
from pathlib import Path
from typing import Any

from swarm_bench.leaderboard import schema as schema_mod
from swarm_bench.leaderboard import trust
from swarm_bench.leaderboard.board import (
    SUBMISSION_DIR_RE,
    Board,
    installed_config_hash,
    load_board,
)
from swarm_bench.leaderboard.bounds import return_problem
from swarm_bench.leaderboard.jsonlimits import depth_problem

MIB = 1 << 20
#: Size limits (bytes). Module attributes so tests can lower them.
MAX_SUBMISSION_BYTES = 8 * MIB
MAX_VERIFICATION_BYTES = 8 * MIB
MAX_PARAMS_BYTES = 16 * MIB
MAX_DIR_BYTES = 128 * MIB
#: At most this many number problems (NaN, ...) are listed one by one; the rest are counted.
MAX_LISTED_NUMBER_PROBLEMS = 50
#: Schema problems listed per file; the checker stops after MAX_SCHEMA_ERRORS raw errors, so a
#: file that is wrong everywhere costs no more time than one of that many defects.
MAX_LISTED_SCHEMA_PROBLEMS = 200
#: Returns outside a task's range listed per seed.
MAX_LISTED_RANGE_PROBLEMS = 5
MAX_SCHEMA_ERRORS = 2000

TOP_FILES = ("submission.json", "verification.json")
VERIFICATION_FORMAT = "swarm-bench-verification-v1"
_PARAMS_FILE_RE = re.compile(schema_mod.PARAMS_FILE_PATTERN)
_TASK_DIR_RE = re.compile(schema_mod.TASK_ID_PATTERN)
_IDENT_RE = re.compile(r"^[A-Za-z_][A-Za-z0-9_]*$")


@dataclasses.dataclass(frozen=True)
class Problem:
    """One problem of a submission.

    ``where``: a JSON path into submission.json (``$.results["catmouse-grid-v0"].env_steps``)
    or a file path relative to the submission folder (``.`` = the folder itself);
    ``problem``: what is wrong; ``fix``: how to fix it.
    """

    where: str
    problem: str
    fix: str

    def to_dict(self) -> dict[str, str]:
        """Plain dict (for ``--json``)."""
        return dataclasses.asdict(self)


#: Longest text of one field of a :class:`Problem`: submitted strings are quoted in problems,
#: and a 1 MB board name must not become a 1 MB report line.
MAX_PROBLEM_TEXT = 400


def one_line(text: str, limit: int = MAX_PROBLEM_TEXT) -> str:
    """``text`` on one line (line breaks shown as ``\\n``), cut to ``limit`` characters."""
    text = text.replace("\r", "\\r").replace("\n", "\\n")
    return text if len(text) <= limit else text[: limit - 20] + f"... ({len(text)} chars)"


class Problems(list):
    """Collects :class:`Problem` rows (``add(where, problem, fix)``); validate and verify share it.

    Every field is made one line of bounded length (:func:`one_line`).
    """

    def add(self, where: str, problem: str, fix: str) -> None:
        self.append(Problem(one_line(where), one_line(problem), one_line(fix, 2 * MAX_PROBLEM_TEXT)))


def _child(where: str, key: Any) -> str:
    if isinstance(key, int):
        return f"{where}[{key}]"
    return f"{where}.{key}" if _IDENT_RE.match(key) else f"{where}[{json.dumps(key)}]"


# --- JSON parsing: duplicate keys and non-finite numbers ------------------------------------------

class _NonFinite:
    """Stands in for a ``NaN``/``Infinity``/``-Infinity`` literal so parsing can go on."""

    def __init__(self, literal: str) -> None:
        self.literal = literal


class _Obj(dict):
    """A parsed JSON object that remembers its duplicate keys."""

    dups: list[str]


def _pairs_hook(pairs: list[tuple[str, Any]]) -> _Obj:
    obj = _Obj()
    obj.dups = []
    for k, v in pairs:
        if k in obj:
            obj.dups.append(k)
        obj[k] = v
    return obj


def read_limited(path: Path, limit: int) -> bytes | None:
    """At most ``limit + 1`` bytes of ``path``, never following a symlink (None on error)."""
    try:
        fd = os.open(path, os.O_RDONLY | getattr(os, "O_NOFOLLOW", 0))
    except OSError:
        return None
    with os.fdopen(fd, "rb") as fh:
        return fh.read(limit + 1)


def parse_json_strict(data: bytes, name: str, probs: Problems) -> tuple[bool, Any]:
    """Parse ``data`` as UTF-8 JSON, adding problems for invalid JSON, duplicate keys and
    non-finite numbers. Returns ``(ok, obj)``; ``obj`` has NaN in place of bad numbers."""
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError as exc:
        probs.add(name, f"not UTF-8 text ({exc})", f"save {name} as UTF-8 JSON")
        return False, None
    too_deep = depth_problem(text)
    if too_deep is not None:  # checked on the text: parsing it could exhaust the stack or the time
        probs.add(name, too_deep, f"flatten {name}: no legitimate entry nests more than a few levels or "
                  "holds that many keys")
        return False, None
    try:
        obj = json.loads(text, object_pairs_hook=_pairs_hook, parse_constant=_NonFinite)
    except (json.JSONDecodeError, ValueError, RecursionError) as exc:
        probs.add(name, f"not valid JSON ({exc})", f"fix the JSON syntax of {name} (check it with "
                  "'python -m json.tool')")
        return False, None
    count = [0]

    def number_problem(where: str, what: str) -> None:
        count[0] += 1
        if count[0] <= MAX_LISTED_NUMBER_PROBLEMS:
            probs.add(where, what, "write finite numbers only; NaN and Infinity are not JSON and are not "
                                   "allowed (a diverged run must be fixed, not submitted)")

    def clean(x: Any, where: str) -> Any:
        if isinstance(x, _NonFinite):
            number_problem(where, f"non-finite number literal {x.literal}")
            return math.nan
        if isinstance(x, float) and not math.isfinite(x):
            number_problem(where, f"number {x} is not finite (it overflows a double)")
            return math.nan
        if isinstance(x, _Obj):
            for k in x.dups:
                dup_count[0] += 1
                if dup_count[0] <= MAX_LISTED_NUMBER_PROBLEMS:
                    probs.add(_child(where, k[:80]),
                              f"duplicate key {k[:80]!r} (JSON readers disagree on which value wins)",
                              "keep exactly one entry for this key")
            return {k: clean(v, _child(where, k)) for k, v in x.items()}
        if isinstance(x, list):
            return [clean(v, _child(where, i)) for i, v in enumerate(x)]
        return x

    dup_count = [0]
    obj = clean(obj, "$")
    if dup_count[0] > MAX_LISTED_NUMBER_PROBLEMS:
        probs.add("$", f"{dup_count[0] - MAX_LISTED_NUMBER_PROBLEMS} more duplicate keys not listed",
                  "keep exactly one entry for every key")
    if count[0] > MAX_LISTED_NUMBER_PROBLEMS:
        probs.add("$", f"{count[0] - MAX_LISTED_NUMBER_PROBLEMS} more non-finite numbers not listed",
                  "write finite numbers only")
    return True, obj


# --- schema check: the jsonschema validator, problems worded with their fixes --------------------

_JSON_TYPES = {"object": "a JSON object", "array": "a JSON array", "string": "a JSON string",
               "integer": "a JSON integer", "number": "a JSON number", "boolean": "true or false",
               "null": "null"}


def _type_ok(x: Any, t: str) -> bool:
    if t == "object":
        return isinstance(x, dict)
    if t == "array":
        return isinstance(x, list)
    if t == "string":
        return isinstance(x, str)
    if t == "boolean":
        return isinstance(x, bool)
    if t == "integer":
        return isinstance(x, int) and not isinstance(x, bool)
    if t == "number":
        return isinstance(x, int | float) and not isinstance(x, bool)
    if t == "null":
        return x is None
    raise ValueError(f"schema type {t!r} not supported")


def _kind(x: Any) -> str:
    for t in ("boolean", "integer", "number", "string", "array", "object", "null"):
        if _type_ok(x, t):
            return "a fractional number" if t == "number" else _JSON_TYPES[t]
    return type(x).__name__


_VALIDATOR_CLASS: Any = None


def _validator_class() -> Any:
    """Draft 2020-12 of ``jsonschema``, with four keywords read as this board's files mean them.

    - ``integer`` is a JSON integer only: jsonschema also counts ``300000.0``, which the
      schema's readers (``json`` gives a float) do not;
    - ``const`` compares types too (``1.0`` is not the format version ``1``);
    - ``pattern`` matches the whole string (ECMA-262's ``$``; Python's also matches before
      a final newline, which would let ``"slug\n"`` through);
    - ``required``, ``propertyNames`` and ``additionalProperties: false`` report each key
      as its own error at the key's path (one problem, one fix, each), in file order.
    """
    global _VALIDATOR_CLASS
    if _VALIDATOR_CLASS is not None:
        return _VALIDATOR_CLASS
    from jsonschema import Draft202012Validator, ValidationError, validators

    def const(validator, c, instance, schema):
        if type(instance) is not type(c) or instance != c:
            yield ValidationError(f"{instance!r} is not {c!r}")

    def pattern(validator, pat, instance, schema):
        if validator.is_type(instance, "string") and not re.fullmatch(pat, instance):
            yield ValidationError(f"{instance!r} does not match {pat!r}")

    def required(validator, keys, instance, schema):
        if validator.is_type(instance, "object"):
            for k in keys:
                if k not in instance:
                    yield ValidationError(f"{k!r} is a required property", path=[k])

    def property_names(validator, names, instance, schema):
        if validator.is_type(instance, "object"):
            for k in instance:
                if any(True for _ in validator.descend(instance=k, schema=names)):
                    yield ValidationError(f"key {k!r} is not a valid name", path=[k])

    def additional_properties(validator, extra, instance, schema):
        if not validator.is_type(instance, "object"):
            return
        props = schema.get("properties", {})
        for k in instance:
            if k in props:
                continue
            if validator.is_type(extra, "object"):
                yield from validator.descend(instance[k], extra, path=k)
            elif extra is False:
                yield ValidationError(f"unknown key {k!r}", path=[k])

    default_items = Draft202012Validator.VALIDATORS["items"]

    def items(validator, sub, instance, schema):
        # The returns lists are the bulk of a submission (up to a million numbers): checked
        # here in one pass, jsonschema's per-item descent cost ~5 us a number.
        if sub == {"type": "number"} and validator.is_type(instance, "array"):
            for i, x in enumerate(instance):
                if isinstance(x, bool) or not isinstance(x, int | float):
                    yield from validator.descend(x, sub, path=i)
            return
        yield from default_items(validator, sub, instance, schema)

    strict_integer = Draft202012Validator.TYPE_CHECKER.redefine(
        "integer", lambda checker, x: isinstance(x, int) and not isinstance(x, bool))
    _VALIDATOR_CLASS = validators.extend(
        Draft202012Validator,
        {"const": const, "pattern": pattern, "required": required, "propertyNames": property_names,
         "additionalProperties": additional_properties, "items": items},
        type_checker=strict_integer)
    return _VALIDATOR_CLASS


#: What is wrong with a value failing a keyword: templates over ``x`` (the value), ``v`` (the
#: keyword's value), ``xj``/``vj`` (their JSON), ``n`` (the value's length) and ``kind``/``want``
#: (its JSON type and the one expected).
_PROBLEM = {
    "const": "is {xj}, must be {vj}",
    "type": "is {kind}, expected {want}",
    "minLength": "is shorter than {v} character(s)",
    "maxLength": "is {n} characters long, at most {v} allowed",
    "pattern": "{xj:.200} does not match {v}",
    "minimum": "is {x}, must be >= {v}",
    "maximum": "is {x}, must be <= {v}",
    "minItems": "has {n} item(s), at least {v} needed",
    "maxItems": "has {n} items, at most {v} allowed",
    "minProperties": "has {n} entries, at least {v} needed",
}
#: The fix, where it is not "fix it"; the schema node's description follows it.
_FIX = {"const": "set it to {vj}", "type": "write {want}", "minLength": "fill it in",
        "maxLength": "shorten it", "minProperties": "fill it in"}


def _problem(err: Any, where: str) -> tuple[str, str, str] | None:
    """``(where, problem, fix)`` of one jsonschema error (None for a keyword the schema does not use)."""
    x, sch, v, kw = err.instance, err.schema, err.validator_value, err.validator
    doc = sch.get("description", "") if isinstance(sch, dict) else ""
    hint = f" ({doc})" if doc else ""
    if kw in _PROBLEM:
        xj = json.dumps(x)
        fields = {"x": x, "v": v, "xj": xj if len(xj) <= 200 else xj[:200] + "...", "vj": json.dumps(v),
                  "kind": _kind(x),
                  "n": len(x) if isinstance(x, str | list | dict) else 0,
                  "want": _JSON_TYPES.get(v, v) if isinstance(v, str) else v}
        fix = _FIX.get(kw, "fix it").format(**fields)
        return where, _PROBLEM[kw].format(**fields), fix + hint
    # The per-key keywords: the error's path ends in the key (see _validator_class).
    key = err.path[-1] if err.path else None
    props = sch.get("properties", {})
    if kw == "required":
        sub = props.get(key, {}).get("description", "")
        return where, "required key is missing", f"add {key!r}" + (f" ({sub})" if sub else "")
    if kw == "propertyNames":
        return where, f"key {key!r} does not match {v.get('pattern')}", f"rename or remove it{hint}"
    if kw == "additionalProperties":
        return where, f"unknown key {key!r}", f"remove it; allowed keys here: {', '.join(props) or 'none'}"
    return None


def check_schema(x: Any, sch: dict[str, Any], where: str, probs: Problems,
                 root: dict[str, Any] | None = None) -> None:
    """Check ``x`` against the JSON Schema ``sch`` (draft 2020-12, :mod:`.schema`), adding problems.

    The validation is ``jsonschema``'s (see :func:`_validator_class` for the four keywords
    read strictly); this function words each error as a problem at its JSON path under
    ``where`` with a fix, using the ``description`` of the schema node as the hint. The
    value under a key whose name is invalid is not checked further (the key is the
    problem). ``root`` is accepted for compatibility and ignored: ``$ref`` resolves
    against ``sch``.
    """
    # The errors come lazily: a file with a defect at every value stops costing time once
    # MAX_SCHEMA_ERRORS are in (the rest is summarised in one line).
    errors = list(itertools.islice(_validator_class()(sch).iter_errors(x), MAX_SCHEMA_ERRORS + 1))
    more = len(errors) > MAX_SCHEMA_ERRORS
    errors = errors[:MAX_SCHEMA_ERRORS]
    bad_names = {tuple(e.absolute_path) for e in errors if e.validator == "propertyNames"}
    # A value of the wrong type (or not the constant) is one problem: the node's other
    # keywords (a minimum on a fractional "integer") would only repeat it.
    wrong = {(tuple(e.absolute_path), id(e.schema)) for e in errors if e.validator in ("type", "const")}
    listed = 0
    for err in errors:
        path = tuple(err.absolute_path)
        # Prefixes by set lookup (paths are at most MAX_JSON_DEPTH long): comparing every
        # error with every bad name was quadratic.
        if err.validator != "propertyNames" and any(path[:i] in bad_names for i in range(len(path) + 1)):
            continue
        if err.validator not in ("type", "const") and (path, id(err.schema)) in wrong:
            continue
        at = where
        for step in path:
            at = _child(at, step)
        row = _problem(err, at)
        if row is None:
            raise ValueError(f"schema keyword {err.validator!r} has no problem wording; add it to _problem")
        if listed == MAX_LISTED_SCHEMA_PROBLEMS:
            more = True
            break
        probs.add(*row)
        listed += 1
    if more:
        probs.add(where, f"more structure problems than the {listed} listed (checking stopped there)",
                  "fix the problems listed, then validate again; a file written by 'swarm-bench leaderboard "
                  "submit' has none")


# --- the folder ---------------------------------------------------------------------------------

@dataclasses.dataclass
class _Scan:
    files: dict[str, int]          # regular files: relative path -> size
    params: set[str]               # well-named params files among them
    total: int


def _scan(root: Path, probs: Problems) -> _Scan:
    files: dict[str, int] = {}
    params: set[str] = set()
    total = 0
    for dirpath, dirnames, filenames in os.walk(root, followlinks=False):
        rel_dir = os.path.relpath(dirpath, root)
        rel_dir = "" if rel_dir == "." else rel_dir.replace(os.sep, "/") + "/"
        keep = []
        for name in sorted(dirnames):
            rel = rel_dir + name
            st = os.lstat(os.path.join(dirpath, name))
            if stat.S_ISLNK(st.st_mode):
                probs.add(rel, "is a symbolic link (it may point outside the submission folder)",
                          "replace the link by a real folder holding the files")
            elif rel == "params" or (rel_dir == "params/" and _TASK_DIR_RE.match(name)):
                keep.append(name)
            else:
                probs.add(rel + "/", "folder not allowed in a submission",
                          "remove it: a submission holds only submission.json, verification.json and "
                          "params/<task_id>/seed_<k>.safetensors")
        dirnames[:] = keep  # do not descend into rejected folders (one problem each is enough)
        for name in sorted(filenames):
            rel = rel_dir + name
            st = os.lstat(os.path.join(dirpath, name))
            if stat.S_ISLNK(st.st_mode):
                probs.add(rel, "is a symbolic link (it may point outside the submission folder)",
                          "replace the link by a copy of the file")
                continue
            if not stat.S_ISREG(st.st_mode):
                probs.add(rel, "is not a regular file", "remove it")
                continue
            total += st.st_size
            if rel in TOP_FILES:
                files[rel] = st.st_size
            elif _PARAMS_FILE_RE.match(rel):
                files[rel] = st.st_size
                params.add(rel)
            else:
                probs.add(rel, "file not allowed in a submission",
                          "remove it: only submission.json, verification.json and "
                          "params/<task_id>/seed_<k>.safetensors are allowed")
    if total > MAX_DIR_BYTES:
        probs.add(".", f"the folder holds {total} bytes, more than the limit {MAX_DIR_BYTES}",
                  "shrink the parameter files (or leave them out: params are optional)")
    return _Scan(files, params, total)


def _check_dir_name(root: Path, probs: Problems) -> str | None:
    """The slug of a well-formed folder name, else None (with a problem added)."""
    m = SUBMISSION_DIR_RE.match(root.name)
    fix = "name the folder <yyyymmdd>_<slug> (the submission date and method.slug), e.g. 20261214_ippo"
    if m is None:
        probs.add(".", f"folder name {root.name!r} is not <yyyymmdd>_<slug>", fix)
        return None
    try:
        datetime.datetime.strptime(m.group("date"), "%Y%m%d")
    except ValueError:
        probs.add(".", f"folder name {root.name!r} starts with {m.group('date')!r}, not a valid date", fix)
    if len(m.group("slug")) > 40:
        probs.add(".", f"slug {m.group('slug')!r} is longer than 40 characters", fix)
    return m.group("slug")


def _read_json_file(root: Path, name: str, scan: _Scan, limit: int, probs: Problems,
                    required: bool) -> Any:
    if name not in scan.files:
        if required and not os.path.lexists(root / name):
            probs.add(name, "is missing", f"write {name} (see docs/submission.schema.json)")
        return None
    if scan.files[name] > limit:
        probs.add(name, f"is {scan.files[name]} bytes, more than the limit {limit}",
                  "shrink it (fewer evaluation episodes are not allowed: drop free-text or hyperparameter "
                  "bulk)")
        return None
    data = read_limited(root / name, limit)
    if data is None or len(data) > limit:
        probs.add(name, "cannot be read (or grew past the size limit while reading)", "rewrite it")
        return None
    ok, obj = parse_json_strict(data, name, probs)
    return obj if ok else None


# --- board-dependent checks ---------------------------------------------------------------------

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


def _check_params_file(root: Path, rel: str, claimed_sha: Any, task: str, seed: int, algo: Any,
                       scan: _Scan, probs: Problems) -> None:
    from swarm_bench.leaderboard.params_io import FORMAT, read_params_bytes

    if rel not in scan.files:
        if not os.path.lexists(root / rel):
            probs.add(rel, "referenced by submission.json but missing",
                      "add the file, or remove the 'params' entry of that seed")
        else:  # reached through a symlink or not a regular file (reported by the scan)
            probs.add(rel, "is not a regular file inside the submission folder", "replace it by a real file")
        return
    size = scan.files[rel]
    if size > MAX_PARAMS_BYTES:
        probs.add(rel, f"is {size} bytes, more than the limit {MAX_PARAMS_BYTES}",
                  "submit a smaller network or leave the parameters out")
        return
    data = read_limited(root / rel, MAX_PARAMS_BYTES)
    if data is None or len(data) > MAX_PARAMS_BYTES:
        probs.add(rel, "cannot be read", "rewrite it")
        return
    digest = hashlib.sha256(data).hexdigest()
    if isinstance(claimed_sha, str) and digest != claimed_sha:
        probs.add(rel, f"sha256 is {digest}, submission.json claims {claimed_sha}",
                  "write the file's real sha256 into submission.json (or restore the file)")
    try:
        tensors, meta = read_params_bytes(data, rel)
    except ValueError as exc:
        probs.add(rel, str(exc), "write it with swarm_bench.leaderboard.params_io.save_params")
        return
    bad = sorted(n for n, a in tensors.items() if a.dtype.name != "float32")
    if bad:
        probs.add(rel, f"tensor(s) {bad[:5]} are not float32", "store float32 parameters only")
    want = {"format": FORMAT, "task_id": task, "seed": str(seed)}
    if isinstance(algo, str):
        want["algo"] = algo
    for k, v in want.items():
        if meta.get(k) != v:
            probs.add(rel, f"metadata {k!r} is {meta.get(k)!r}, expected {v!r}",
                      "write the file with swarm_bench.leaderboard.params_io.save_params")
    if "algo" not in meta:
        probs.add(rel, "metadata lacks 'algo'", "write the file with save_params")


def _check_params_ref(root: Path, ref: Any, where: str, task: str, seed: int, algo: Any, scan: _Scan,
                      referenced: set[str], probs: Problems) -> None:
    if not isinstance(ref, dict) or not isinstance(ref.get("file"), str):
        return  # the schema check reported it
    rel = ref["file"]
    expected = f"params/{task}/seed_{seed}.safetensors"
    escape = (rel.startswith(("/", "~")) or re.match(r"^[A-Za-z]:", rel) or "\\" in rel
              or ".." in rel.split("/") or "\x00" in rel)
    if escape:
        probs.add(_child(where, "file"), f"{rel!r} is absolute, uses '..' or backslashes: it leaves the "
                  "submission folder", f"use the relative path {expected!r}")
        return
    if rel != expected:
        probs.add(_child(where, "file"), f"{rel!r} is not the file name of task {task} seed {seed}",
                  f"name it {expected!r}")
        return
    referenced.add(rel)
    _check_params_file(root, rel, ref.get("sha256"), task, seed, algo, scan, probs)


def _check_against_board(sub: dict[str, Any], board: Board, root: Path, slug: str | None, scan: _Scan,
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
            if isinstance(rets, list):
                _check_return_range(rets, _child(ewhere, "returns"), task, bt.return_range, probs)
            if "params" in entry:
                _check_params_ref(root, entry["params"], _child(ewhere, "params"), task, int(k), algo, scan,
                                  referenced, probs)
    if len(set(n_seeds.values())) > 1:
        probs.add("$.results", f"tasks have different numbers of seeds: {n_seeds}",
                  "submit the same seeds 0..N-1 for every task")


def _check_return_range(rets: list[Any], where: str, task: str, rng: tuple[float, float],
                        probs: Problems) -> None:
    """A problem for every return (the first few listed) that task ``task`` cannot pay (:mod:`.bounds`)."""
    bad = []
    for i, r in enumerate(rets):
        if isinstance(r, bool) or not isinstance(r, int | float) or (isinstance(r, float) and math.isnan(r)):
            continue  # not a number, or a non-finite one: reported already
        why = return_problem(r, *rng)
        if why is not None:
            bad.append((i, why))
    for i, why in bad[:MAX_LISTED_RANGE_PROBLEMS]:
        probs.add(_child(where, i), f"return {why} (task {task})",
                  "report the team_return values swarm-bench eval measured; no episode of this task can "
                  "pay more or less")
    if len(bad) > MAX_LISTED_RANGE_PROBLEMS:
        probs.add(where, f"{len(bad) - MAX_LISTED_RANGE_PROBLEMS} more returns outside the task's range "
                  f"[{rng[0]:g}, {rng[1]:g}]", "report the team_return values swarm-bench eval measured")


def _check_verification(obj: Any, probs: Problems) -> None:
    if not isinstance(obj, dict) or obj.get("format") != VERIFICATION_FORMAT:
        probs.add("verification.json", f"is not a {VERIFICATION_FORMAT} object",
                  "delete it and run 'swarm-bench leaderboard verify' to rewrite it")


def _check_trust(root: Path, board: Board, scan: _Scan, probs: Problems) -> None:
    """Pin problems (:func:`.trust.check_pin`): a changed pinned entry, a self-written verification."""
    if board.pin(root.name) is None and "verification.json" not in scan.files:
        return
    sub = read_limited(root / "submission.json", MAX_SUBMISSION_BYTES) if "submission.json" in scan.files \
        else None
    ver = read_limited(root / "verification.json", MAX_VERIFICATION_BYTES) \
        if "verification.json" in scan.files else None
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
        return list(probs)
    slug = _check_dir_name(root, probs)
    scan = _scan(root, probs)
    sub = _read_json_file(root, "submission.json", scan, MAX_SUBMISSION_BYTES, probs, required=True)
    if "verification.json" in scan.files:
        ver = _read_json_file(root, "verification.json", scan, MAX_VERIFICATION_BYTES, probs, required=False)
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
            _check_against_board(sub, board, root, slug, scan, probs, referenced)
            if trust:
                _check_trust(root, board, scan, probs)
    for rel in sorted(scan.params - referenced):
        probs.add(rel, "is not referenced by submission.json (or its entry is invalid)",
                  "reference it in results[task].seeds[k].params, or delete it")
    return list(probs)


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
    _add_duplicates(folders, board, reports)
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


def _add_duplicates(folders: list[Path], board: Board | None, reports: dict[str, list[Problem]]) -> None:
    """Add a problem to every folder that copies another folder's parameters or returns."""
    entries = []
    for c in folders:
        raw = read_limited(c / "submission.json", MAX_SUBMISSION_BYTES)
        if raw is None or len(raw) > MAX_SUBMISSION_BYTES or reports[str(c)]:
            continue  # invalid folders are reported already
        data = json.loads(raw)
        b = board or _board_or_none(data.get("board"))
        entries.append((c.name, data, b is not None and b.pin(c.name) is not None))
    by_name = {c.name: str(c) for c in folders}
    for folder, flags in trust.duplicate_flags(entries).items():
        for f in flags:
            reports[by_name[folder]].append(Problem("submission.json", f, "submit your own method's "
                                                    "parameters and evaluation returns, not a copy"))


def _board_or_none(name: Any) -> Board | None:
    try:
        return load_board(name) if isinstance(name, str) else None
    except ValueError:
        return None


def report_json(reports: dict[str, list[Problem]]) -> dict[str, Any]:
    """Machine-readable report: ``{"valid", "submissions": {folder: {"valid", "problems"}}}``."""
    return {"format": "swarm-bench-validation-v1",
            "valid": all(not p for p in reports.values()),
            "submissions": {k: {"valid": not v, "problems": [x.to_dict() for x in v]}
                            for k, v in reports.items()}}


def format_report(reports: dict[str, list[Problem]]) -> str:
    """Human-readable report: problems grouped per submission, then a summary line."""
    lines = []
    for folder, problems in reports.items():
        if not problems:
            lines.append(f"{folder}: valid")
            continue
        lines.append(f"{folder}: {len(problems)} problem(s)")
        for p in problems:
            lines.append(f"  - {p.where}: {p.problem}")
            lines.append(f"    fix: {p.fix}")
    bad = sum(1 for v in reports.values() if v)
    lines.append(f"{len(reports)} submission(s) checked, {bad} invalid")
    return "\n".join(lines)
