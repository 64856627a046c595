"""Paper figures read back from their files: curves, experiment panel grids, aggregates.

Everything here is drawn from small synthetic run directories (no training), so the
file stays fast; the trained path is covered by test_experiments' driver test.
"""

from __future__ import annotations

import json
import struct
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pytest

from swarm_bench import stats
from swarm_bench.experiments import load_plan
from swarm_bench.experiments.report import write_report
from swarm_bench.experiments.runner import DONE_NAME, run_dir_of, write_plan
from swarm_bench.figures import Curve, Panel, curve_band, human_number, sample_efficiency_figure, save_figure

SVG = "{http://www.w3.org/2000/svg}"


def png_size(path: Path) -> tuple[int, int]:
    """(width, height) from a PNG's IHDR chunk."""
    data = path.read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n", path
    return struct.unpack(">II", data[16:24])


def svg_ids(path: Path) -> list[str]:
    """Every ``id`` in an SVG (matplotlib writes an artist's gid as its group's id)."""
    root = ET.parse(path).getroot()  # raises on malformed XML
    assert root.tag == f"{SVG}svg"
    return [el.get("id") for el in root.iter() if el.get("id")]


def count(ids: list[str], prefix: str) -> int:
    return sum(i.startswith(prefix) for i in ids)


@pytest.mark.parametrize("x,text", [(0, "0"), (500, "500"), (50_000, "50k"), (1_000_000, "1M"),
                                    (1_500_000, "1.5M"), (12_000_000, "12M"), (2.5e9, "2.5B"),
                                    (-20_000, "-20k"), (0.25, "0.25")])
def test_tick_labels_read_like_people_write_them(x, text):
    assert human_number(x) == text


def test_curve_band_is_the_iqm_or_mean_over_seeds_and_drops_incomplete_steps():
    rng = np.random.default_rng(0)
    vals = rng.normal(size=(6, 4))
    vals[2, 1] = np.nan  # one seed lacks step 1: the step is left out, not averaged over 5
    band = curve_band(vals, "iqm", n_boot=500)
    assert band["keep"].tolist() == [True, False, True, True]
    kept = vals[:, band["keep"]]
    np.testing.assert_allclose(band["mid"], stats.iqm(kept, axis=0))
    r = stats.aggregate_iqm_ci(kept, n_boot=500, seed=0)
    np.testing.assert_allclose(np.c_[band["lo"], band["hi"]], r["task_ci"])
    mean = curve_band(vals, "mean", n_boot=500)
    np.testing.assert_allclose(mean["mid"], kept.mean(0))
    assert np.all(mean["lo"] <= mean["mid"]) and np.all(mean["mid"] <= mean["hi"])
    assert np.all(mean["hi"] - mean["lo"] > 0)
    one = curve_band(vals[:1], "iqm")  # one seed: no interval over seeds
    np.testing.assert_array_equal(one["lo"], one["hi"])
    with pytest.raises(ValueError, match="unknown estimator 'median'"):
        curve_band(vals, "median")


def _panels():
    steps = np.array([0, 25_000, 50_000, 100_000])
    a = Curve("ippo", steps, np.array([[0, 1, 2, 3], [1, 2, 3, 4.0]]))
    b = Curve("mappo", steps, np.array([[0, 2, 4, 5], [0, 1, 3, 6], [1, 1, 2, 2.0]]))
    return [Panel("2 agents", [a, b], {"greedy": 4.5, "random": -1.0}),
            Panel("3 agents", [b], {"greedy": 3.0, "random": 0.0}),
            Panel("4 agents", [a], {})]


