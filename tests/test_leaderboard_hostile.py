"""Hostile submissions and boards (issue 23): bounded time, clear problems, no traceback.

Generated inputs come from a seeded ``random.Random`` (Hypothesis is not in
requirements/dev.lock): mutations of a valid submission's text (escapes, brackets,
quotes, huge numbers, duplicated and deleted spans) and hand-picked pathological shapes of
growing size. Every case asserts: ``validate`` returns problems (never raises), each
problem is one line with a fix, ``build`` either scores the folder or refuses it with one
``ValueError``, and the time stays within ``BUDGET_S + PER_MIB_S`` per MiB of input.
"""

from __future__ import annotations

import json
import math
import random
import time
from pathlib import Path

import leaderboard_fixtures as F
import pytest
from test_leaderboard_validate import RANGES, G, assert_problem, make_submission, write, write_board

from swarm_bench.leaderboard import board as board_mod
from swarm_bench.leaderboard import bounds, build, jsonlimits
from swarm_bench.leaderboard.validate import validate_submission

#: Time bound of one validate or build parse: a constant (imports, the schema walk's fixed
#: cost) plus this much per MiB of input, on the loaded 2-core CI machine.
BUDGET_S = 2.0
PER_MIB_S = 2.0
MIB = 1 << 20


def _bound(n_bytes: int) -> float:
    return BUDGET_S + PER_MIB_S * n_bytes / MIB


def _one_line(probs) -> None:
    for p in probs:
        for text in (p.where, p.problem, p.fix):
            assert isinstance(text, str) and "\n" not in text and text.strip(), p
        assert len(p.problem) < 1000, p.problem[:200]


def _check_text(folder: Path, text: str, board) -> list:
    """Write ``text`` as submission.json; validate and build-parse it within the time bound."""
    raw = text.encode("utf-8", "surrogatepass")
    (folder / "submission.json").write_bytes(raw)
    t = time.perf_counter()
    probs = validate_submission(folder, board)
    dt = time.perf_counter() - t
    assert dt <= _bound(len(raw)), f"validate took {dt:.2f} s on {len(raw)} bytes"
    _one_line(probs)
    t = time.perf_counter()
    try:
        build.parse_json_bytes(raw, "submission.json")
    except ValueError as exc:
        assert "\n" not in str(exc) and "submission.json" in str(exc)
    dt = time.perf_counter() - t
    assert dt <= _bound(len(raw)), f"build's parse took {dt:.2f} s on {len(raw)} bytes"
    return probs


# --- the quadratic pre-scan -------------------------------------------------------------------

