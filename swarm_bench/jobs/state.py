"""The state folder and output folder of a GPU job (docs/gpu-jobs.md).

A job runs as a series of runs of at most 9 minutes on fresh machines. Each run starts from
the repository plus one *state folder* (what the previous run left: at most
:data:`STATE_CAP` bytes) and writes into its *output folder* at most :data:`MAX_OUT_FILES`
files of at most :data:`MAX_OUT_FILE` bytes each: the next state (``state.tar.xz`` in
parts of at most :data:`PART_SIZE` bytes), the report, a summary JSON and the log. The state
is our own data, but it crossed machines, so
it is unpacked as data: regular files and folders only, relative paths inside the work
folder, sizes checked, nothing executed.
"""

from __future__ import annotations

import io
import os
import tarfile
import zlib
from collections.abc import Iterable
from pathlib import Path

#: The state a job run may leave for the next one (bytes, compressed).
STATE_CAP = 30 * 2**20
#: What may come back from one run's output folder.
MAX_OUT_FILES = 8
MAX_OUT_FILE = 16 * 2**20
STATE_NAME = "state.tar.xz"
#: The state travels as parts of at most this size (``state.tar.xz.part0``, ``.part1``),
#: since no file over :data:`MAX_OUT_FILE` comes back from the GPU machine.
PART_SIZE = 15 * 2**20
#: Unpacked bytes a state may hold (xz packs JSON logs ~10x; a bound, not a target).
UNPACKED_CAP = 20 * STATE_CAP


def state_parts(state_dir: str | os.PathLike | None) -> list[Path]:
    """The state archive's parts in ``state_dir`` (``state.tar.xz.part0``, ``.part1``, ...),
    in order; ``[]`` for a fresh start (no folder, an empty one, or no parts in it).

    ``ValueError`` when the parts are not numbered 0..K-1 without a gap (one did not come back).
    """
    if not state_dir:
        return []
    d = Path(state_dir)
    if not d.is_dir():
        return []
    parts = {}
    for p in d.iterdir():
        stem, dot, num = p.name.rpartition(".part")
        if (stem == STATE_NAME and dot and num.isdigit() and len(num) <= 3
                and p.is_file() and not p.is_symlink()):
            parts[int(num)] = p
    if parts and sorted(parts) != list(range(len(parts))):
        raise ValueError(f"{d}: state parts {sorted(parts)} have a gap (one did not come back); bring every "
                         f"{STATE_NAME}.partN of the last run, or start afresh with an empty state folder")
    return [parts[i] for i in range(len(parts))]


def unpack_state(parts: list[Path], dest: Path) -> int:
    """Unpack a state archive (its parts, in order) into ``dest``; returns the number of files.

    ``ValueError`` naming the fix for an archive that is not one of ours: over
    :data:`STATE_CAP` bytes, a member with an absolute path or ``..``, a link or device, or
    more than :data:`UNPACKED_CAP` bytes unpacked.
    """
    dest = Path(dest)
    dest.mkdir(parents=True, exist_ok=True)
    size = sum(p.stat().st_size for p in parts)
    archive = parts[0].parent / STATE_NAME
    if size > STATE_CAP:
        raise ValueError(f"{archive} is {size / 2**20:.1f} MB, over the "
                         f"{STATE_CAP // 2**20} MB a job state may be; start afresh with an empty "
                         "state folder")
    data = b"".join(p.read_bytes() for p in parts)
    n, total = 0, 0
    try:
        with tarfile.open(fileobj=io.BytesIO(data), mode="r:xz") as tar:
            members = []
            for m in tar:
                parts = Path(m.name).parts
                if m.name.startswith("/") or ".." in parts or not (m.isfile() or m.isdir()):
                    raise ValueError(f"{archive}: member {m.name[:80]!r} is not a plain relative file; "
                                     "this is not a job state: start afresh with an empty state folder")
                total += m.size
                if total > UNPACKED_CAP:
                    raise ValueError(f"{archive} unpacks to over {UNPACKED_CAP // 2**20} MB; start afresh")
                members.append(m)
            for m in members:
                target = dest / m.name
                if m.isdir():
                    target.mkdir(parents=True, exist_ok=True)
                    continue
                target.parent.mkdir(parents=True, exist_ok=True)
                src = tar.extractfile(m)
                assert src is not None
                with open(target, "wb") as f:
                    while chunk := src.read(1 << 20):
                        f.write(chunk)
                n += 1
    except (tarfile.TarError, EOFError, OSError) as exc:
        raise ValueError(f"{archive} is not a readable job state ({exc}); start afresh with an empty "
                         "state folder") from None
    return n


def _estimate(files: list[Path]) -> int:
    """An upper estimate of ``files``' xz-compressed size: zlib at level 1 (fast, and never
    smaller than xz's output on our JSON logs and compiled programs) plus tar's headers."""
    total = 0
    for f in files:
        with open(f, "rb") as fh:
            c = zlib.compressobj(1)
            while chunk := fh.read(1 << 20):
                total += len(c.compress(chunk))
            total += len(c.flush()) + 1024
    return total


def pack_state(root: Path, groups: Iterable[tuple[str, list[Path]]], out_dir: Path,
               cap: int = STATE_CAP) -> dict[str, list[str]]:
    """Pack files under ``root`` into ``out_dir/state.tar.xz.partN`` within ``cap`` bytes.

    ``groups``: ``(name, [files])`` in priority order; a group is kept whole or dropped
    whole (a run directory without its checkpoint is worth nothing), the first ones first,
    by :func:`_estimate`. Returns ``{"kept": [...], "dropped": [...], "parts": [names]}``.
    Each part is written to a temporary name and renamed, so none is half-written.
    """
    from swarm_bench.core.io import atomic_write_bytes

    root, out_dir = Path(root), Path(out_dir)
    kept, dropped, chosen, est = [], [], [], 0
    for name, files in groups:
        size = _estimate(files)
        if est + size > cap:
            dropped.append(name)
            continue
        est += size
        kept.append(name)
        chosen += files
    buf = io.BytesIO()
    # preset 2: a 30 MB state packs in seconds on the GPU host (preset 6 took ~40 s there)
    with tarfile.open(fileobj=buf, mode="w:xz", preset=2) as tar:
        for f in chosen:
            tar.add(f, arcname=str(f.relative_to(root)), recursive=False)
    data = buf.getvalue()
    if len(data) > cap:
        raise ValueError(f"job state would be {len(data) / 2**20:.1f} MB, over {cap // 2**20} MB")
    for old in out_dir.glob(STATE_NAME + ".part*"):
        old.unlink()
    names = []
    for i in range(0, max(len(data), 1), PART_SIZE):
        name = f"{STATE_NAME}.part{i // PART_SIZE}"
        atomic_write_bytes(out_dir / name, data[i:i + PART_SIZE])
        names.append(name)
    return {"kept": kept, "dropped": dropped, "parts": names}


def check_outputs(out_dir: Path) -> list[str]:
    """Problems with an output folder: more than :data:`MAX_OUT_FILES` files, or a file over
    :data:`MAX_OUT_FILE` bytes (what would not come back from the GPU machine)."""
    files = [p for p in Path(out_dir).rglob("*") if p.is_file()]
    probs = [f"{p.name}: {p.stat().st_size / 2**20:.1f} MB > {MAX_OUT_FILE // 2**20} MB"
             for p in files if p.stat().st_size > MAX_OUT_FILE]
    if len(files) > MAX_OUT_FILES:
        probs.append(f"{len(files)} files > {MAX_OUT_FILES}")
    return probs
