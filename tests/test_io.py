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
