"""A practice build shows the user their own entry, with an honest interval (issue 34).

The practice board pins nothing, so no entry is ranked: the plots used to say only "no entries
yet", and a seed set that scores alike was printed as the interval [1.283, 1.283].
"""

from __future__ import annotations

import csv
import io
import json

import leaderboard_fixtures as F

from swarm_bench.leaderboard import build, plots, render


def _alike(n_seeds: int) -> dict:
    """Per-task returns where every seed scores the same (zero-width bootstrap intervals)."""
    one = F.seed_returns(0.7, 1, n_seeds=1)
    return {t: {str(k): list(seeds["0"]) for k in range(n_seeds)} for t, seeds in one.items()}


def test_a_board_without_pins_plots_and_lists_the_users_entry(tmp_path):
    board = F.load_test_board(tmp_path)
    subs = tmp_path / "subs"
    F.write_submission(subs, "20261222_mine", F.submission("mine", "My run", _alike(5)))
    F.write_submission(subs, "20261222_spread", F.submission("spread", "Spread", F.seed_returns(0.5, 2)))
    n, _ = build.build(subs, tmp_path / "out", board)
    assert n == 2
    out = tmp_path / "out"
    empty = plots.plot_aggregate(board.name, [])
    assert (out / "aggregate_iqm.png").read_bytes() != empty  # the entries are drawn, not "no entries yet"
    assert (out / "performance_profiles.png").read_bytes() != plots.plot_profiles(board.name, [], [])
    md = (out / "leaderboard.md").read_text()
    mine = next(line for line in md.splitlines() if "My run" in line)
    assert "(no interval: 5 seeds scored alike)" in mine
    spread = next(line for line in md.splitlines() if "Spread" in line)
    assert "no interval" not in spread and "[" in spread
    data = json.loads((out / "leaderboard.json").read_text())
    ci = {e["folder"]: e["aggregate"]["ci"] for e in data["unverified"]}
    assert ci["20261222_mine"][0] == ci["20261222_mine"][1]  # the data keep the numbers; the tables say it
    assert ci["20261222_spread"][0] < ci["20261222_spread"][1]
    html = (out / "index.html").read_text()
    assert "no interval: 5 seeds scored alike" in html
    rows = list(csv.reader(io.StringIO((out / "leaderboard.csv").read_text())))
    assert len(rows) == 3


def test_no_interval_wording():
    assert render.no_interval([1.0, 2.0], 3) is None
    assert render.no_interval([1.283, 1.283], 1) == "no interval: 1 seed gives none"
    assert render.fmt_ci(1.2834, [1.2834, 1.2834], 2) == "1.283 (no interval: 2 seeds scored alike)"
    assert render.fmt_ci(1.0, [0.5, 1.5], 2) == "1.000 [0.500, 1.500]"
    assert plots.entry_label({"rank": None, "method": {"name": "Mine"}}) == "unverified: Mine"
    assert plots.entry_label({"rank": 2, "method": {"name": "IPPO"}}) == "2. IPPO"
