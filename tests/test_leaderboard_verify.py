"""``swarm-bench leaderboard verify``: re-evaluation through safetensors, held-out keys, retraining."""

from __future__ import annotations

import hashlib
import json
import shutil
from pathlib import Path

import jax
import numpy as np
import pytest

from swarm_bench import evaluation
from swarm_bench.baselines import load_policy
from swarm_bench.cli import main
from swarm_bench.leaderboard.board import load_board
from swarm_bench.leaderboard.params_io import save_params
from swarm_bench.leaderboard.submit import write_submission
from swarm_bench.leaderboard.verify import SECRET_ENV, heldout_keys, verify_submission

TASK = "catmouse-grid-v0"
EPISODES = 6
TINY = ["num_envs=4", "num_steps=8", "hidden_layers=1", "hidden_size=8", "update_epochs=1",
        "num_minibatches=1"]


@pytest.fixture(scope="module")
def made(tmp_path_factory):
    """A tiny finished run of seeds 0, 1 on catmouse-grid and a one-task board for it."""
    root = tmp_path_factory.mktemp("verify")
    run = root / "run"
    assert main(["train", TASK, *TINY, "--seeds", "2", "--steps", "96", "--out", str(run),
                 "--eval-episodes", str(EPISODES), "--no-progress"]) == 0
    bpath = root / "tiny.toml"
    bpath.write_text(
        'name = "tiny"\nversion = 1\ndescription = "t"\nmetric = "team_return"\nmin_seeds = 2\n'
        'swarm_bench_versions = ["0.1.0"]\n[protocol]\n'
        f'episodes_per_seed = {EPISODES}\neval_seed = 0\nverify_tolerance = 1e-3\n'
        f'[[tasks]]\nid = "{TASK}"\nconfig_hash = "7bffe1dec29f"\nenv_steps = 96\n'
        'return_range = [-100.0, 120.0]\n'
        '[tasks.reference]\nrandom = -20.0\nreference = 50.0\nreference_name = "ippo"\n')
    return run, load_board(bpath), bpath


def _submission(made, tmp_path, **kw) -> Path:
    run, board, _ = made
    return write_submission([run], board, name="Tiny", slug="tiny", code_url="https://example.org/x",
                            commit="abc1234", licence="MIT", date="20261214", out=tmp_path,
                            log=lambda *_: None, **kw)


def _rewrite(folder: Path, edit) -> None:
    sub = json.loads((folder / "submission.json").read_text())
    edit(sub)
    (folder / "submission.json").write_text(json.dumps(sub))


def test_honest_submission_verifies(made, tmp_path):
    folder = _submission(made, tmp_path)
    rec = verify_submission(folder, made[1], secret="s3cret")
    task = rec["tasks"][TASK]
    assert task["public"]["ok"] and all(v["ok"] for v in task["public"]["seeds"].values())
    # The held-out score is really an evaluation on the secret keys.
    env, act_fn, params, _ = load_policy(made[0])
    keys = heldout_keys("s3cret", "tiny", 1, EPISODES)
    want = np.mean([np.mean(evaluation.evaluate(env, act_fn, params[s], keys)["team_return"])
                    for s in (0, 1)])
    assert task["heldout"]["mean"] == pytest.approx(float(want), abs=1e-5)
    lo, hi = task["claimed_interval"]
    assert task["heldout"]["within_claimed_interval"] == (lo <= want <= hi)
    hlo, hhi = task["heldout"]["interval"]
    assert hlo <= want <= hhi
    assert task["heldout"]["consistent_with_claim"] == (hlo <= hi and lo <= hhi)
    assert rec["status"] == ("verified" if task["heldout"]["consistent_with_claim"] else "failed")
    from swarm_bench.leaderboard.validate import validate_submission
    from swarm_bench.leaderboard.verify import verification_path

    # The record is written beside the folder, never into it: the folder still validates (issue 34).
    assert not (folder / "verification.json").exists()
    assert validate_submission(folder, made[1]) == []
    on_disk = json.loads(verification_path(folder).read_text())
    raw = (folder / "submission.json").read_bytes()
    assert on_disk["submission_sha256"] == hashlib.sha256(raw).hexdigest()
    assert on_disk["format"] == "swarm-bench-verification-v1"


def test_inflated_claim_fails(made, tmp_path):
    folder = _submission(made, tmp_path)
    _rewrite(folder, lambda s: s["results"][TASK]["seeds"]["1"].update(
        returns=[r + 5.0 for r in s["results"][TASK]["seeds"]["1"]["returns"]]))
    rec = verify_submission(folder, made[1], secret=None)
    seeds = rec["tasks"][TASK]["public"]["seeds"]
    assert seeds["0"]["ok"] and not seeds["1"]["ok"]
    assert rec["status"] == "failed" and any("seed 1" in f for f in rec["flags"])


def test_policy_good_only_on_the_public_keys_fails_on_held_out_keys(made, tmp_path, monkeypatch):
    """An entry tuned to the public evaluation keys (e.g. picked among many runs by its public
    score) re-evaluates exactly on them but not on secret keys: only the held-out check flags it.

    Simulated by lowering every return the policy gets on keys other than the public ones.
    """
    from swarm_bench.leaderboard import verify as verify_mod

    public = np.asarray(jax.random.key_data(evaluation.eval_keys(0, EPISODES)))
    real = verify_mod._team_means

    def overfit(runner, params_by_seed, keys):
        out = real(runner, params_by_seed, keys)
        if np.array_equal(np.asarray(jax.random.key_data(keys)), public):
            return out
        return {s: r - 100.0 for s, r in out.items()}

    monkeypatch.setattr(verify_mod, "_team_means", overfit)
    folder = _submission(made, tmp_path)
    rec = verify_submission(folder, made[1], secret="s3cret")
    task = rec["tasks"][TASK]
    assert task["public"]["ok"]
    assert not task["heldout"]["consistent_with_claim"] and not task["heldout"]["within_claimed_interval"]
    assert rec["status"] == "failed" and any("held-out" in f for f in rec["flags"])
    # Without the secret the same entry passes: the public keys alone cannot catch it.
    assert verify_submission(folder, made[1], secret=None)["status"] == "public-only"


