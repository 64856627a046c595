"""benchmarks.swarm (issue 32): the exponent of a single size is null, not NaN (a NaN made the
JSON writer refuse the run's file after it ran), rows are written as they are measured, and
the stage profile lists every stage of catmouse-swarm's step. Tiny swarms only."""

from __future__ import annotations

import json

import pytest

from swarm_bench.benchmarks import swarm as sw


def test_fit_exponent_slope_and_single_size():
    assert sw.fit_exponent([64], [0.1]) is None
    assert sw.fit_exponent([64, 64], [0.1, 0.2]) is None          # one distinct size: no slope
    sizes = [16, 64, 256]
    assert sw.fit_exponent(sizes, [3e-6 * n ** 0.94 for n in sizes]) == pytest.approx(0.94, abs=1e-9)


def test_steps_for_one_size_writes_null_exponent(tmp_path, capsys):
    out = tmp_path / "steps.json"
    sw.main(["steps", "--sizes", "8", "--batch", "1", "--steps", "2", "--repeats", "1", "--out", str(out)])
    data = json.loads(out.read_text())
    assert data["exponent"] is None and [r["n_cats"] for r in data["rows"]] == [8]
    assert data["rows"][0]["agent_steps_per_s"] > 0
    assert "no exponent" in capsys.readouterr().out


def test_profile_lists_every_stage_of_the_step():
    """The profile's stages are the issue's list (timing them compiles nine programs: run by hand,
    ``python -m swarm_bench.benchmarks.swarm profile``; numbers in docs/performance.md)."""
    import swarm_bench

    names = list(sw._swarm_stages(swarm_bench.make("catmouse-swarm", n_cats=8, n_mice=4)))
    for part in ("cell grid build", "neighbour gather", "observation", "catches", "components", "mice",
                 "physics", "full step"):
        assert any(part in n for n in names), part
    assert names[-1].startswith("full step")
