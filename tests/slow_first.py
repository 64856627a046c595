"""The order test files start in, from the durations of the last whole run of the suite.

``scripts/test.sh`` runs pytest-xdist with ``--dist loadfile``: a file is one unit of work and
the workers take files in collection order, so a slow file collected last keeps one worker busy
alone at the end. Starting the longest files first (longest-processing-time order) lets both
workers finish together. The seconds each file took (setup + call + teardown of all its items,
wall clock) in the last whole run are kept in ``tests/durations.json``; ``tests/conftest.py``
sorts by them and rewrites the file at the end of every whole run (every test file collected,
no ``-k``/``-m``, every item run to its teardown), so the order follows the suite without
hand edits. Commit the rewritten file with the change that moved the numbers.
"""

from __future__ import annotations

import json
from collections.abc import Iterable, Mapping
from pathlib import Path

#: The committed durations of the last whole run.
PATH = Path(__file__).with_name("durations.json")
FORMAT = "swarm-bench-test-durations-v1"
#: Files that load programs another file compiles (through the run's persistent compilation
#: cache): each starts right after the file it reads from, not before it.
FOLLOWS = {"test_pettingzoo.py": "test_gymnasium.py"}


def load(path: Path = PATH) -> dict[str, float]:
    """``{test file name: seconds}`` from ``path``; ``{}`` when it does not exist.

    A malformed file raises ``ValueError`` naming it and the fix."""
    if not path.exists():
        return {}
    fix = f"delete {path} (the next whole test run writes it again)"
    try:
        data = json.loads(path.read_text())
    except (OSError, ValueError) as e:
        raise ValueError(f"{path}: not readable JSON ({e}); {fix}") from None
    seconds = data.get("seconds") if isinstance(data, dict) else None
    if (not isinstance(data, dict) or data.get("format") != FORMAT or not isinstance(seconds, dict)
            or not all(isinstance(k, str) and isinstance(v, (int, float)) and not isinstance(v, bool)
                       and v >= 0 for k, v in seconds.items())):
        raise ValueError(f"{path}: not a {FORMAT} file with non-negative 'seconds' per test file; {fix}")
    return {k: float(v) for k, v in seconds.items()}


def order(seconds: Mapping[str, float], follows: Mapping[str, str] = FOLLOWS) -> list[str]:
    """File names longest first (ties by name); a file of ``follows`` moves to just after the
    file it follows when it would otherwise start before it."""
    names = sorted(seconds, key=lambda f: (-seconds[f], f))
    for late, early in follows.items():
        if late in names and early in names and names.index(late) < names.index(early):
            names.remove(late)
            names.insert(names.index(early) + 1, late)
    return names


def updated(old: Mapping[str, float], ran: Mapping[str, float], present: Iterable[str]) -> dict[str, float]:
    """The durations to keep after a whole run: the files that ran take their new seconds,
    files that no longer exist are dropped, and an existing file that did not run (it has no
    items) keeps its old entry."""
    present = set(present)
    out = {f: s for f, s in old.items() if f in present}
    out.update(ran)
    return out


def dump(seconds: Mapping[str, float], workers: int) -> str:
    """The JSON text of ``tests/durations.json``: longest first, seconds to 0.1 s."""
    data = {
        "format": FORMAT,
        "about": "wall seconds per test file in the last whole pytest run (setup + call + teardown); "
                 "tests/conftest.py starts the longest first and rewrites this file after every "
                 "whole run (tests/slow_first.py); commit it with the change that moved the numbers",
        "workers": workers,
        "seconds": {f: round(seconds[f], 1) for f in order(seconds, {})},
    }
    return json.dumps(data, indent=1) + "\n"
