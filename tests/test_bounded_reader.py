"""The bounded reader (issue 33, "Reads that are not bounded"), and the reports' caps.

A seeded generator lays out files of the class where a submission's files may be: regular
files under and over the limit, symlinks (to a file, to ``/dev/zero``, dangling), FIFOs,
folders, sockets and sparse files far larger than memory. ``read_bounded`` must return the
bytes of exactly the regular files within the limit and refuse every other one with its
kind, without ever blocking (an alarm fails the test instead of hanging it). Then the same
layouts through ``validate`` of a folder of submissions, ``verify`` and ``build``; and a
folder of 2,000 stray files gives a capped report ending in "... and N more".
"""

from __future__ import annotations

import contextlib
import json
import os
import random
import signal
import socket
import time

import leaderboard_fixtures as F
import pytest
from test_leaderboard_validate import make_submission, write_board

from swarm_bench.core.bounded import UnsafeFile, read_bounded
from swarm_bench.leaderboard import board as board_mod
from swarm_bench.leaderboard import build, problems
from swarm_bench.leaderboard.validate import validate_path, validate_submission

SEED = 33
LIMIT = 4096


class Blocked(BaseException):
    """Raised by the alarm: a BaseException, so no ``except OSError`` of the code under test eats it."""


@contextlib.contextmanager
def deadline(seconds: int = 60):
    """Fail (instead of hanging the suite) when the block blocks for ``seconds`` (generous: the
    first call imports JAX to hash the installed tasks, slow on the loaded CI machine)."""
    def boom(signum, frame):
        raise Blocked(f"blocked for {seconds} s")

    old = signal.signal(signal.SIGALRM, boom)
    signal.alarm(seconds)
    try:
        yield
    finally:
        signal.alarm(0)
        signal.signal(signal.SIGALRM, old)


def make_hostile(path, kind: str, rng: random.Random) -> bytes | None:
    """Create ``path`` as a file of ``kind``; returns its bytes when a reader must accept it."""
    if kind == "small":
        data = rng.randbytes(rng.randrange(0, LIMIT + 1))
        path.write_bytes(data)
        return data
    if kind == "large":
        path.write_bytes(rng.randbytes(LIMIT + 1 + rng.randrange(1000)))
    elif kind == "sparse":  # 1.5 GB that a read_bytes() would have loaded whole
        with open(path, "wb") as fh:
            fh.truncate(1_500_000_000)
    elif kind == "link":
        target = path.with_name(path.name + ".target")
        target.write_bytes(b"{}")
        path.symlink_to(target)
    elif kind == "devzero":
        path.symlink_to("/dev/zero")
    elif kind == "dangling":
        path.symlink_to(path.with_name("nowhere"))
    elif kind == "fifo":
        os.mkfifo(path)
    elif kind == "folder":
        path.mkdir()
    elif kind == "socket":
        s = socket.socket(socket.AF_UNIX)
        s.bind(str(path))
        s.close()
    return None


KINDS = ("small", "large", "sparse", "link", "devzero", "dangling", "fifo", "folder", "socket", "missing")
EXPECTED = {"large": "too-large", "sparse": "too-large", "link": "symlink", "devzero": "symlink",
            "dangling": "symlink", "fifo": "not-regular", "folder": "not-regular", "socket": "not-regular",
            "missing": "missing"}


def test_reader_accepts_exactly_regular_files_within_the_limit(tmp_path):
    rng = random.Random(SEED)
    for i in range(60):
        kind = KINDS[i % len(KINDS)] if i < len(KINDS) else rng.choice(KINDS)
        path = tmp_path / f"f{i}"
        want = make_hostile(path, kind, rng)
        t = time.perf_counter()
        with deadline():
            try:
                got = read_bounded(path, LIMIT)
            except UnsafeFile as exc:
                assert want is None, f"{kind} refused: {exc}"
                assert exc.kind == EXPECTED[kind], (kind, exc.kind, str(exc))
                assert "\n" not in str(exc) and str(path) in str(exc)
                continue
        assert time.perf_counter() - t < 2
        assert want is not None and got == want, kind


