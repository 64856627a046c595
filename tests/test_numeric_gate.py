"""The numeric gate (issue 33, "Numbers outside what Python floats hold"), through every entry point.

One seeded generator makes number texts of the class: integers of hundreds to thousands of
digits (either sign), floats that overflow (``1e400``), NaN and infinity spelt as literals or
strings, booleans standing in for numbers, and ordinary numbers that must still pass. Each
is fed to: the gate itself, config overrides (``apply_overrides``: task files, experiment
files, ``key=value``, config.json all go through it), ``leaderboard validate`` (as
``algo_config.lr`` and ``wall_clock_s``), ``build``'s scoring, the registry (a task file with
the number, in a temporary tasks folder) and an experiment plan. Every refusal is a
``ValueError`` of one line naming the field; ``OverflowError`` never escapes.
"""

from __future__ import annotations

import json
import math
import random
import warnings

import pytest
from test_leaderboard_validate import make_submission, write_board

from swarm_bench.core import numbers
from swarm_bench.core.config import apply_overrides

SEED = 20261222


def hostile_numbers(n: int, seed: int = SEED) -> list[tuple[str, bool]]:
    """``(JSON/TOML number text, acceptable)`` pairs of the class, from a seeded generator."""
    rng = random.Random(seed)
    out = [("9" * 401, False), ("-" + "9" * 401, False), ("1e400", False), ("-1e309", False),
           ("1.7976931348623157e308", False), ("1e300", True), ("0.0005", True), ("1e-400", True)]
    while len(out) < n:
        kind = rng.randrange(5)
        if kind == 0:  # a long integer: beyond 1e300 from 302 digits on
            digits = rng.randrange(302, 4000)
            out.append((rng.choice(["", "-"]) + str(rng.randrange(1, 10)) + "0" * (digits - 1), False))
        elif kind == 1:  # an overflowing float
            out.append((f"{rng.choice(['', '-'])}{rng.randrange(1, 10)}e{rng.randrange(309, 5000)}", False))
        elif kind == 2:  # just inside or outside the magnitude bound
            e = rng.randrange(290, 310)
            out.append((f"{rng.randrange(1, 10)}e{e}", e < 300))
        else:  # an ordinary number
            out.append((repr(rng.uniform(-1e6, 1e6)), True))
    return out


CASES = hostile_numbers(40)


@pytest.mark.parametrize("text,ok", CASES)
def test_gate_accepts_exactly_the_finite_numbers_within_range(text, ok):
    for value in (json.loads(text), text):  # the parsed number and the CLI's string
        try:
            got = numbers.parse(value, "x") if isinstance(value, str) else numbers.check(value, "x")
        except numbers.NumberError as exc:
            assert not ok, f"{text[:40]} refused: {exc}"
            assert str(exc).startswith("x: ") and "\n" not in str(exc) and len(str(exc)) < 200
            continue
        assert ok, f"{text[:40]} accepted as {got!r}"
        assert math.isfinite(float(got)) and abs(got) <= numbers.MAX_MAGNITUDE


@pytest.mark.parametrize("value", [True, False, float("nan"), float("inf"), -float("inf"), "nan", "inf",
                                   "-Infinity", "1e400", None, [1], "0x10"])
def test_gate_refuses_non_numbers_and_non_finite_spellings(value):
    with pytest.raises(numbers.NumberError, match=r"^lr: "):
        numbers.as_float(value, "lr")


def test_config_overrides_never_overflow():
    """The path of task files, experiment files, key=value overrides and config.json."""
    from swarm_bench.baselines.config import AlgoConfig

    for text, ok in CASES:
        for value in (json.loads(text), text):  # as JSON/TOML gives it, and as typed
            for key in ("lr", "num_envs"):
                try:
                    apply_overrides(AlgoConfig(), {key: value}, owner="ippo")
                except ValueError as exc:  # an OverflowError would fail the test here
                    msg = str(exc)
                    assert msg.startswith(f"ippo: {key}") and "\n" not in msg and len(msg) < 400, msg[:100]
                    continue
                # Accepted: only a number the gate passes, inside the field's own range.
                assert ok, (key, text[:40])