def test_unterminated_string_of_escaped_quotes_is_linear(tmp_path):
    """The issue's file: one unterminated string of ``\\"`` pairs (64 KB took 29 s before)."""
    board = write_board(tmp_path)
    folder = tmp_path / "20261214_x"
    folder.mkdir()
    for n in (64 << 10, 1 << 20):
        probs = _check_text(folder, '"' + '\\"' * (n // 2), board)
        assert len(probs) == 1 and "not valid JSON" in probs[0].problem
    t = time.perf_counter()
    assert jsonlimits.nesting_depth('"' + '\\"' * (4 << 20) + "[" * 10) == 0  # 8 MiB, the size limit
    assert time.perf_counter() - t < _bound(8 * MIB)


@pytest.mark.parametrize("text,depth", [
    ("[]", 1), ("[[{}]]", 3), ('"[[["', 0), ('["]\\"]", [1]]', 2), ('"abc\\', 0), ('["a\\\\"[', 2),
    ("5", 0), ("]]][", 0), ("", 0), ('{"a": "{{{", "b": [[]]}', 3), ('"\\\\"[[', 2)])
def test_nesting_depth_ignores_strings(text, depth):
    assert jsonlimits.nesting_depth(text) == depth


def _shapes(n: int):
    """Pathological submission texts of about ``n`` bytes."""
    yield "escaped quotes", '"' + '\\"' * (n // 2)
    yield "open brackets", "[" * n
    yield "deep then flat", "[" * 31 + "1," * (n // 2) + "1" + "]" * 31
    yield "many keys", "{" + ",".join(f'"k{i}":1' for i in range(n // 10)) + "}"
    yield "duplicate keys", "{" + ",".join('"k":1' for _ in range(n // 6)) + "}"
    yield "NaN everywhere", "[" + ",".join("NaN" for _ in range(n // 4)) + "]"
    yield "overflowing floats", "[" + ",".join("1e999" for _ in range(n // 6)) + "]"
    yield "huge integer", "[" + "9" * min(n, 4000) + "]"
    yield "long board name", '{"board": "' + "a-" * (n // 2) + 'a"}'
    yield "long slug", '{"method": {"slug": "' + "a-" * (n // 2) + '!"}}'
    yield "many tasks", '{"results": {' + ",".join(f'"t{i}-v0":{{}}' for i in range(n // 12)) + "}}"
    yield "many bad task names", ('{"results": {' + ",".join(f'"T{i}":{{"x":1}}' for i in range(n // 14))
                                  + "}}")
    yield "many seeds", ('{"results": {"catmouse-grid-v0": {"seeds": {'
                         + ",".join(f'"{i}":{{"returns":[1]}}' for i in range(n // 24)) + "}}}}")
    yield "long returns", ('{"results": {"catmouse-grid-v0": {"seeds": {"0": {"returns": ['
                           + ",".join("1.5" for _ in range(n // 4)) + "]}}}}}")
    yield "returns of objects", ('{"results": {"catmouse-grid-v0": {"seeds": {"0": {"returns": ['
                                 + ",".join("{}" for _ in range(n // 3)) + "]}}}}}")


@pytest.mark.parametrize("n", [16 << 10, 256 << 10])
def test_pathological_shapes_are_bounded_and_reported(tmp_path, n):
    board = write_board(tmp_path)
    folder = tmp_path / "20261214_x"
    folder.mkdir()
    for name, text in _shapes(n):
        probs = _check_text(folder, text, board)
        assert probs, name
        assert len(probs) <= 300, (name, len(probs))  # summarised, not one line per defect


def test_mutated_submissions_never_crash(tmp_path):
    """300 seeded mutations of a valid submission's text: problems, never a traceback."""
    board = write_board(tmp_path)
    folder, sub = make_submission(tmp_path)
    assert validate_submission(folder, board) == []  # the one-time imports, outside the timed calls
    base = json.dumps(sub, indent=1)
    rng = random.Random(20261223)
    pieces = ['"', "\\", "\\u", "\\ud800", "[", "]", "{", "}", ",", ":", "NaN", "-Infinity", "1e309",
              "9" * 401, "1.7e308", "-1e308", "null", "true", "\x00", "\u2028", '"k":', "0.1", "-0"]
    for _ in range(300):
        text = base
        for _ in range(rng.randint(1, 4)):
            i, j = sorted(rng.randrange(len(text) + 1) for _ in range(2))
            op = rng.randrange(4)
            if op == 0:
                text = text[:i] + rng.choice(pieces) * rng.randint(1, 50) + text[i:]
            elif op == 1:
                text = text[:i] + text[j:]
            elif op == 2:
                text = text[:j] + text[i:j] * rng.randint(1, 4) + text[j:]
            else:  # a number replaced by a hostile one
                text = text.replace("0.3333333333333333", rng.choice(pieces[10:18]), 1)
        _check_text(folder, text, board)


# --- returns the task cannot pay -------------------------------------------------------------

@pytest.mark.parametrize("value", ["9" * 401, "-" + "9" * 401, "1.7e308", "-1.7e308", "300", "-100.5"])
def test_returns_outside_the_task_range_are_problems(tmp_path, value):
    board = write_board(tmp_path)
    folder, sub = make_submission(tmp_path)
    sub["results"]["catmouse-grid-v0"]["seeds"]["0"]["returns"][1] = "@RETURN@"
    write(folder, sub)
    raw = (folder / "submission.json").read_text()
    raw = raw.replace('"@RETURN@"', value, 1)  # seed 0's second return of catmouse-grid
    (folder / "submission.json").write_text(raw)
    probs = validate_submission(folder, board)
    # Numbers beyond what a double holds are stopped by the numeric gate while parsing
    # (swarm_bench.core.numbers); the others by the task's range.
    beyond = abs(float(value)) > 1e300
    assert_problem(probs, f'{G}.seeds["0"].returns[1]', "too large" if beyond else "what the task can pay")
    assert all(("too large" if beyond else "outside") in p.problem for p in probs if "returns" in p.where)
    _one_line(probs)


def test_build_refuses_unpayable_returns_without_a_traceback(tmp_path):
    board_path, subs, _ = F.standard_site(tmp_path)
    board = board_mod.load_board(board_path)
    bad = F.submission("huge", "Huge", F.seed_returns(1.0, 9))
    bad["results"]["catmouse-grid-v0"]["seeds"]["3"]["returns"][0] = 10 ** 400
    F.write_submission(subs, "20260105_huge", bad)
    with pytest.raises(ValueError, match=r"20260105_huge.*an integer of about 401 digits is too large.*"
                                         r'seeds\["3"\]\.returns\[0\]'):
        build.build(subs, tmp_path / "site", board)
    bad["results"]["catmouse-grid-v0"]["seeds"]["3"]["returns"][0] = 1.7e308
    F.write_submission(subs, "20260105_huge", bad)
    with pytest.raises(ValueError, match=r'1.7e\+308 is too large.*seeds\["3"\]\.returns\[0\]'):
        build.build(subs, tmp_path / "site", board)
    bad["results"]["catmouse-grid-v0"]["seeds"]["3"]["returns"][0] = 1.7e6  # a double, outside the range
    F.write_submission(subs, "20260105_huge", bad)
    with pytest.raises(ValueError, match=r"seed 3 return \[0\] 1.7e\+06 is outside"):
        build.build(subs, tmp_path / "site", board)


def test_every_registered_task_has_sound_return_bounds():
    """Every task has a rule; the committed baselines' 60,000 returns and the boards' random
    and reference scores lie inside the bounds the boards record."""
    from swarm_bench.registry import task_ids

    for tid in task_ids():
        lo, hi = bounds.task_return_range(tid)
        assert math.isfinite(lo) and math.isfinite(hi) and lo < 0 < hi, tid
    assert bounds.task_return_range("catmouse-grid-v0") == RANGES["catmouse-grid-v0"]
    assert bounds.task_return_range("catmouse-grid-v0", rules="paper-code") == (-100.0, 240.0)
    b = board_mod.load_board("swarm-300k")
    assert board_mod.check_installed_hashes(b) == []
    n = 0
    for folder in sorted(board_mod.submissions_dir().iterdir()):
        sub = json.loads((folder / "submission.json").read_text())
        for t in b.tasks:
            for entry in sub["results"][t.id]["seeds"].values():
                assert all(bounds.within(r, *t.return_range) for r in entry["returns"]), (folder.name, t.id)
                n += len(entry["returns"])
    assert n == 4 * 3 * 5 * 1000


def test_board_range_must_match_the_installed_task(tmp_path):
    assert write_board(tmp_path).task("catmouse-grid-v0").return_range == (-100.0, 120.0)
    path = tmp_path / "test-board.toml"
    good = path.read_text()
    path.write_text(good.replace("return_range = [-100.0, 120.0]", "return_range = [-100.0, 500.0]"))
    msgs = board_mod.check_installed_hashes(board_mod.load_board(path))
    assert len(msgs) == 1 and "catmouse-grid-v0 has return_range [-100.0, 500.0]" in msgs[0]
    for bad, match in (("return_range = 3", r"expected \[lowest, highest\]"),
                       ("return_range = [120.0, -100.0]", "must be below"),
                       ("return_range = [0.0, 120.0]", "outside the task's return_range")):
        path.write_text(good.replace("return_range = [-100.0, 120.0]", bad))
        with pytest.raises(ValueError, match=match):
            board_mod.load_board(path)


# --- content-addressed boards ------------------------------------------------------------------

def test_build_refuses_a_board_changed_without_a_version_bump(tmp_path):
    board_path, subs, _ = F.standard_site(tmp_path)
    out = tmp_path / "site"
    n, _ = build.build(subs, out, board_mod.load_board(board_path))
    assert n == 4
    original = board_path.read_text()
    for edit in (("reference = 80.0", "reference = 81.0"), ("random = -150.0", "random = -149.0"),
                 ("env_steps = 300000", "env_steps = 300001"),
                 ("episodes_per_seed = 20", "episodes_per_seed = 21")):
        board_path.write_text(original.replace(*edit, 1))
        changed = board_mod.load_board(board_path)
        with pytest.raises(ValueError, match=r"content changed since version 1 was recorded .*bump `version` "
                                             "to 2"):
            build.build(subs, out, changed)
    # The bump: version 2 and its digest recorded (the message names both).
    board_path.write_text(original.replace("reference = 80.0", "reference = 81.0", 1).replace(
        "version = 1\ndescription", "version = 2\ndescription", 1))
    with pytest.raises(ValueError, match="records no content digest for version 2") as exc:
        build.build(subs, out, board_mod.load_board(board_path))
    digest = board_mod.load_board(board_path).digest
    assert digest in str(exc.value)
    board_path.write_text(board_path.read_text() + f'[[versions]]\nversion = 2\ndigest = "{digest}"\n')
    assert build.build(subs, out, board_mod.load_board(board_path))[0] == 4
    # Going back to version 1's content under version 1 is refused once 2 is recorded.
    board_path.write_text(original + f'[[versions]]\nversion = 2\ndigest = "{digest}"\n')
    with pytest.raises(ValueError, match="a version never goes back"):
        build.build(subs, out, board_mod.load_board(board_path))
    # Comments, layout and pins are not content.
    board_path.write_text("# a comment\n" + original.replace("[[pinned]]", "\n\n[[pinned]]", 1))
    assert board_mod.load_board(board_path).digest == board_mod.load_board(
        F.write_board(tmp_path / "plain")).digest


def test_board_versions_table_is_checked(tmp_path):
    path = F.write_board(tmp_path)
    text = path.read_text()
    for extra, match in (('[[versions]]\nversion = 1\ndigest = "' + "0" * 64 + '"\n', "must increase"),
                         ("[[versions]]\nversion = 1\n", "missing key"),
                         ('[[versions]]\nversion = 0\ndigest = "ab"\n', "must be >= 1")):
        path.write_text(text + extra)
        with pytest.raises(ValueError, match=match):
            board_mod.load_board(path)


def test_real_boards_are_recorded():
    for name in board_mod.board_names():
        board_mod.check_digest(board_mod.load_board(name))


def test_validate_on_a_folder_without_submissions_fails(tmp_path, capsys):
    from swarm_bench.cli import main

    (tmp_path / "empty").mkdir()
    (tmp_path / "empty" / "notes.txt").write_text("no submission here")
    assert main(["leaderboard", "validate", str(tmp_path / "empty")]) == 2
    err = capsys.readouterr().err
    assert "holds no submission folder" in err and err.count("\n") == 1
