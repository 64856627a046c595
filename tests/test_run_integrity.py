"""Run directories cannot be silently corrupted (issue 14, probes 4, 5 and 7).

Checkpoints carry a digest (a flipped byte is a one-line error naming the file; resume
falls back to the newest intact checkpoint), a run directory belongs to one run (a
non-empty ``--out`` is refused, a lock guards writers, a checkpoint of another run is
refused on load), stale checkpoint files never win the pruning, and config.json is
checked before use. One tiny training run (a few seconds on a CPU) serves every test.
"""

from __future__ import annotations

import json
import shutil

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from swarm_bench import cli
from swarm_bench.baselines import checkpoint as ckpt
from swarm_bench.baselines import load_policy
from swarm_bench.baselines.run import run_lock

TINY = ["num_envs=8", "num_steps=8", "num_minibatches=2", "update_epochs=1", "hidden_size=16",
        "chunk_updates=1"]
UPDATES = 4
ARGS = ["train", "catmouse-grid", *TINY, "--seeds", "2", "--steps", str(UPDATES * 64),
        "--eval-episodes", "0", "--no-progress"]


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    out = tmp_path_factory.mktemp("integrity") / "run"
    assert cli.main([*ARGS, "--out", str(out)]) == 0
    return out


def _copy(run, dest):
    shutil.copytree(run, dest)
    return dest


