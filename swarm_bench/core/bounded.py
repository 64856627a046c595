"""The bounded reader: every file that comes from outside is opened here, and only here.

Outside files are the ones someone else may have made: a leaderboard submission's
``submission.json``, ``verification.json`` and parameter files, and a run directory's
``config.json``, logs and checkpoints when ``train --resume`` or ``eval`` reads them back.
Opening such a file naively can hang (a FIFO blocks ``open`` until a writer comes), read
somewhere else (a symlink to ``/dev/zero`` or to another user's file), or exhaust memory
(``read_bytes()`` of a 1.5 GB sparse file took 3.2 GB).

:func:`read_bounded` is the one way in. In this order, before any byte is used:

1. ``os.lstat`` the path (never following a link): a symbolic link is refused, and so is
   anything that is not a regular file (FIFO, socket, device, folder): the check is made
   on the name, so a FIFO is never opened and nothing can block;
2. the size from that ``lstat`` must be at most ``limit`` bytes;
3. the file is opened with ``O_NOFOLLOW | O_NONBLOCK`` (a name swapped for a link or a
   FIFO after step 1 fails to open or cannot block), and ``fstat`` of the open descriptor
   must show the same regular file (device and inode) as step 1;
4. at most ``limit + 1`` bytes are read: a file that grew past the limit meanwhile is
   refused rather than cut short.

Every refusal is a :class:`UnsafeFile` (a ``ValueError``) with a one-line message naming
the file, what is wrong and the fix, and a ``kind`` (:data:`KINDS`) for callers that word
their own report (``leaderboard validate`` lists it as a problem of the folder).

API for other readers (baselines' resume and eval may adopt it)::

    from swarm_bench.core.bounded import read_bounded, read_text_bounded, UnsafeFile

    data = read_bounded(path, limit=8 << 20)            # bytes, or UnsafeFile
    text = read_text_bounded(path, limit=8 << 20)       # UTF-8 text, or UnsafeFile
    size = check_regular(path, limit)                   # lstat only (never opens): the size

Time is linear in the bytes read; memory is at most ``limit + 1`` bytes.
"""

from __future__ import annotations

import os
import stat
from pathlib import Path

#: What :class:`UnsafeFile.kind` can say.
KINDS = ("missing", "symlink", "not-regular", "too-large", "unreadable", "changed")


class UnsafeFile(ValueError):
    """A file :func:`read_bounded` refuses; ``kind`` is one of :data:`KINDS`, ``path`` the file."""

    def __init__(self, path: str | os.PathLike, kind: str, message: str) -> None:
        super().__init__(message)
        self.path = os.fspath(path)
        self.kind = kind


def _what(st_mode: int) -> str:
    for test, name in ((stat.S_ISDIR, "a folder"), (stat.S_ISFIFO, "a FIFO (named pipe)"),
                       (stat.S_ISSOCK, "a socket"), (stat.S_ISCHR, "a character device"),
                       (stat.S_ISBLK, "a block device")):
        if test(st_mode):
            return name
    return "not a regular file"


def check_regular(path: str | os.PathLike, limit: int | None = None) -> int:
    """Size in bytes of ``path`` when it is a regular file, not a symlink (and at most ``limit``).

    Uses ``os.lstat`` only: nothing is opened, so a FIFO cannot block. :class:`UnsafeFile`
    otherwise (``kind`` "missing", "symlink", "not-regular" or "too-large").
    """
    p = os.fspath(path)
    try:
        st = os.lstat(p)
    except FileNotFoundError:
        raise UnsafeFile(p, "missing", f"{p} does not exist") from None
    except OSError as exc:
        raise UnsafeFile(p, "unreadable", f"{p} cannot be examined ({exc.strerror or exc})") from None
    if stat.S_ISLNK(st.st_mode):
        raise UnsafeFile(p, "symlink", f"{p} is a symbolic link (it may point anywhere); replace it by the "
                         "file itself")
    if not stat.S_ISREG(st.st_mode):
        raise UnsafeFile(p, "not-regular", f"{p} is {_what(st.st_mode)}, not a regular file; replace it by "
                         "a regular file")
    if limit is not None and st.st_size > limit:
        raise UnsafeFile(p, "too-large", f"{p} is {st.st_size} bytes, more than the limit {limit}; shrink it")
    return st.st_size


def read_bounded(path: str | os.PathLike, limit: int) -> bytes:
    """The bytes of regular file ``path`` (at most ``limit``), checked as the module doc says.

    :class:`UnsafeFile` for a missing file, a symlink, a non-regular file, a file larger
    than ``limit`` (before or while reading), or one replaced between the check and the read.
    """
    p = os.fspath(path)
    check_regular(p, limit)
    before = os.lstat(p)
    flags = os.O_RDONLY | getattr(os, "O_NOFOLLOW", 0) | getattr(os, "O_NONBLOCK", 0)
    try:
        fd = os.open(p, flags)
    except OSError as exc:
        raise UnsafeFile(p, "unreadable", f"{p} cannot be opened ({exc.strerror or exc}); check it is a "
                         "readable regular file") from None
    with os.fdopen(fd, "rb") as fh:
        st = os.fstat(fh.fileno())
        if not stat.S_ISREG(st.st_mode) or (st.st_dev, st.st_ino) != (before.st_dev, before.st_ino):
            raise UnsafeFile(p, "changed", f"{p} was replaced while being opened; try again on a folder "
                             "nobody is changing")
        try:
            data = fh.read(limit + 1)
        except OSError as exc:
            raise UnsafeFile(p, "unreadable", f"{p} cannot be read ({exc.strerror or exc})") from None
    if len(data) > limit:
        raise UnsafeFile(p, "too-large", f"{p} grew past the limit {limit} bytes while being read; shrink it")
    return data


def read_text_bounded(path: str | os.PathLike, limit: int) -> str:
    """:func:`read_bounded` decoded as UTF-8; :class:`UnsafeFile` (kind "unreadable") if not UTF-8."""
    data = read_bounded(path, limit)
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise UnsafeFile(path, "unreadable", f"{os.fspath(path)} is not UTF-8 text ({exc.reason} at byte "
                         f"{exc.start}); save it as UTF-8") from None


def is_regular(path: str | os.PathLike) -> bool:
    """True when ``path`` is a regular file and not a symlink (``lstat`` only: never blocks)."""
    try:
        return stat.S_ISREG(os.lstat(Path(path)).st_mode)
    except OSError:
        return False
