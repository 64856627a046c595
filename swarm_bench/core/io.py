"""File writing shared by every part of swarm-bench: atomic writes, JSON-lines logs, locks.

Atomic writes: a reader sees the old file or the new one, never half of one.

Every file swarm-bench writes (run configs, metrics, checkpoints, eval.json, benchmark
results) goes through these, so an interrupted process never leaves a truncated file.
"""

from __future__ import annotations

import json
import os
import tempfile
from typing import Any


def _umask() -> int:
    """The process's umask (read by setting and restoring it; there is no getter)."""
    mask = os.umask(0o022)
    os.umask(mask)
    return mask


def atomic_write_bytes(path: str | os.PathLike, data: bytes) -> None:
    """Write ``data`` to ``path`` via a temporary file in the same folder + ``os.replace``.

    The folder is created if needed; the temporary file is removed on failure. The file
    gets the permissions an ordinary ``open(path, "w")`` would give (``0o666`` less the
    umask): ``mkstemp`` alone makes it owner-only (0600), which hid run files from
    colleagues sharing a run directory.
    """
    path = os.fspath(path)
    folder = os.path.dirname(os.path.abspath(path))
    os.makedirs(folder, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=folder, prefix=".tmp-", suffix=os.path.basename(path))
    try:
        os.fchmod(fd, 0o666 & ~_umask())
        with os.fdopen(fd, "wb") as fh:
            fh.write(data)
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise


def atomic_write_text(path: str | os.PathLike, text: str) -> None:
    """UTF-8 text version of :func:`atomic_write_bytes`."""
    atomic_write_bytes(path, text.encode("utf-8"))


def atomic_write_json(path: str | os.PathLike, obj: Any, indent: int | None = 2) -> None:
    """Serialise ``obj`` as JSON (non-finite floats rejected) and write it atomically."""
    atomic_write_text(path, json.dumps(obj, indent=indent, allow_nan=False) + "\n")


# --- JSON-lines logs ------------------------------------------------------------------------

def append_jsonl(path: str | os.PathLike, rows: list[Any]) -> None:
    """Append ``rows`` to ``path`` as JSON lines (non-finite floats rejected), fsynced.

    Appending keeps a log's cost per write proportional to what is written (rewriting a
    whole log every chunk cost O(chunks^2)). A kill can cut only the last line short;
    :func:`read_jsonl` drops such a line and reports any other damage.
    """
    text = "".join(json.dumps(r, allow_nan=False) + "\n" for r in rows)
    with open(path, "a", encoding="utf-8") as fh:
        fh.write(text)
        fh.flush()
        os.fsync(fh.fileno())


def read_jsonl(path: str | os.PathLike, what: str = "log") -> list[Any]:
    """The rows of the JSON-lines file ``path`` ([] when it does not exist).

    Blank lines are skipped and a last line cut short by a kill (not valid JSON, no final
    newline) is dropped; any other line that is not valid JSON is a ``ValueError`` naming
    the file, the line number and the fix (``what`` says what the file is, for the message).
    """
    path = os.fspath(path)
    if not os.path.isfile(path):
        return []
    with open(path, encoding="utf-8", errors="replace") as fh:
        text = fh.read()
    lines = text.split("\n")
    rows = []
    for i, line in enumerate(lines, 1):
        if not line.strip():
            continue
        try:
            rows.append(json.loads(line))
        except ValueError:
            if i == len(lines) and not text.endswith("\n"):  # the last line, cut short by a kill
                break
            raise ValueError(f"{path} line {i} is not valid JSON ({line[:60]!r}); the {what} was edited or "
                             "damaged: restore it from a copy, or start again in a new directory") from None
    return rows


# --- locks ------------------------------------------------------------------------------------

def try_lock(path: str | os.PathLike) -> int | None:
    """Take an exclusive, non-blocking ``flock`` on ``path`` (created if needed).

    Returns the open file descriptor that holds the lock (release it with :func:`unlock`),
    or None when another process holds it. A ``flock`` dies with its process, so a killed
    holder never leaves a stale lock.
    """
    import fcntl

    fd = os.open(path, os.O_RDWR | os.O_CREAT, 0o666)
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except BlockingIOError:
        os.close(fd)
        return None
    return fd


def unlock(fd: int | None) -> None:
    """Release a lock taken by :func:`try_lock` (None is a no-op)."""
    if fd is not None:
        import fcntl

        fcntl.flock(fd, fcntl.LOCK_UN)
        os.close(fd)
