"""The board and the tree agree (issue 33): pins are covered by the board's integrity check,
validate/verify check the board's digests and installed tasks as build does, and board names
resolve by one rule.

Generated cases (seeded): one hex digit of a pin changed, a pin removed, a byte appended to a
pinned submission.json; each must make ``build`` refuse (exit status, not a note) and
``validate`` report the board.
"""

from __future__ import annotations

import random
import re
import shutil
from pathlib import Path

import leaderboard_fixtures as F
import pytest

from swarm_bench.leaderboard import board as board_mod
from swarm_bench.leaderboard import build
from swarm_bench.leaderboard.validate import validate_submission

ROOT = Path(__file__).resolve().parent.parent
SEED = 3434


def _flip_hex(text: str, rng: random.Random) -> str:
    pins = [m for m in re.finditer(r'submission_sha256 = "([0-9a-f]{64})"', text)]
    m = rng.choice(pins)
    i = m.start(1) + rng.randrange(64)
    return text[:i] + ("0" if text[i] != "0" else "1") + text[i + 1:]


def _drop_pin(text: str, rng: random.Random) -> str:
    blocks = text.split("[[pinned]]")
    k = rng.randrange(1, len(blocks))
    head, _, rest = blocks[k].partition("\n[[")  # the pin table runs to the next table
    blocks[k] = "[[" + rest if rest else ""
    return "[[pinned]]".join(blocks[:k]) + ("\n" if k > 1 else "") + "[[pinned]]".join(blocks[k:])


@pytest.mark.parametrize("case", range(6))
def test_changed_or_removed_pins_and_edited_pinned_files_fail_the_build(tmp_path, case):
    rng = random.Random(SEED + case)
    board_path, subs, _ = F.standard_site(tmp_path)
    text = board_path.read_text()
    kind = case % 3
    if kind == 0:
        board_path.write_text(_flip_hex(text, rng))
        want = "pins_digest"
    elif kind == 1:
        new = _drop_pin(text, rng)
        assert new.count("[[pinned]]") == text.count("[[pinned]]") - 1
        board_path.write_text(new)
        want = "pins_digest"
    else:
        folder = rng.choice(sorted(p for p in subs.iterdir()))
        (folder / "submission.json").write_bytes((folder / "submission.json").read_bytes() + b"\n")
        want = f"{folder.name}: pinned as"
    board = board_mod.load_board(board_path)
    with pytest.raises(ValueError, match=want):
        build.build(subs, tmp_path / "site", board)
    assert not (tmp_path / "site").exists()  # nothing half-written
    if kind < 2:  # validate and verify see the same board problem as build
        probs = validate_submission(next(iter(sorted(subs.iterdir()))), board, trust=False)
        assert any(p.where == "$.board" and "pins_digest" in p.problem for p in probs), probs


def test_the_real_boards_record_their_pins():
    for name in board_mod.board_names():
        b = board_mod.load_board(name)
        board_mod.check_digest(b)  # content and pins
        assert b.pins_recorded == board_mod.pins_digest(b.pins) or (not b.pins and b.pins_recorded is None)


def test_board_names_resolve_by_one_rule_and_a_differing_copy_is_named(tmp_path):
    """build resolves a board name where validate does (the running swarm-bench's own boards),
    not beside the submissions; a differing board file there is named in a note."""
    work = tmp_path / "leaderboard"
    shutil.copytree(ROOT / "leaderboard" / "submissions", work / "submissions")
    (work / "boards").mkdir()
    real = board_mod.load_board("swarm-300k")
    edited = Path(real.source).read_text().replace("reference = ", "reference = 1", 1)
    (work / "boards" / "swarm-300k.toml").write_text(edited)
    used, _, n, notes = build.build_site(work / "submissions", tmp_path / "site", "swarm-300k")
    assert used.source == real.source and used.digest == real.digest and n == 4
    assert any("differs from the board used" in note for note in notes), notes
    assert board_mod.boards_dir() == Path(real.source).parent


def test_entries_say_whether_their_env_steps_were_retrained(tmp_path):
    """Without --retrain nothing checks the claimed env_steps: the board says which entries the
    maintainers re-trained (a pinned record with retrain true and every task inside its interval)."""
    import hashlib
    import json

    subs = tmp_path / "subs"
    obj = F.submission("r", "R", F.seed_returns(0.5, 1))
    folder = F.write_submission(subs, "20260101_r", obj)
    raw = (folder / "submission.json").read_bytes()
    rec = {"format": "swarm-bench-verification-v1", "submission_sha256": hashlib.sha256(raw).hexdigest(),
           "status": "verified", "retrain": True, "flags": [],
           "tasks": {t: {"retrain": {"mean": 1.0, "within_claimed_interval": True}} for t, _, _ in F.TASKS}}
    (folder / "verification.json").write_text(json.dumps(rec))
    other = F.write_submission(subs, "20260102_c", F.submission("c", "C", F.seed_returns(0.6, 2)),
                               verification_status="verified")
    board = F.load_test_board(tmp_path, (F.pin_of(folder, "verified"), F.pin_of(other, "verified")))
    build.build(subs, tmp_path / "site", board)
    data = json.loads((tmp_path / "site" / "leaderboard.json").read_text())
    checked = {e["folder"]: e["env_steps_checked"] for e in data["entries"]}
    assert checked == {"20260101_r": "retrained", "20260102_c": "claimed"}
    md = (tmp_path / "site" / "leaderboard.md").read_text()
    assert "(retrained)" in md and "(claimed)" in md
