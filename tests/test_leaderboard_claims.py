"""Claims nobody checked (issue 33): near-duplicates, backdating, returns a task cannot produce.

Generated cases (seeded): copies of an entry with returns perturbed below the compared
precision, episodes reordered, parameters re-saved with other metadata; a backdated copy
of a pinned entry; grid returns shifted by fractions; every episode identical.
"""

from __future__ import annotations

import copy
import hashlib
import random

from test_leaderboard_validate import RANGES, _params, assert_problem, make_submission, write, write_board

from swarm_bench.leaderboard import duplicates
from swarm_bench.leaderboard.board import Pin, pin_toml
from swarm_bench.leaderboard.params_io import save_params
from swarm_bench.leaderboard.validate import validate_path, validate_submission

SEED = 3333


def _near_copy(tmp_path, sub, name: str, rng: random.Random):
    """A copy of ``sub``'s folder: returns nudged by <= 1e-9 and reordered, params re-saved with an
    extra metadata key (same tensors, other file bytes)."""
    folder = tmp_path / "subs" / name
    folder.mkdir(parents=True)
    c = copy.deepcopy(sub)
    c["method"]["slug"] = name.split("_", 1)[1]
    for t, res in c["results"].items():
        for k, e in res["seeds"].items():
            rets = e["returns"]
            i = rng.randrange(len(rets))
            rets[i] += rng.uniform(-1e-9, 1e-9) if "grid" not in t else 0.0
            rng.shuffle(rets)
            rel = e["params"]["file"]
            e["params"]["sha256"] = save_params(folder / rel, _params(int(k)), {
                "task_id": t, "algo": "ippo", "seed": k, "note": f"re-saved {rng.random()}"})
    write(folder, c)
    return folder


def test_near_duplicates_are_found_by_tensors_and_rounded_returns(tmp_path):
    rng = random.Random(SEED)
    first, sub = make_submission(tmp_path, name="20261214_my-method")
    pin = Pin(first.name, "baseline", hashlib.sha256((first / "submission.json").read_bytes()).hexdigest())
    board = write_board(tmp_path, extra=pin_toml(pin))
    copies = [_near_copy(tmp_path, sub, f"2026121{5 + i}_copy-{i}", rng) for i in range(3)]
    for c in copies:  # each copy is valid on its own: only comparing entries finds it
        assert validate_submission(c, board) == []
    reports = validate_path(tmp_path / "subs", board)
    assert reports[str(first)] == []  # the pinned entry is the original
    for c in copies:
        probs = reports[str(c)]
        assert_problem(probs, "submission.json", "same parameters as 20261214_my-method")
        assert_problem(probs, "submission.json", "same returns as 20261214_my-method")
    # The fingerprints ignore metadata and file layout, but not the tensors' values.
    a = duplicates.tensor_digests(first, sub)
    b = duplicates.tensor_digests(copies[0], sub)
    assert a == b and len(a) == 6
    assert (first / "params/catmouse-grid-v0/seed_0.safetensors").read_bytes() != \
        (copies[0] / "params/catmouse-grid-v0/seed_0.safetensors").read_bytes()
    rets = sub["results"]["catmouse-continuous-v0"]["seeds"]["1"]["returns"]
    assert duplicates.returns_fingerprint(rets) == duplicates.returns_fingerprint([r + 1e-9 for r in rets])
    assert duplicates.returns_fingerprint(rets) != duplicates.returns_fingerprint([r + 0.01 for r in rets])


def test_a_backdated_copy_never_makes_the_original_the_copy(tmp_path):
    honest, sub = make_submission(tmp_path, with_params=False, name="20261222_honest")
    sub["method"]["slug"] = "honest"
    write(honest, sub)
    thief = tmp_path / "subs" / "20000101_thief"
    thief.mkdir()
    stolen = copy.deepcopy(sub)
    stolen["method"]["slug"] = "thief"
    write(thief, stolen)
    # Unpinned: the files cannot say which came first, so both are flagged (never the honest one alone).
    board = write_board(tmp_path)
    reports = validate_path(tmp_path / "subs", board)
    assert_problem(reports[str(thief)], "submission.json", "neither is pinned")
    assert_problem(reports[str(honest)], "submission.json", "neither is pinned")
    # Pinned by the maintainers: the pin is the evidence; the thief's earlier date counts for nothing.
    pin = Pin(honest.name, "baseline", hashlib.sha256((honest / "submission.json").read_bytes()).hexdigest())
    (tmp_path / "test-board.toml").unlink()
    board = write_board(tmp_path, extra=pin_toml(pin))
    reports = validate_path(tmp_path / "subs", board)
    assert reports[str(honest)] == []
    assert_problem(reports[str(thief)], "submission.json", "same returns as 20261222_honest")


def test_returns_a_task_cannot_produce_are_problems(tmp_path):
    """Seeded: fractions on grid tasks, one value on every episode, and valid variations."""
    rng = random.Random(SEED + 1)
    board = write_board(tmp_path)
    for case in range(12):
        folder, sub = make_submission(tmp_path / str(case), with_params=False)
        kind = case % 4
        task = rng.choice(["catmouse-grid-v0", "lumberjacks-grid-v0"])
        lo, hi = RANGES[task]
        seeds = sub["results"][task]["seeds"]
        if kind == 0:  # a fraction on one grid return
            k, i = rng.choice(list(seeds)), rng.randrange(4)
            whole = float(rng.randrange(int(lo) + 1, int(hi) - 1))
            seeds[k]["returns"][i] = whole + rng.choice([0.5, 0.25, 0.1])
            want = (f'$.results["{task}"].seeds["{k}"].returns[{i}]', "not a whole number")
        elif kind == 1:  # every episode of every seed the same (not the floor)
            v = float(rng.randrange(int(lo) + 1, int(hi) + 1))
            for e in seeds.values():
                e["returns"] = [v] * 4
            want = (f'$.results["{task}"].seeds', f"exactly {v:g}")
        elif kind == 2:  # the floor on every episode: a policy that never scores; allowed
            for e in seeds.values():
                e["returns"] = [lo] * 4
            want = None
        else:  # whole numbers anywhere in the range: allowed
            for e in seeds.values():
                e["returns"] = [float(rng.randrange(int(lo), int(hi) + 1)) for _ in range(4)]
            want = None
        write(folder, sub)
        probs = validate_submission(folder, board)
        if want is None:
            assert probs == [], (case, probs)
        else:
            assert_problem(probs, *want)
    # Continuous returns are fractions by nature: not checked for integrality.
    folder, sub = make_submission(tmp_path / "cont", with_params=False)
    assert validate_submission(folder, board) == []
