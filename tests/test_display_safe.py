"""Names are safe to show (issue 33): no invisible or bidirectional control character in any
submitted text reaches the board's Markdown, HTML or CSV.

A seeded generator puts one character of the class (controls, zero-width and joiner
characters, the byte-order mark, every bidirectional control, line and paragraph separators,
odd spaces, private-use code points) into a random string of a valid submission, as a
value or as a key. ``validate`` must refuse it at that path, naming the code point, and
``build``'s parser must refuse the file; ordinary non-ASCII text (accents, CJK) still passes.
"""

from __future__ import annotations

import json
import random

import pytest
from test_leaderboard_validate import make_submission, write_board

from swarm_bench.leaderboard.jsonparse import parse_json_bytes, unsafe_char

SEED = 20261222
UNSAFE = ([chr(c) for c in range(0x00, 0x20) if chr(c) not in "\t\n"] + ["\x7f", "\x85", "\xa0", "\xad"]
          + ["\u200b", "\u200c", "\u200d", "\u2060", "\ufeff", "\u2028", "\u2029", "\u3000", "\ue000"]
          + [chr(c) for c in range(0x202A, 0x202F)] + [chr(c) for c in range(0x2066, 0x206A)]
          + ["\u061c", "\u200e", "\u200f"])


def _strings(obj, path=()):
    """Every (path, string value) of a JSON object."""
    if isinstance(obj, dict):
        for k, v in obj.items():
            yield from _strings(v, (*path, k))
    elif isinstance(obj, list):
        for i, v in enumerate(obj):
            yield from _strings(v, (*path, i))
    elif isinstance(obj, str):
        yield path, obj


def _set(obj, path, value):
    for p in path[:-1]:
        obj = obj[p]
    obj[path[-1]] = value


@pytest.mark.parametrize("ch", UNSAFE)
def test_every_character_of_the_class_is_found(ch):
    assert unsafe_char(f"name{ch}") == ch
    assert unsafe_char(f"a{ch}b{ch}") == ch


def test_visible_text_passes():
    for s in ["IPPO with Belief", "Zoë Müller", "猫と鼠", "tabs\tand\nnewlines", "a-b_c (d) [e] 1.5e-3"]:
        assert unsafe_char(s) is None


def test_generated_hostile_texts_are_refused_at_their_path(tmp_path):
    from swarm_bench.leaderboard.validate import validate_submission

    board = write_board(tmp_path)
    rng = random.Random(SEED)
    for i in range(12):
        root = tmp_path / str(i)
        root.mkdir()
        folder, _ = make_submission(root)
        path = folder / "submission.json"
        obj = json.loads(path.read_text())
        ch = rng.choice(UNSAFE)
        fields = [(p, s) for p, s in _strings(obj) if p and isinstance(p[-1], str)]
        where, text = rng.choice(fields)
        if i % 3 == 2:  # as a key of the object holding it
            parent = obj
            for p in where[:-1]:
                parent = parent[p]
            parent[f"x{ch}y"] = "v"
        else:
            k = rng.randrange(len(text) + 1)
            _set(obj, where, text[:k] + ch + text[k:])
        data = json.dumps(obj).encode()  # escaped as \\uXXXX in the file, as a crafted file would be
        path.write_bytes(data)
        probs = validate_submission(folder, board)
        hits = [p for p in probs if f"U+{ord(ch):04X}" in p.problem]
        assert hits, (ch, where, [p.problem for p in probs])
        assert where[-1] in hits[0].where or "(a key)" in hits[0].where
        with pytest.raises(ValueError, match=f"U\\+{ord(ch):04X}"):
            parse_json_bytes(data, "submission.json")


def test_many_bad_texts_are_counted_not_listed():
    from swarm_bench.leaderboard.jsonparse import MAX_LISTED_NUMBER_PROBLEMS, parse_json_strict
    from swarm_bench.leaderboard.problems import Problems

    n = MAX_LISTED_NUMBER_PROBLEMS + 30
    probs = Problems()
    ok, _ = parse_json_strict(json.dumps({"names": ["a\u202eb"] * n}).encode(), "s.json", probs)
    assert ok
    listed = [p for p in probs if "U+202E" in p.problem]
    assert len(listed) == MAX_LISTED_NUMBER_PROBLEMS
    assert any("... and 30 more texts" in p.problem for p in probs)
