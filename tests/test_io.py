"""Atomic writes: a failed write leaves the previous file untouched and no debris."""

import json
import os
import stat

import pytest

from swarm_bench.core.io import atomic_write_bytes, atomic_write_json, atomic_write_text


def test_write_creates_folders_and_replaces(tmp_path):
    path = tmp_path / "a" / "b" / "x.json"
    atomic_write_json(path, {"v": 1})
    atomic_write_json(path, {"v": 2})
    assert json.loads(path.read_text()) == {"v": 2}
    atomic_write_bytes(tmp_path / "y.bin", b"\x00\x01")
    assert (tmp_path / "y.bin").read_bytes() == b"\x00\x01"


def test_failed_write_keeps_old_content_and_leaves_no_temp_file(tmp_path, monkeypatch):
    path = tmp_path / "eval.json"
    atomic_write_text(path, "old\n")
    with pytest.raises(ValueError):
        atomic_write_json(path, {"bad": float("nan")})  # NaN is not valid JSON
    assert path.read_text() == "old\n"

    def exploding_write(*_):
        raise OSError("disk full")

    real = os.fdopen

    def fake_fdopen(fd, mode):
        fh = real(fd, mode)
        fh.write = exploding_write
        return fh

    monkeypatch.setattr(os, "fdopen", fake_fdopen)
    with pytest.raises(OSError, match="disk full"):
        atomic_write_bytes(path, b"new")
    monkeypatch.undo()
    assert path.read_text() == "old\n"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["eval.json"]


@pytest.mark.parametrize("mask", [0o022, 0o077, 0o002])
def test_written_files_honour_the_umask(tmp_path, mask):
    old = os.umask(mask)
    try:
        atomic_write_text(tmp_path / "f.json", "{}")
    finally:
        os.umask(old)
    assert stat.S_IMODE((tmp_path / "f.json").stat().st_mode) == 0o666 & ~mask


def test_jsonl_append_read_and_damage(tmp_path):
    from swarm_bench.core.io import append_jsonl, read_jsonl

    path = tmp_path / "log.jsonl"
    assert read_jsonl(path) == []
    append_jsonl(path, [{"a": 1}, {"a": 2}])
    append_jsonl(path, [{"a": 3}])
    assert read_jsonl(path) == [{"a": 1}, {"a": 2}, {"a": 3}]
    with pytest.raises(ValueError):
        append_jsonl(path, [{"a": float("nan")}])  # NaN is not JSON: nothing is written
    assert read_jsonl(path) == [{"a": 1}, {"a": 2}, {"a": 3}]
    with open(path, "a") as fh:
        fh.write('{"a": 4')  # a last line cut short by a kill: dropped
    assert read_jsonl(path) == [{"a": 1}, {"a": 2}, {"a": 3}]
    path.write_text('{"a": 1}\n{"a": \n{"a": 3}\n')  # damage inside the file: an error naming the line
    with pytest.raises(ValueError, match=r"log.jsonl line 2 is not valid JSON"):
        read_jsonl(path, what="run log")


def test_try_lock_is_exclusive_and_non_blocking(tmp_path):
    import subprocess
    import sys

    from swarm_bench.core.io import try_lock, unlock

    path = tmp_path / "x.lock"
    fd = try_lock(path)
    assert fd is not None
    probe = ("import sys; from swarm_bench.core.io import try_lock; "
             "sys.exit(0 if try_lock(sys.argv[1]) is None else 1)")
    assert subprocess.run([sys.executable, "-c", probe, str(path)], timeout=60).returncode == 0  # held
    unlock(fd)
    assert subprocess.run([sys.executable, "-c", probe, str(path)], timeout=60).returncode == 1  # free
    unlock(None)


def test_experiments_runner_and_workers_import_without_a_cycle():
    """runner must not import workers (workers imports runner): each imports alone, in a fresh process."""
    import subprocess
    import sys

    for mod in ("swarm_bench.experiments.runner", "swarm_bench.experiments.workers"):
        code = (f"import sys; import {mod}; "
                "sys.exit(1 if 'swarm_bench.experiments.workers' in sys.modules and "
                f"'{mod}' == 'swarm_bench.experiments.runner' else 0)")
        assert subprocess.run([sys.executable, "-c", code], timeout=120).returncode == 0, mod