def test_one_figure_many_panels_one_legend_with_seed_counts(tmp_path):
    fig = sample_efficiency_figure(_panels(), title="t", ncols=2)
    assert len(fig.axes) == 3 and len(fig.legends) == 1  # the empty 4th grid cell is removed
    labels = [t.get_text() for t in fig.legends[0].get_texts()]
    assert labels == ["ippo (2 seeds)", "mappo (3 seeds)", "greedy policy", "random policy"]
    ax = fig.axes[0]
    assert [t.get_text() for t in ax.get_xticklabels() if t.get_text()][-1] in ("100k", "125k")
    assert "IQM over seeds, 95% CI" in ax.get_ylabel()
    fig.canvas.draw()
    legend = fig.legends[0].get_window_extent()
    assert all(legend.y1 <= a.get_window_extent().y0 for a in fig.axes)  # below every panel
    paths = save_figure(fig, tmp_path / "fig")
    assert [p.suffix for p in paths] == [".png", ".svg", ".pdf"]
    w, h = png_size(tmp_path / "fig.png")
    assert 1200 <= w <= 1600 and 900 <= h <= 1300, (w, h)  # 2 x 3.2 in + margins at 200 dpi
    ids = svg_ids(tmp_path / "fig.svg")
    assert count(ids, "curve:ippo") == 2 and count(ids, "curve:mappo") == 2
    assert count(ids, "band:") == 4 and count(ids, "reference:") == 4
    assert (tmp_path / "fig.pdf").read_bytes()[:5] == b"%PDF-"
    # Deterministic bytes: no dates or versions in the files (two fresh figures, same data).
    one = save_figure(sample_efficiency_figure(_panels(), title="t", ncols=2), tmp_path / "one")
    two = save_figure(sample_efficiency_figure(_panels(), title="t", ncols=2), tmp_path / "two")
    for p, q in zip(one, two, strict=True):
        assert p.read_bytes() == q.read_bytes(), p.suffix
    with pytest.raises(ValueError, match=r"must end in \.png, \.svg, \.pdf"):
        save_figure(fig, tmp_path / "fig.jpg")


# --------------------------------------------------------------------------- experiment report
GRID = """
format = "swarm-bench-experiment-v1"
title = "synthetic"
seeds = 3
env_steps = 300
eval_episodes = 4
eval_every = 100
tasks = ["catmouse-grid"]
rules = ["swarm"]
algorithms = ["ippo", "mappo"]
[aliases.catmouse-grid]
agents = "n_cats"
[[experiment]]
name = "agents"
title = "Number of agents"
base = { grid_size = 4 }
variants = [{ agents = 2 }, { agents = 3 }]
labels = ["2 agents", "3 agents"]
[[claim]]
text = "mappo beats ippo"
x = { algo = "mappo" }
y = { algo = "ippo" }
"""


def _fake_run(d: Path, rid: str, seeds: list[int], level: float, timing: list[dict]) -> None:
    """A finished run directory: evaluations at 100, 200, 300 steps rising to ``level``."""
    d.mkdir(parents=True)
    (d / "config.json").write_text(json.dumps({"seeds": seeds, "algo": rid.split("-")[3]}))
    rows = []
    for step in (100, 200, 300):
        for s in seeds:
            ret = [level * step / 300 + s + e * 0.1 for e in range(4)]
            rows.append({"step": step, "seed": s, "metrics": {"team_return": ret}})
    (d / "eval_history.jsonl").write_text("".join(json.dumps(r) + "\n" for r in rows))
    episodes = {"update": 1, "team_return": [[level]] * len(seeds)}
    (d / "train_episodes.jsonl").write_text(json.dumps(episodes) + "\n")
    (d / "reference_returns.json").write_text(json.dumps({"ident": {}, "team_return": {"random": 0.0,
                                                                                        "greedy": 10.0}}))
    (d / "timing.jsonl").write_text("".join(json.dumps(t) + "\n" for t in timing))
    (d / DONE_NAME).write_text(json.dumps({"run_id": rid}))


