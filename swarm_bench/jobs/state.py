"""The state folder and output folder of a GPU job (docs/gpu-jobs.md).

A job runs as a series of runs of at most 9 minutes on fresh machines. Each run starts from
the repository plus one *state folder* (what the previous run left: at most
:data:`STATE_CAP` bytes) and writes into its *output folder* at most :data:`MAX_OUT_FILES`
files of at most :data:`MAX_OUT_FILE` bytes each: the next state (``state.tar.xz``), the
report, a summary JSON and the log. The state is our own data, but it crossed machines, so
it is unpacked as data: regular files and folders only, relative paths inside the work
folder, sizes checked, nothing executed.
"""

from __future__ import annotations

import io
import os
import tarfile
from collections.abc import Iterable
from pathlib import Path

#: The state a job run may leave for the next one (bytes, compressed).
STATE_CAP = 30 * 2**20
#: What may come back from one run's output folder.
MAX_OUT_FILES = 8
MAX_OUT_FILE = 16 * 2**20
STATE_NAME = "state.tar.xz"
#: Unpacked bytes a state may hold (xz packs JSON logs ~10x; a bound, not a target).
UNPACKED_CAP = 20 * STATE_CAP


def find_state(state_dir: str | os.PathLike | None) -> Path | None:
    """The state archive of ``state_dir`` (``STATE_DIR/state.tar.xz``), or None for a fresh
    start (no folder, an empty one, or no archive in it)."""
    if state_dir is None:
        return None
    p = Path(state_dir) / STATE_NAME
    return p if p.is_file() and not p.is_symlink() else None


def unpack_state(archive: Path, dest: Path) -> int:
    """Unpack a state archive into ``dest``; returns the number of files.

    ``ValueError`` naming the fix for an archive that is not one of ours: a member with an
    absolute path or ``..``, a link or device, or more than :data:`UNPACKED_CAP` bytes in all.
    """
    dest = Path(dest)
    dest.mkdir(parents=True, exist_ok=True)
    if archive.stat().st_size > STATE_CAP:
        raise ValueError(f"{archive} is {archive.stat().st_size / 2**20:.1f} MB, over the "
                         f"{STATE_CAP // 2**20} MB a job state may be; start afresh with an empty state folder")
    n, total = 0, 0
    try:
        with tarfile.open(archive, "r:xz") as tar:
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
        if isinstance(exc, FileNotFoundError) and not archive.exists():
            raise
        raise ValueError(f"{archive} is not a readable job state ({exc}); start afresh with an empty "
                         "state folder") from None
    return n


def pack_state(root: Path, groups: Iterable[tuple[str, list[Path]]], out: Path,
               cap: int = STATE_CAP) -> dict[str, list[str]]:
    """Pack files under ``root`` into ``out`` (xz), group by group, within ``cap`` bytes.

    ``groups``: ``(name, [files])`` in priority order; a group is kept whole or dropped
    whole (a run directory without its checkpoint is worth nothing), the first ones first.
    Returns ``{"kept": [group names], "dropped": [group names]}``. The archive is written
    to a temporary name and renamed, so ``out`` is never half-written.
    """
    root, out = Path(root), Path(out)
    kept, dropped, est = [], [], 0
    buf = io.BytesIO()
    with tarfile.open(fileobj=buf, mode="w:xz", preset=6) as tar:
        for name, files in groups:
            probe = io.BytesIO()
            with tarfile.open(fileobj=probe, mode="w:xz", preset=6) as t2:
                for f in files:
                    t2.add(f, arcname=str(f.relative_to(root)), recursive=False)
            # Each group packed alone is at least as large as its share of one stream (the
            # stream's dictionary spans groups), so the sum bounds the archive from above.
            if est + probe.tell() > cap:
                dropped.append(name)
                continue
            est += probe.tell()
            for f in files:
                tar.add(f, arcname=str(f.relative_to(root)), recursive=False)
            kept.append(name)
    data = buf.getvalue()
    if len(data) > cap:
        raise ValueError(f"job state would be {len(data) / 2**20:.1f} MB, over {cap // 2**20} MB")
    from swarm_bench.core.io import atomic_write_bytes

    atomic_write_bytes(out, data)
    return {"kept": kept, "dropped": dropped}


def check_outputs(out_dir: Path) -> list[str]:
    """Problems with an output folder: more than :data:`MAX_OUT_FILES` files, or a file over
    :data:`MAX_OUT_FILE` bytes (what would not come back from the GPU machine)."""
    files = [p for p in Path(out_dir).rglob("*") if p.is_file()]
    probs = [f"{p.name}: {p.stat().st_size / 2**20:.1f} MB > {MAX_OUT_FILE // 2**20} MB"
             for p in files if p.stat().st_size > MAX_OUT_FILE]
    if len(files) > MAX_OUT_FILES:
        probs.append(f"{len(files)} files > {MAX_OUT_FILES}")
    return probs