def _subs_with(tmp_path, kind: str):
    """A folder of two valid submissions and a third whose submission.json is of ``kind``."""
    board = write_board(tmp_path)
    make_submission(tmp_path, with_params=False, name="20261214_my-method")
    make_submission(tmp_path, with_params=False, name="20261215_my-method")
    bad = tmp_path / "subs" / "20261216_bad"
    bad.mkdir()
    make_hostile(bad / "submission.json", kind, random.Random(SEED))
    return board, tmp_path / "subs", bad


@pytest.mark.parametrize("kind", ["fifo", "devzero", "sparse", "socket"])
def test_validate_of_a_folder_never_blocks_on_a_special_submission_file(tmp_path, kind):
    board, subs, bad = _subs_with(tmp_path, kind)
    with deadline():
        reports = validate_path(subs, board)
    assert reports[str(bad)], "the hostile folder must have a problem"
    assert any("submission.json" in p.where for p in reports[str(bad)])
    # The two others copy each other's returns (same fixture): flagged, but checked.
    assert all(p.problem.startswith("duplicate") for f, ps in reports.items() if f != str(bad) for p in ps)


@pytest.mark.parametrize("kind", ["fifo", "devzero", "sparse", "link"])
def test_verify_and_build_refuse_special_files_in_one_line(tmp_path, kind):
    from swarm_bench.leaderboard.verify import verify_submission

    folder, _ = make_submission(tmp_path, with_params=False)
    (folder / "submission.json").unlink()
    make_hostile(folder / "submission.json", kind, random.Random(SEED))
    with deadline(), pytest.raises(ValueError) as exc:
        verify_submission(folder, write_board(tmp_path))
    assert "\n" not in str(exc.value) and "submission.json" in str(exc.value)

    board_path, subs, _ = F.standard_site(tmp_path / "site")
    d = subs / "20260105_special"
    d.mkdir()
    make_hostile(d / "submission.json", kind, random.Random(SEED))
    with deadline(), pytest.raises(ValueError, match="20260105_special") as exc:
        build.load_submissions(subs, board_mod.load_board(board_path))
    assert len(str(exc.value).splitlines()) == 2  # the count line, then this folder's one line


def test_twenty_thousand_stray_files_give_a_capped_report(tmp_path):
    """The folder scan's problems are capped like the schema's: at most MAX_PROBLEMS rows, then
    one "... and N more" row counting exactly the rest (2,000 files stand for 20,000 here)."""
    board = write_board(tmp_path)
    folder, _ = make_submission(tmp_path, with_params=False)
    stray = folder / "params" / "catmouse-grid-v0"
    stray.mkdir(parents=True)
    n = 2000
    for i in range(n):
        (stray / f"junk_{i}.bin").touch()
    probs = validate_submission(folder, board)
    assert len(probs) == problems.MAX_PROBLEMS + 1
    assert probs[-1].problem == f"... and {n - problems.MAX_PROBLEMS} more problems (not listed)"
    report = json.dumps([p.to_dict() for p in probs])
    assert len(report) < 200_000


def test_builds_refusal_is_capped_too(tmp_path):
    board_path, subs, _ = F.standard_site(tmp_path)
    n = build.MAX_LISTED_FOLDERS + 7
    for i in range(n):
        (subs / f"bad_{i:03d}").mkdir()  # not <yyyymmdd>_<slug>
    with pytest.raises(ValueError) as exc:
        build.load_submissions(subs, board_mod.load_board(board_path))
    lines = str(exc.value).splitlines()
    assert lines[0].startswith(f"{n} submission folder(s) cannot be built")
    assert len(lines) == 1 + build.MAX_LISTED_FOLDERS + 1 and lines[-1].strip() == "... and 7 more"