def test_report_draws_the_panel_grid_and_the_aggregates_as_png_svg_pdf(tmp_path):
    (tmp_path / "e.toml").write_text(GRID)
    plan = load_plan(tmp_path / "e.toml")
    out = tmp_path / "out"
    write_plan(out, plan)
    several = {"wall_s": 10.0, "chunks": 3, "first_chunk_s": 6.0, "steady_chunk_s": 1.0, "compile_s": 5.0,
               "train_s": 3.0, "eval_s": 1.0, "checkpoint_s": 0.1}
    single = {"wall_s": 8.0, "chunks": 1, "first_chunk_s": 7.0, "steady_chunk_s": None, "compile_s": None,
              "train_s": 7.0, "eval_s": 0.5, "checkpoint_s": 0.1}
    levels = {("ippo", "2 agents"): 4.0, ("mappo", "2 agents"): 8.0, ("ippo", "3 agents"): 5.0,
              ("mappo", "3 agents"): 9.0}
    for i, c in enumerate(plan.cells):
        _fake_run(run_dir_of(out, c.run_id), c.run_id, list(c.seeds), levels[(c.algo, c.variant)],
                  [several if i else single])
    md = write_report(out).read_text()
    fig = out / "report" / "figures"
    assert sorted(p.name for p in fig.iterdir()) == [f"agents-{w}.{x}" for w in ("aggregate", "curves")
                                                     for x in ("pdf", "png", "svg")]
    assert "![Number of agents: learning curves](figures/agents-curves.png)" in md
    ids = svg_ids(fig / "agents-curves.svg")
    assert count(ids, "curve:ippo") == 2 and count(ids, "curve:mappo") == 2  # one per panel
    assert count(ids, "band:") == 4 and count(ids, "reference:greedy") == 2
    w, h = png_size(fig / "agents-curves.png")
    assert w > 1000 and h > 500
    agg = svg_ids(fig / "agents-aggregate.svg")
    assert count(agg, "iqm:") == 2 and count(agg, "poi:ippo>mappo") == 1 and count(agg, "profile:") == 2
    assert (fig / "agents-aggregate.pdf").read_bytes()[:5] == b"%PDF-"
    summary = json.loads((out / "report" / "summary.json").read_text())
    a = summary["aggregates"]["agents"]
    assert a["settings"] == ["catmouse-grid-v0, swarm, 2 agents", "catmouse-grid-v0, swarm, 3 agents"]
    # Normalised by the references (0 = random, 1 = greedy = 10): recomputed here.
    final = {k: np.array([v + s + 0.15 for s in range(3)]) / 10 for k, v in levels.items()}
    ippo = np.stack([final[("ippo", "2 agents")], final[("ippo", "3 agents")]], 1)
    assert a["iqm"]["ippo"]["iqm"] == pytest.approx(stats.aggregate_iqm(ippo))
    assert a["poi"][0]["x"] == "ippo" and a["poi"][0]["p"] < 0.5  # mappo's seeds score higher
    # The time table: measured compile time, and the one-chunk session said apart, not as 0.
    assert "| 38.0 s | 15.0 s | 9.0 s |" in md
    assert "1 training session(s) ran a single chunk" in md and "(7.0 s, compile included)" in md
    assert summary["timing"]["compile_s"] == 15.0 and summary["timing"]["one_chunk_sessions"] == 1


def test_experiment_figures_share_one_y_scale_say_what_they_show_and_keep_points_off_the_edges():
    from swarm_bench.experiments.figures import aggregate_figure, aggregate_stats, experiment_curves_figure
    from swarm_bench.experiments.report import _setting_title

    fig = experiment_curves_figure(_panels(), 2, "t")
    lims = {ax.get_ylim() for ax in fig.axes}
    assert len(lims) == 1  # one y-scale for every setting of the experiment
    (lo, hi), = lims
    assert lo < -1.0 and hi > 6.0  # every curve, band and reference line of every panel inside
    own = sample_efficiency_figure(_panels(), ncols=2)  # panels of different tasks: each its own
    assert len({ax.get_ylim() for ax in own.axes}) == 3
    title = _setting_title("catmouse-grid-v0", "swarm", "2 agents")
    assert title == "2 agents\ncatmouse-grid-v0, swarm rules"  # not only "2 agents"
    # IPPO's IQM at exactly 0 and MAPPO's at 1 (the scripted policies' scores) stay off the edges.
    scores = {"ippo": np.zeros((3, 2)), "mappo": np.ones((3, 2))}
    agg = aggregate_stats(scores, n_boot=50)
    fig = aggregate_figure(agg, "t", 2, {"ippo": 3, "mappo": 1})
    ax_i, ax_p = fig.axes[:2]
    x0, x1 = ax_i.get_xlim()
    assert x0 < 0.0 and x1 > 1.0
    assert [t.get_text() for t in ax_i.get_yticklabels()] == ["ippo (3 seeds)", "mappo (1 seed)"]
    p0, p1 = ax_p.get_xlim()
    assert p0 < 0.0 and p1 > 1.0 and agg["poi"][0]["p"] == 0.0


def test_leaderboard_plots_are_drawn_in_the_shared_paper_style():
    import matplotlib

    from swarm_bench.figures.style import PAPER_RC
    from swarm_bench.leaderboard import plots

    seen = {}
    plots._render(lambda fig: seen.update({k: matplotlib.rcParams[k] for k in PAPER_RC}), 2.0, 2.0)
    assert seen == {k: matplotlib.rcParams.validate[k](v) for k, v in PAPER_RC.items()}
    entry = {"rank": 1, "tier": "baseline", "method": {"name": "IPPO"},
             "aggregate": {"iqm": 0.4, "ci": [0.2, 0.6]}}
    png = plots.plot_aggregate("swarm-300k", [entry])
    assert png[:8] == b"\x89PNG\r\n\x1a\n" and png == plots.plot_aggregate("swarm-300k", [entry])
