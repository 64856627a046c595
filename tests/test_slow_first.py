"""The suite's file order (tests/slow_first.py) and the CI's pytest options (no JAX: cheap)."""

from __future__ import annotations

import json
import random
import re
import tomllib
from pathlib import Path

import pytest
import slow_first

ROOT = Path(__file__).resolve().parents[1]


def test_order_is_longest_first_and_a_follower_starts_after_its_source():
    rng = random.Random(0)
    for _ in range(200):
        names = [f"test_{i}.py" for i in range(rng.randint(0, 12))]
        seconds = {f: rng.choice([0.0, 1.5, 7.0, rng.uniform(0, 900)]) for f in names}
        follows = {"test_3.py": "test_7.py"}
        got = slow_first.order(seconds, follows)
        assert sorted(got) == sorted(names)
        rest = [f for f in got if f != "test_3.py"]
        assert rest == sorted(rest, key=lambda f: (-seconds[f], f))
        if "test_3.py" in seconds and "test_7.py" in seconds:
            i, j = got.index("test_3.py"), got.index("test_7.py")
            # Right after its source when it would have started earlier, else where it was.
            assert i == j + 1 or (i > j and seconds["test_3.py"] <= seconds["test_7.py"])
        else:
            assert got == sorted(names, key=lambda f: (-seconds[f], f))


def test_whole_run_replaces_what_ran_and_drops_deleted_files():
    old = {"test_a.py": 10.0, "test_b.py": 20.0, "test_gone.py": 99.0}
    new = slow_first.updated(old, {"test_a.py": 30.0, "test_new.py": 5.0},
                             ["test_a.py", "test_b.py", "test_new.py"])
    assert new == {"test_a.py": 30.0, "test_b.py": 20.0, "test_new.py": 5.0}


def test_dump_round_trips_through_load(tmp_path):
    path = tmp_path / "durations.json"
    path.write_text(slow_first.dump({"test_a.py": 1.26, "test_b.py": 300.0}, workers=2))
    assert slow_first.load(path) == {"test_a.py": 1.3, "test_b.py": 300.0}
    assert list(json.loads(path.read_text())["seconds"]) == ["test_b.py", "test_a.py"]
    assert slow_first.load(tmp_path / "missing.json") == {}


@pytest.mark.parametrize("text", ["{", "[]", '{"format": "other", "seconds": {}}',
                                  '{"format": "swarm-bench-test-durations-v1", "seconds": {"a": -1}}',
                                  '{"format": "swarm-bench-test-durations-v1", "seconds": {"a": true}}'])
def test_a_malformed_durations_file_is_a_one_line_error_naming_the_fix(tmp_path, text):
    path = tmp_path / "durations.json"
    path.write_text(text)
    with pytest.raises(ValueError) as exc:
        slow_first.load(path)
    msg = str(exc.value)
    assert "\n" not in msg and str(path) in msg and "delete" in msg


def test_committed_durations_cover_only_existing_test_files():
    seconds = slow_first.load()
    assert seconds, "tests/durations.json is missing or empty"
    assert set(seconds) <= {p.name for p in (ROOT / "tests").glob("test_*.py")}


def test_ci_and_pyproject_print_the_same_number_of_slowest_items():
    """scripts/test.sh takes --durations from pyproject's addopts (one place), never its own."""
    addopts = tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["pytest"]["ini_options"]["addopts"]
    assert re.fullmatch(r".*--durations=\d+.*", addopts)
    script = (ROOT / "scripts" / "test.sh").read_text()
    command = [ln for ln in script.splitlines() if "-m pytest" in ln and not ln.lstrip().startswith("#")]
    assert len(command) == 1 and "--durations" not in command[0]
