"""Resume and eval read a run directory through the bounded reader (issue 33, "Reads that
are not bounded"): ``config.json`` and every checkpoint are refused in one line when they
are a symbolic link, a FIFO or far larger than they can be, before they are opened, so a
run directory made by someone else can neither hang ``train --resume`` / ``eval`` nor make
them read another file or exhaust memory."""

from __future__ import annotations

import os
import random

import jax.numpy as jnp
import numpy as np
import pytest

from swarm_bench.baselines.checkpoint import load_latest, save_checkpoint
from swarm_bench.baselines.run_dir import CONFIG_LIMIT, read_run_config


def _fault(path, kind: str, target) -> None:
    if kind == "symlink":
        os.symlink(target, path)
    elif kind == "fifo":
        os.mkfifo(path)
    elif kind == "huge":
        with open(path, "wb") as f:  # sparse: no disk is used
            f.truncate(CONFIG_LIMIT * 4)
    else:
        raise AssertionError(kind)


@pytest.mark.parametrize("kind", ["symlink", "fifo", "huge"])
def test_config_json_faults_are_refused_without_opening(tmp_path, kind):
    real = tmp_path / "elsewhere.json"
    real.write_text('{"format": "swarm-bench-run-v1"}')
    run = tmp_path / "run"
    run.mkdir()
    _fault(run / "config.json", kind, real)
    with pytest.raises(ValueError) as exc:
        read_run_config(run)  # a FIFO would block here forever if it were opened
    msg = str(exc.value)
    assert "config.json" in msg and "\n" not in msg


def test_checkpoint_faults_fall_back_to_an_intact_one(tmp_path):
    rng = random.Random(0)
    state = {"w": jnp.arange(12.0).reshape(3, 4)}
    d = tmp_path / "checkpoints"
    for u in (1, 2):
        save_checkpoint(d, state, {"update": u})
    newest = d / "ckpt_00000002.msgpack"
    for kind in rng.sample(["symlink", "fifo", "huge"], 3):
        newest.unlink()
        if kind == "huge":
            with open(newest, "wb") as f:
                f.truncate(64 << 20)  # far beyond 12 floats' checkpoint
        elif kind == "symlink":
            os.symlink(d / "ckpt_00000001.msgpack", newest)
        else:
            os.mkfifo(newest)
        warned = []
        restored, meta, path = load_latest(d, state, fallback=True, warn=warned.append)
        assert path.name == "ckpt_00000001.msgpack" and meta["update"] == 1
        assert np.array_equal(np.asarray(restored["w"]), np.asarray(state["w"]))
        assert len(warned) == 1 and "ckpt_00000002" in warned[0]
        with pytest.raises(ValueError, match="ckpt_00000002"):
            load_latest(d, state, fallback=False)