def test_other_seeds_parameters_fail(made, tmp_path):
    """Seed 1's file holds seed 0's weights (with well-formed metadata): only re-evaluation catches it."""
    folder = _submission(made, tmp_path)
    _, _, params, _ = load_policy(made[0])
    path = folder / "params" / TASK / "seed_1.safetensors"
    sha = save_params(path, params[0], {"task_id": TASK, "algo": "ippo", "seed": 1})
    _rewrite(folder, lambda s: s["results"][TASK]["seeds"]["1"]["params"].update(sha256=sha))
    rec = verify_submission(folder, made[1], secret=None)
    seeds = rec["tasks"][TASK]["public"]["seeds"]
    assert rec["status"] == "failed" and seeds["0"]["ok"] and not seeds["1"]["ok"]


def test_invalid_or_paramless_submissions(made, tmp_path):
    folder = _submission(made, tmp_path / "a", with_params=False)
    rec = verify_submission(folder, made[1], secret=None)
    assert rec["status"] == "not-verifiable"
    broken = _submission(made, tmp_path / "b")
    (broken / "params" / TASK / "seed_0.safetensors").write_bytes(b"garbage")
    with pytest.raises(ValueError, match="does not validate"):
        verify_submission(broken, made[1], secret=None)


def test_retrain_reproduces_the_baseline(made, tmp_path):
    folder = _submission(made, tmp_path)
    rec = verify_submission(folder, made[1], secret=None, retrain=True)
    # Same code, config, seeds and device: the retrained policies are the submitted ones.
    assert rec["tasks"][TASK]["retrain"]["max_seed_abs_diff"] < 1e-4
    assert rec["status"] == "public-only"


def test_heldout_keys_are_secret_dependent_and_not_public():
    k1 = jax.random.key_data(heldout_keys("a", "b", 1, 4))
    assert np.array_equal(k1, jax.random.key_data(heldout_keys("a", "b", 1, 4)))
    assert not np.array_equal(k1, jax.random.key_data(heldout_keys("other", "b", 1, 4)))
    assert not np.array_equal(k1, jax.random.key_data(heldout_keys("a", "b", 2, 4)))
    public = jax.random.key_data(evaluation.eval_keys(0, 4))
    assert not np.any(np.all(k1[:, None] == public[None], axis=-1))
    with pytest.raises(ValueError, match=SECRET_ENV):
        heldout_keys("", "b", 1, 4)


def test_cli_needs_secret_or_public_only(made, tmp_path, monkeypatch, capsys):
    folder = _submission(made, tmp_path)
    monkeypatch.delenv(SECRET_ENV, raising=False)
    assert main(["leaderboard", "verify", str(folder), "--board", str(made[2])]) == 2
    assert SECRET_ENV in capsys.readouterr().err
    assert main(["leaderboard", "verify", str(folder), "--board", str(made[2]), "--public-only"]) == 0
    assert "status: public-only" in capsys.readouterr().out
    shutil.rmtree(folder)


def test_returns_shifted_around_an_unchanged_mean_fail(made, tmp_path):
    """Every episode of seed 0 moved by +-delta in pairs (seed mean unchanged, all inside the
    task's range [-100, 120] so validate passes): only the per-episode check catches it."""
    folder = _submission(made, tmp_path)
    sub = json.loads((folder / "submission.json").read_text())
    rets = sub["results"][TASK]["seeds"]["0"]["returns"]
    before, delta = list(rets), 7.0
    order = [int(i) for i in np.argsort(rets)]
    for i, j in zip(order[: len(rets) // 2], order[len(rets) // 2:][::-1], strict=True):
        sign = 1.0 if rets[i] - delta >= -100.0 and rets[j] + delta <= 120.0 else -1.0
        rets[i] -= sign * delta  # the lowest and highest episode move apart (or together)
        rets[j] += sign * delta
    assert all(-100.0 <= r <= 120.0 for r in rets) and abs(np.mean(rets) - np.mean(before)) < 1e-9
    (folder / "submission.json").write_text(json.dumps(sub))
    rec = verify_submission(folder, made[1], secret=None)
    seed0 = rec["tasks"][TASK]["public"]["seeds"]["0"]
    assert seed0["episodes_mismatched"] == len(rets) and seed0["max_episode_abs_diff"] == pytest.approx(delta)
    assert not seed0["ok"] and rec["tasks"][TASK]["public"]["seeds"]["1"]["ok"]
    assert rec["status"] == "failed" and any("episode returns differ" in f for f in rec["flags"])


def test_episode_mismatch_allowance():
    from swarm_bench.leaderboard.verify import episode_mismatches

    c = np.linspace(-50, 50, 300)
    assert episode_mismatches(c, c + 1e-6, 1e-3) == (0, pytest.approx(1e-6), 3)
    r = c.copy()
    r[:3] += 10.0  # three flipped episodes of 300: within the 1% another device may cause
    assert episode_mismatches(c, r, 1e-3)[0] == 3
    r[3] += 10.0
    n, worst, allowed = episode_mismatches(c, r, 1e-3)
    assert (n, allowed) == (4, 3) and worst == pytest.approx(10.0)
    assert episode_mismatches(c, c[:-1], 1e-3)[0] == 300
