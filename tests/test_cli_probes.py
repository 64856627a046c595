"""The hostile-but-fair probes of issue 14 that need no training: one clear line each.

Every CLI failure a user can cause prints ``swarm-bench CMD: error: ...`` on one line
(no traceback) naming the problem and the fix; invalid task parameters and action ids
are rejected before they reach MuJoCo or move a cat.
"""

from __future__ import annotations

import errno
import json
import os

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import swarm_bench
from swarm_bench import cli
from swarm_bench.benchmarks import throughput


def _one_line_error(capsys, command: str) -> str:
    err = capsys.readouterr().err
    assert err.startswith(f"swarm-bench {command}: error: ") and err.count("\n") == 1, err
    assert "Traceback" not in err
    return err


def test_eval_seed_out_of_range(tmp_path, capsys):
    for seed in ("-1", str(2**31)):
        assert cli.main(["eval", "catmouse-grid-v0", "--policy", "random", "--episodes", "2",
                         "--eval-seed", seed, "--out", str(tmp_path)]) == 2
        assert "--eval-seed must be an integer in [0, 2147483647]" in _one_line_error(capsys, "eval")
    assert cli.main(["eval", str(tmp_path), "--eval-seed", "-1"]) == 2  # checked before the run dir
    assert "--eval-seed" in _one_line_error(capsys, "eval")


def test_scripted_eval_never_replaces_a_training_runs_eval_json(tmp_path, capsys):
    (tmp_path / "config.json").write_text("{}")
    (tmp_path / "eval.json").write_text('{"from": "training"}')
    assert cli.main(["eval", "catmouse-grid-v0", "--policy", "random", "--episodes", "2",
                     "--out", str(tmp_path)]) == 2
    assert "is a training run directory" in _one_line_error(capsys, "eval")
    assert json.loads((tmp_path / "eval.json").read_text()) == {"from": "training"}


def test_full_disk_is_one_line(tmp_path, capsys, monkeypatch):
    def no_space(fd):
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))

    monkeypatch.setattr(os, "fsync", no_space)  # what a full disk does to every atomic write
    assert cli.main(["eval", "catmouse-grid-v0", "max_steps=5", "--policy", "random", "--episodes", "2",
                     "--seeds", "1", "--n-boot", "10", "--out", str(tmp_path / "out")]) == 2
    err = _one_line_error(capsys, "eval")
    assert "No space left on device" in err and "free disk space" in err
    assert not list((tmp_path / "out").glob(".tmp-*"))  # the temporary file was removed


def test_unwritable_out_is_one_line(capsys):
    # /sys refuses new entries even to root (EPERM; EACCES for other users): a real refusal.
    target = "/sys/swarm-bench-probe"
    assert cli.main(["train", "catmouse-grid", "--steps", "64", "--out", target]) == 2
    err = _one_line_error(capsys, "train")
    assert target in err and ("not permitted" in err or "denied" in err) and "choose a directory" in err


def test_bench_out_of_memory_names_the_largest_batch_that_fit(capsys, monkeypatch):
    real = throughput._measure

    def measure(task_id, overrides, batch, *args):
        if batch > 1000:  # the device of this test holds at most 1000 envs
            raise jax.errors.JaxRuntimeError(f"RESOURCE_EXHAUSTED: Out of memory allocating {batch} envs")
        return real(task_id, overrides, batch, *args)

    monkeypatch.setattr(throughput, "_measure", measure)
    argv = ["bench", "catmouse-grid", "max_steps=5", "--steps", "2", "--repeats", "1"]
    assert cli.main([*argv, "--batch", "200000000"]) == 2
    err = _one_line_error(capsys, "bench")
    # Halving from 2e8: 1e8, 5e7, ... 762 is the first that fits.
    assert "--batch 200000000: out of device memory (RESOURCE_EXHAUSTED)" in err
    assert "the largest batch that fit was 762: use --batch 762" in err
    assert cli.main([*argv, "--batch", "8,5000"]) == 2  # a measured batch is the answer, no probing
    assert "the largest batch that fit was 8" in _one_line_error(capsys, "bench")


def test_other_runtime_errors_are_not_disguised(monkeypatch):
    def boom(*args):
        raise RuntimeError("something else broke")

    monkeypatch.setattr(throughput, "_measure", boom)
    with pytest.raises(RuntimeError, match="something else"):
        cli.main(["bench", "catmouse-grid", "--batch", "4", "--steps", "1", "--repeats", "1"])


@pytest.mark.parametrize("key", ["cat_radius", "mouse_radius"])
def test_zero_sphere_radius_is_a_config_error(key):
    with pytest.raises(ValueError, match=f"{key}=0.0 must be > 0"):
        swarm_bench.make("catmouse-continuous-v0", **{key: 0.0})


def test_catmouse_grid_out_of_range_actions_are_invalid_not_clipped():
    env = swarm_bench.make("catmouse-grid-v0", n_cats=2, grid_size=8)
    state, _ = env.reset(jax.random.key(1))
    state = state.replace(cat_pos=jnp.array([[3, 3], [4, 2]], jnp.int32))  # away from every edge
    with pytest.raises(ValueError, match=r"outside 0\.\.8 \(0 stay, 1 up-left"):
        env.step(state, jnp.array([9, 0], jnp.int32))
    step = jax.jit(env.step)
    stay, _ = step(state, jnp.array([0, 0], jnp.int32))
    bad, _ = step(state, jnp.array([9, -1], jnp.int32))
    np.testing.assert_array_equal(bad.cat_pos, stay.cat_pos)  # a stay, not the clipped 8 / 0 moves
    np.testing.assert_array_equal(bad.cat_pos, [[3, 3], [4, 2]])
    moved, _ = step(state, jnp.array([8, 1], jnp.int32))  # in range: the king moves as always
    np.testing.assert_array_equal(moved.cat_pos, [[4, 4], [3, 1]])
