"""The files of a submission folder: what may be there, how big, and reading them safely.

A folder ``<yyyymmdd>_<slug>/`` holds ``submission.json``, optionally ``verification.json``
and ``params/<task_id>/seed_<k>.safetensors``. :func:`scan_folder` walks it once without
following links and lists every symlink, special file, stray file or folder as a problem;
every file is then read through the bounded reader
(:func:`swarm_bench.core.bounded.read_bounded`: regular files only, no symlinks, checked by
``lstat`` before opening, size-capped), so a FIFO never blocks and nothing is read past
its limit. The size limits are module attributes (tests lower them):
:data:`MAX_SUBMISSION_BYTES`, :data:`MAX_VERIFICATION_BYTES`, :data:`MAX_PARAMS_BYTES`,
:data:`MAX_DIR_BYTES`.
"""

from __future__ import annotations

import dataclasses
import datetime
import hashlib
import os
import re
import stat
from pathlib import Path
from typing import Any

from swarm_bench.core.bounded import UnsafeFile, read_bounded
from swarm_bench.leaderboard import schema as schema_mod
from swarm_bench.leaderboard.board import SUBMISSION_DIR_RE
from swarm_bench.leaderboard.jsonparse import parse_json_strict
from swarm_bench.leaderboard.problems import Problems
from swarm_bench.leaderboard.problems import child as _child

MIB = 1 << 20
#: Size limits (bytes). Module attributes so tests can lower them.
MAX_SUBMISSION_BYTES = 8 * MIB
MAX_VERIFICATION_BYTES = 8 * MIB
MAX_PARAMS_BYTES = 16 * MIB
MAX_DIR_BYTES = 128 * MIB

TOP_FILES = ("submission.json", "verification.json")
_PARAMS_FILE_RE = re.compile(schema_mod.PARAMS_FILE_PATTERN)
_TASK_DIR_RE = re.compile(schema_mod.TASK_ID_PATTERN)


def _refused_link(probs: Problems, rel: str, st: os.stat_result, fix: str) -> bool:
    """Report ``rel`` when its ``lstat`` is a symbolic link (folders and files alike); True if so."""
    if not stat.S_ISLNK(st.st_mode):
        return False
    probs.add(rel, "is a symbolic link (it may point outside the submission folder)", fix)
    return True


def limit_of(rel: str) -> int:
    """The size limit (bytes) of the file ``rel`` of a submission folder (read at call time)."""
    if rel == "submission.json":
        return MAX_SUBMISSION_BYTES
    if rel == "verification.json":
        return MAX_VERIFICATION_BYTES
    return MAX_PARAMS_BYTES


def read_file(root: Path, rel: str) -> bytes:
    """The bytes of ``root/rel`` through the bounded reader with ``rel``'s limit (:class:`UnsafeFile`)."""
    return read_bounded(root / rel, limit_of(rel))


def read_file_or_none(root: Path, rel: str) -> bytes | None:
    """:func:`read_file`, None when it refuses (callers that report the file elsewhere)."""
    try:
        return read_file(root, rel)
    except UnsafeFile:
        return None


@dataclasses.dataclass
class Scan:
    """What :func:`scan_folder` found: regular files by size, the well-named params files, bytes."""

    files: dict[str, int]          # regular files: relative path -> size
    params: set[str]               # well-named params files among them
    total: int
    #: params file -> digest of its decoded tensors (name, dtype, shape, bytes; metadata ignored),
    #: filled by :func:`check_params_file`: what near-duplicates are found by.
    tensor_digests: dict[str, str] = dataclasses.field(default_factory=dict)


def scan_folder(root: Path, probs: Problems) -> Scan:
    """Walk ``root`` once (no links followed), adding a problem for everything not allowed there."""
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
            if _refused_link(probs, rel, st, "replace the link by a real folder holding the files"):
                continue
            if rel == "params" or (rel_dir == "params/" and _TASK_DIR_RE.match(name)):
                keep.append(name)
            else:
                probs.add(rel + "/", "folder not allowed in a submission",
                          "remove it: a submission holds only submission.json, verification.json and "
                          "params/<task_id>/seed_<k>.safetensors")
        dirnames[:] = keep  # do not descend into rejected folders (one problem each is enough)
        for name in sorted(filenames):
            rel = rel_dir + name
            st = os.lstat(os.path.join(dirpath, name))
            if _refused_link(probs, rel, st, "replace the link by a copy of the file"):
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
    return Scan(files, params, total)


def check_dir_name(root: Path, probs: Problems) -> str | None:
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


def read_json_file(root: Path, name: str, scan: Scan, probs: Problems, required: bool) -> Any:
    """The parsed JSON of ``root/name`` (None, with problems added, when absent, unsafe or invalid)."""
    limit = limit_of(name)
    if name not in scan.files:
        if required and not os.path.lexists(root / name):
            probs.add(name, "is missing", f"write {name} (see docs/submission.schema.json)")
        return None
    if scan.files[name] > limit:
        probs.add(name, f"is {scan.files[name]} bytes, more than the limit {limit}",
                  "shrink it (fewer evaluation episodes are not allowed: drop free-text or hyperparameter "
                  "bulk)")
        return None
    try:
        data = read_bounded(root / name, limit)
    except UnsafeFile as exc:
        probs.add(name, f"cannot be read safely ({exc.kind}: {exc})", "replace it by a regular file within "
                  "the size limit")
        return None
    ok, obj = parse_json_strict(data, name, probs)
    return obj if ok else None


def check_params_file(root: Path, rel: str, claimed_sha: Any, task: str, seed: int, algo: Any,
                       scan: Scan, probs: Problems) -> None:
    from swarm_bench.leaderboard.params_io import FORMAT, read_params_bytes, tensors_digest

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
    try:
        data = read_bounded(root / rel, MAX_PARAMS_BYTES)
    except UnsafeFile as exc:
        probs.add(rel, f"cannot be read safely ({exc.kind}: {exc})", "replace it by a regular file within "
                  "the size limit")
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
    scan.tensor_digests[rel] = tensors_digest(tensors)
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


def check_params_ref(root: Path, ref: Any, where: str, task: str, seed: int, algo: Any, scan: Scan,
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
    check_params_file(root, rel, ref.get("sha256"), task, seed, algo, scan, probs)