def _submission_text(tmp_path, lr: str, wall: str):
    folder, sub = make_submission(tmp_path, with_params=False)
    res = sub["results"]["catmouse-grid-v0"]
    res["architecture"]["algo_config"]["lr"], res["wall_clock_s"] = "@LR@", "@WALL@"
    text = json.dumps(sub, indent=1).replace('"@LR@"', lr).replace('"@WALL@"', wall)
    (folder / "submission.json").write_text(text)
    return folder


def test_validate_names_the_field_of_every_bad_number(tmp_path):
    from swarm_bench.leaderboard.validate import validate_submission

    board = write_board(tmp_path)
    rng = random.Random(SEED + 1)
    for i, (text, ok) in enumerate(rng.sample(CASES, 16)):
        root = tmp_path / str(i)
        root.mkdir()
        folder = _submission_text(root, text, text.lstrip("-"))  # a wall clock is never negative
        probs = validate_submission(folder, board)  # never raises
        lr = [p for p in probs if "algo_config" in p.where]
        wall = [p for p in probs if p.where.endswith("wall_clock_s")]
        if ok:
            assert not wall, wall  # any number of ordinary size is a valid wall clock
        else:
            assert lr and wall, (text[:40], probs)
            assert all("\n" not in p.problem and len(p.problem) <= 400 for p in probs)


def test_build_scoring_never_overflows():
    from swarm_bench.leaderboard import scoring

    for text, ok in CASES:
        got = scoring._number(json.loads(text))
        assert (got is not None) == ok, text[:40]


def test_a_task_file_with_a_huge_number_spares_the_other_tasks(tmp_path, monkeypatch):
    """``swarm-bench list`` with a 401-digit float parameter: the task is left out, the rest listed."""
    import shutil

    from swarm_bench import registry
    from swarm_bench.resources import tasks_dir

    d = tmp_path / "tasks"
    shutil.copytree(tasks_dir(), d)
    monkeypatch.setattr(registry, "tasks_dir", lambda: d)
    registry._load_specs.cache_clear()
    try:
        for text, _ in [c for c in CASES if not c[1]][:4]:
            (d / "catmouse-grid-v5.toml").write_text(
                'id = "catmouse-grid"\nversion = 5\npreview = true\n'
                'entry_point = "swarm_bench.envs.grid.catmouse:CatMouseGrid"\ndescription = "x"\n'
                f"[params]\nstep_cost = {text}\n")
            registry._load_specs.cache_clear()
            registry._make_cached.cache_clear() if hasattr(registry, "_make_cached") else None
            with warnings.catch_warnings(record=True) as caught:
                warnings.simplefilter("always")
                rows = registry.list_tasks()
            ids = [r["id"] for r in rows]
            assert "catmouse-grid-v0" in ids and "catmouse-grid-v5" not in ids
            msgs = [str(w.message) for w in caught if issubclass(w.category, registry.TaskFileWarning)]
            assert any("step_cost" in m and "\n" not in m.splitlines()[0] for m in msgs), msgs
    finally:
        monkeypatch.undo()
        registry._load_specs.cache_clear()


def test_experiment_plan_refuses_a_huge_base_value_in_one_line(tmp_path):
    from test_experiments import TINY, write

    from swarm_bench.experiments import load_plan

    for text, _ in [c for c in CASES if not c[1]][:6]:
        path = write(tmp_path, TINY.replace("base = { grid_size = 3 }", f"base = {{ grid_size = {text} }}"))
        with pytest.raises(ValueError, match="grid_size") as exc:
            load_plan(path)
        assert "\n" not in str(exc.value) and len(str(exc.value)) < 2000