def _flip_array_byte(path):
    """Flip one byte inside the stored arrays (the middle of the file is array data)."""
    data = bytearray(path.read_bytes())
    data[len(data) // 2] ^= 0xFF
    path.write_bytes(bytes(data))


def _one_line_error(capsys) -> str:
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "Traceback" not in err, err
    return err


def test_flipped_byte_in_a_checkpoint_is_a_one_line_error(run, tmp_path, capsys):
    bad = _copy(run, tmp_path / "bad")
    newest = ckpt.list_checkpoints(bad / "checkpoints")[-1]
    _flip_array_byte(newest)
    with pytest.raises(ValueError, match="do not match the sha256 digest") as err:
        load_policy(bad)
    assert str(newest) in str(err.value) and "\n" not in str(err.value)
    assert cli.main(["eval", str(bad), "--episodes", "2"]) == 2
    assert str(newest) in _one_line_error(capsys)


def test_resume_falls_back_to_the_newest_intact_checkpoint(run, tmp_path, capsys):
    bad = _copy(run, tmp_path / "resume")
    ckpts = ckpt.list_checkpoints(bad / "checkpoints")
    assert [c.name for c in ckpts] == [f"ckpt_{u:08d}.msgpack" for u in range(UPDATES - 2, UPDATES + 1)]
    _flip_array_byte(ckpts[-1])
    assert cli.main(["train", "--resume", str(bad), "--no-progress"]) == 0
    out = capsys.readouterr().out
    assert "warning: checkpoint" in out and "falling back" in out
    assert f"from ckpt_{UPDATES - 1:08d}.msgpack" in out
    # The update is recomputed: the final checkpoint is byte-identical to the intact run's.
    final = f"ckpt_{UPDATES:08d}.msgpack"
    assert (bad / "checkpoints" / final).read_bytes() == (run / "checkpoints" / final).read_bytes()


def test_no_intact_checkpoint_left(run, tmp_path, capsys):
    bad = _copy(run, tmp_path / "allbad")
    for c in ckpt.list_checkpoints(bad / "checkpoints"):
        _flip_array_byte(c)
    assert cli.main(["train", "--resume", str(bad), "--no-progress"]) == 2
    err = _one_line_error(capsys)
    assert "no intact checkpoint left" in err and "restore its checkpoints/ from a copy" in err
    assert "training resumes from the newest intact" not in err  # none is left: that advice would be wrong


def test_checkpoint_of_another_run_is_refused(run, tmp_path):
    other = _copy(run, tmp_path / "other")
    cfg = json.loads((other / "config.json").read_text())
    cfg["seeds"] = [5, 6]  # same shapes: only the recorded identity can tell
    (other / "config.json").write_text(json.dumps(cfg))
    with pytest.raises(ValueError, match=r"belongs to another run \(seeds \[0, 1\]"):
        load_policy(other)
    cfg["seeds"] = [0, 1]
    cfg["algo_config"]["lr"] = cfg["algo_config"]["lr"] * 2
    (other / "config.json").write_text(json.dumps(cfg))
    with pytest.raises(ValueError, match="algo_config_sha256"):
        load_policy(other)


def test_non_empty_out_and_out_file_are_refused(run, tmp_path, capsys):
    stale = tmp_path / "stale"
    (stale / "checkpoints").mkdir(parents=True)
    newest = ckpt.list_checkpoints(run / "checkpoints")[-1]
    shutil.copy(newest, stale / "checkpoints" / "ckpt_99999999.msgpack")
    assert cli.main([*ARGS, "--out", str(stale)]) == 2
    assert "is not empty" in _one_line_error(capsys)
    assert not (stale / "config.json").exists()
    afile = tmp_path / "afile"
    afile.write_text("x")
    assert cli.main([*ARGS, "--out", str(afile)]) == 2
    assert "is a file, not a directory" in _one_line_error(capsys)
    assert cli.main([*ARGS, "--out", str(afile / "sub")]) == 2  # the OSError of mkdir, as one line
    assert "Not a directory" in _one_line_error(capsys)
    assert cli.main([*ARGS, "--out", str(run)]) == 2
    got = capsys.readouterr()
    assert "already holds a run" in got.err and got.err.count("\n") == 1
    assert "training" not in got.out  # the start banner only once --out is accepted


def test_stale_checkpoints_never_win_pruning(tmp_path):
    state = {"w": jnp.arange(3.0)}
    d = tmp_path / "ck"
    for u in (1, 2):
        ckpt.save_checkpoint(d, state, {"update": u})
    ckpt.save_checkpoint(d, {"w": jnp.zeros(3)}, {"update": 99_999_999})  # a later-numbered leftover
    path = ckpt.save_checkpoint(d, state, {"update": 3}, keep=2)
    assert [p.name for p in ckpt.list_checkpoints(d)] == ["ckpt_00000002.msgpack", path.name]
    back, meta, got = ckpt.load_latest(d, state)
    assert got == path and meta == {"update": 3}
    np.testing.assert_array_equal(back["w"], state["w"])


def test_a_second_writer_is_locked_out(run, tmp_path, capsys):
    locked = _copy(run, tmp_path / "locked")
    with run_lock(locked):
        assert cli.main(["train", "--resume", str(locked), "--no-progress"]) == 2
        assert "being written by another swarm-bench process" in _one_line_error(capsys)
        assert cli.main(["eval", str(locked), "--episodes", "2"]) == 2  # nor may eval rewrite eval.json
        assert "being written by another swarm-bench process" in _one_line_error(capsys)
    with run_lock(locked):  # released on exit: the lock can be taken again
        pass


def test_config_without_algo_config_is_one_line(run, tmp_path, capsys):
    broken = _copy(run, tmp_path / "noalgo")
    cfg = json.loads((broken / "config.json").read_text())
    del cfg["algo_config"]
    (broken / "config.json").write_text(json.dumps(cfg))
    for argv in (["eval", str(broken), "--episodes", "2"], ["train", "--resume", str(broken)]):
        assert cli.main(argv) == 2
        assert "lacks 'algo_config'" in _one_line_error(capsys)


def test_checkpoints_without_a_digest_are_refused(tmp_path):
    from flax import serialization

    d = tmp_path / "old"
    d.mkdir()
    (d / "ckpt_00000001.msgpack").write_bytes(serialization.msgpack_serialize(
        {"format": "swarm-bench-checkpoint-v1", "meta": {"update": 1}, "leaves": {"0": np.zeros(3)}}))
    with pytest.raises(ValueError, match="without checkpoint digests"):
        ckpt.load_latest(d, {"w": jnp.zeros(3)})


def test_eval_never_replaces_a_training_runs_eval_json(run, tmp_path, capsys):
    mine = _copy(run, tmp_path / "mine")
    training = {"metadata": {"source": "train", "episodes": 4, "eval_seed": 0}, "from": "training"}
    (mine / "eval.json").write_text(json.dumps(training))
    other_run = _copy(run, tmp_path / "other-run")
    for argv in (["eval", str(mine), "--episodes", "2", "--out", str(mine)],    # another protocol
                 ["eval", str(mine), "--episodes", "2", "--out", str(other_run)]):  # another run's dir
        assert cli.main(argv) == 2
        err = _one_line_error(capsys)
        assert "would replace them" in err or "another training run's directory" in err
    assert json.loads((mine / "eval.json").read_text()) == training
    assert not (other_run / "eval.json").exists()
    # Without --out, the README's 'swarm-bench eval RUN_DIR' evaluates into a folder of its own.
    assert cli.main(["eval", str(mine), "--episodes", "2", "--n-boot", "10"]) == 0
    assert f"wrote {mine / 'eval_2ep_key0' / 'eval.json'}" in capsys.readouterr().out
    assert json.loads((mine / "eval_2ep_key0" / "eval.json").read_text())["metadata"]["episodes"] == 2
    assert json.loads((mine / "eval.json").read_text()) == training
    elsewhere = tmp_path / "elsewhere"
    assert cli.main(["eval", str(mine), "--episodes", "2", "--n-boot", "10", "--out", str(elsewhere)]) == 0
    assert json.loads((elsewhere / "eval.json").read_text())["metadata"]["episodes"] == 2
    assert json.loads((mine / "eval.json").read_text()) == training


def test_out_of_memory_in_train_names_the_largest_num_envs_that_fit(tmp_path, capsys, monkeypatch):
    from swarm_bench.baselines import driver, train

    tried = []

    def init(setup, keys):
        """A simulated device that holds 2 envs per seed (x 2 seeds): larger batches run out."""
        tried.append(setup.cfg.num_envs)
        if setup.cfg.num_envs > 2:
            raise jax.errors.JaxRuntimeError("RESOURCE_EXHAUSTED: Out of memory while trying to allocate")
        return "state"

    monkeypatch.setattr(train, "vmapped_init", init)
    monkeypatch.setattr(driver, "vmapped_init", init)
    monkeypatch.setattr(train, "vmapped_chunk", lambda setup, state, num: (state, {}))
    out = tmp_path / "oom"
    assert cli.main([*ARGS, "--out", str(out)]) == 2
    err = _one_line_error(capsys)
    assert "out of device memory (RESOURCE_EXHAUSTED) with num_envs=8 x 2 seed(s)" in err
    # It failed before training, so the directory is gone again: nothing to delete.
    assert "the largest that fit was num_envs=2: train again with num_envs=2" in err and not out.exists()
    assert tried == [8, 4, 2]  # the run, then halving until one update fits


def _metrics_lines(d) -> list[str]:
    return (d / "metrics.jsonl").read_text().splitlines(keepends=True)


@pytest.mark.parametrize("edit,word", [
    (lambda ls: ls[:1] + ls[3:], "are not the chunks 1, 2"),  # updates [1, 4]: lines cut out
    (lambda ls: ls[:2] + ["{}\n"] + ls[2:], "row 3 has no integer 'update'"),
    (lambda ls: ls[:2] + ['{"update": "3"}\n'] + ls[3:], "row 3 has no integer 'update'"),
    (lambda ls: ls[:1] + ["not json\n"] + ls[1:], "line 2 is not valid JSON"),
    (lambda ls: ls + ls[-1:], "rows are missing or repeated"),
])
def test_resume_refuses_a_metrics_log_with_holes(run, tmp_path, capsys, edit, word):
    bad = _copy(run, tmp_path / "holes")
    lines = _metrics_lines(bad)
    assert [json.loads(x)["update"] for x in lines] == list(range(1, UPDATES + 1))
    (bad / "metrics.jsonl").write_text("".join(edit(lines)))
    assert cli.main(["train", "--resume", str(bad), "--no-progress"]) == 2
    err = _one_line_error(capsys)
    assert "metrics.jsonl" in err and word in err and "restore" in err


def test_resume_drops_a_last_line_cut_by_a_kill(run, tmp_path, capsys):
    """Killed while appending update 4's row (before its checkpoint): the resume redoes update 4."""
    cut = _copy(run, tmp_path / "cut")
    ckpt.list_checkpoints(cut / "checkpoints")[-1].unlink()
    lines = _metrics_lines(cut)
    (cut / "metrics.jsonl").write_text("".join(lines[:-1]) + lines[-1][:17])
    assert cli.main(["train", "--resume", str(cut), "--no-progress"]) == 0
    assert [json.loads(x)["update"] for x in _metrics_lines(cut)] == list(range(1, UPDATES + 1))
    capsys.readouterr()


# --- Run-directory faults (issue 33): a resume never loses logged data ------------------------

LOGS = ("metrics.jsonl", "train_episodes.jsonl", "eval_history.jsonl")


def _to_dir(path):
    path.unlink()
    path.mkdir()


#: fault name -> (how to apply it to a copy of the run, what the refusal must say; None: resumable)
FAULTS = {
    "checkpoints removed": (lambda d: shutil.rmtree(d / "checkpoints"), "checkpoints is missing"),
    "checkpoints a file": (lambda d: (shutil.rmtree(d / "checkpoints"), (d / "checkpoints").write_text("x")),
                           "not the run's checkpoint folder"),
    "checkpoints emptied": (lambda d: [c.unlink() for c in ckpt.list_checkpoints(d / "checkpoints")],
                            "holds no checkpoint"),
    "metrics.jsonl a folder": (lambda d: _to_dir(d / "metrics.jsonl"), "metrics.jsonl is a directory"),
    "train_episodes.jsonl a folder": (lambda d: _to_dir(d / "train_episodes.jsonl"),
                                      "train_episodes.jsonl is a directory"),
    "every checkpoint corrupt": (lambda d: [_flip_array_byte(c)
                                            for c in ckpt.list_checkpoints(d / "checkpoints")],
                                 "no intact checkpoint left"),
    "newest checkpoint corrupt": (lambda d: [_flip_array_byte(c) for c in _ckpts(d)[-1:]], None),
    "oldest checkpoint renamed newest": (
        lambda d: [c.rename(d / "checkpoints" / "ckpt_00000009.msgpack") for c in _ckpts(d)[:1]], None),
}


def _ckpts(d):
    """The checkpoints left in a copy of the run (none once another fault removed them)."""
    return ckpt.list_checkpoints(d / "checkpoints")


def _fault_cases():
    """Every fault alone, then seeded random pairs of them."""
    import random

    rng = random.Random(33)
    names = sorted(FAULTS)
    pairs: list[tuple[str, ...]] = []
    while len(pairs) < 4:
        pair = tuple(sorted(rng.sample(names, 2)))
        pairs += [pair] if pair not in pairs else []
    return [(n,) for n in names] + pairs


@pytest.mark.parametrize("faults", _fault_cases(), ids=" + ".join)
def test_run_directory_faults_never_lose_logged_data(run, tmp_path, capsys, faults):
    """Whatever is broken, ``train --resume`` either refuses in one line naming the fix and leaves
    every log byte-identical, or completes the run with every chunk logged once; the checkpoint it
    resumes from is named for the update stored in it."""
    d = _copy(run, tmp_path / "faulty")
    for name in faults:
        FAULTS[name][0](d)
    before = {n: (d / n).read_bytes() for n in LOGS if (d / n).is_file()}
    rc = cli.main(["train", "--resume", str(d), "--no-progress"])
    out, err = capsys.readouterr()
    refusals = [FAULTS[n][1] for n in faults if FAULTS[n][1]]
    if refusals:
        assert rc == 2, (faults, out, err)
        assert err.count("\n") == 1 and "Traceback" not in err, err
        assert any(word in err for word in refusals), (faults, err)
        assert "restore" in err or "--out" in err or "rename" in err, err  # it names the fix
        assert "training resumes from the newest intact" not in err, err  # no such checkpoint is left
        assert ".tmp" not in err, err  # the real file is named, not a temporary one
        assert {n: (d / n).read_bytes() for n in LOGS if (d / n).is_file()} == before  # nothing lost
    else:
        assert rc == 0, (faults, err)
        for name in ("metrics.jsonl", "train_episodes.jsonl"):
            rows = [json.loads(x) for x in (d / name).read_text().splitlines()]
            assert [r["update"] for r in rows] == list(range(1, UPDATES + 1)), name
        resumed = [ln for ln in out.splitlines() if ln.startswith("resuming")]
        assert len(resumed) == 1, out
        name_update = int(resumed[0].split("ckpt_")[1][:8])
        assert f"(update {name_update}/{UPDATES})" in resumed[0], resumed  # the stored update is the name's


def test_a_renamed_checkpoint_is_refused_by_its_stored_update(run, tmp_path):
    d = _copy(run, tmp_path / "renamed")
    ckpts = ckpt.list_checkpoints(d / "checkpoints")
    ckpts[-1].unlink()
    moved = ckpts[0].rename(d / "checkpoints" / f"ckpt_{UPDATES + 5:08d}.msgpack")
    with pytest.raises(ValueError,
                       match=rf"holds update {UPDATES - 2} but its name says {UPDATES + 5}") as err:
        load_policy(d)
    assert (f"rename it back to ckpt_{UPDATES - 2:08d}.msgpack" in str(err.value)
            and str(moved) in str(err.value))


def test_the_resume_schedule_check_is_constant_memory(tmp_path):
    """A run of 10**18 updates: the chunk schedule is arithmetic, never a list (a list of it
    cannot be allocated; 10**12 steps used to take 10 GB)."""
    from swarm_bench.baselines.driver import chunk_end, read_log

    path = tmp_path / "metrics.jsonl"
    path.write_text("".join(json.dumps({"update": u}) + "\n" for u in (3, 6, 9)))
    assert len(read_log(path, "update", 3, 10**18)) == 3
    assert [chunk_end(k, 3, 10) for k in range(5)] == [3, 6, 9, 10, None]
    assert chunk_end(10**17, 4, 10**18) == 4 * (10**17 + 1) and chunk_end(0, 5, 5) == 5
    with pytest.raises(ValueError, match="row 2 has 7, expected 6"):
        path.write_text("".join(json.dumps({"update": u}) + "\n" for u in (3, 7)))
        read_log(path, "update", 3, 10**18)


# --- Resume and evaluation say what they do (issue 34) ------------------------------------------

def test_resume_with_more_steps_extends_the_run(run, tmp_path, capsys):
    d = _copy(run, tmp_path / "longer")
    assert cli.main(["train", "--resume", str(d), "--steps", str((UPDATES + 2) * 64 - 10),
                     "--no-progress"]) == 0
    out = capsys.readouterr().out
    assert f"extending {d} from {UPDATES} to {UPDATES + 2} updates" in out and "rounded up" in out
    cfg = json.loads((d / "config.json").read_text())
    assert cfg["num_updates"] == UPDATES + 2 and cfg["extended"] == [{"from_steps": UPDATES * 64,
                                                                      "to_steps": (UPDATES + 2) * 64 - 10}]
    for name in ("metrics.jsonl", "train_episodes.jsonl"):
        assert [json.loads(x)["update"] for x in (d / name).read_text().splitlines()] == \
            list(range(1, UPDATES + 3))
    assert load_policy(d).step == (UPDATES + 2) * 64
    # The first UPDATES updates are the original run's, untouched.
    assert _metrics_lines(d)[:UPDATES] == _metrics_lines(run)


@pytest.mark.parametrize("flags, word", [
    (["--steps", "64"], "a resume can only extend a run"),
    (["--algo", "mappo"], "--algo mappo conflicts with the run"),
    (["--seeds", "5"], "--seeds 5 conflicts with the run"),
    (["--seed", "3"], "--seed 3 conflicts with the run"),
    (["--eval-episodes", "7"], "--eval-episodes 7 conflicts"),
    (["--out", "elsewhere"], "continues the run in place; drop --out"),
])
def test_resume_refuses_flags_that_conflict_with_the_run(run, tmp_path, capsys, flags, word):
    d = _copy(run, tmp_path / "conflict")
    before = {p.name: p.read_bytes() for p in d.iterdir() if p.is_file()}
    assert cli.main(["train", "--resume", str(d), *flags, "--no-progress"]) == 2
    assert word in _one_line_error(capsys)
    # never ignored, nothing done
    assert {p.name: p.read_bytes() for p in d.iterdir() if p.is_file()} == before


def test_resume_accepts_flags_that_agree_with_the_run(run, tmp_path, capsys):
    d = _copy(run, tmp_path / "agree")
    assert cli.main(["train", "--resume", str(d), "--algo", "ippo", "--seeds", "2", "--seed", "0",
                     "--steps", str(UPDATES * 64), "--no-progress"]) == 0
    assert "extending" not in capsys.readouterr().out


def test_eval_of_a_run_still_training_warns(run, tmp_path, capsys):
    d = _copy(run, tmp_path / "busy")
    with run_lock(d):  # another process training it
        assert cli.main(["eval", str(d), "--episodes", "2", "--n-boot", "10",
                         "--out", str(tmp_path / "e")]) == 0
    err = capsys.readouterr().err
    assert "warning:" in err and "still being trained" in err and "not the final policy" in err
    assert cli.main(["eval", str(d), "--episodes", "2", "--n-boot", "10", "--out", str(tmp_path / "f")]) == 0
    assert "still being trained" not in capsys.readouterr().err  # lock released: no warning


def test_eval_of_a_run_without_checkpoint_names_the_resume(run, tmp_path, capsys):
    d = _copy(run, tmp_path / "fresh")
    shutil.rmtree(d / "checkpoints")
    assert cli.main(["eval", str(d), "--episodes", "2", "--out", str(tmp_path / "e")]) == 2
    err = _one_line_error(capsys)
    assert "saved none yet" in err and f"'swarm-bench train --resume {d}' continues it" in err
