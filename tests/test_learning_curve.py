"""learning_curve.png: evaluation interval over seeds, reference lines, legend outside, y-limits."""

from __future__ import annotations

import json

import matplotlib
import numpy as np
import pytest

import swarm_bench
from swarm_bench.baselines import curves


def _rows_and_history():
    rows = [{"env_steps": s, "team_return": [float(s) / 100, float(s) / 100 + 2]} for s in (100, 200, 300)]
    rows.append({"env_steps": 400, "team_return": [-1e6, None]})  # one diverged chunk
    history = []
    for step in (200, 400):
        for seed, offset in ((0, 0.0), (1, 4.0)):
            history.append({"step": step, "seed": seed,
                            "metrics": {"team_return": list(np.arange(5.0) + step / 100 + offset)}})
    return rows, history


def test_figure_shows_eval_iqm_and_interval_references_and_legend_outside():
    backend = matplotlib.rcParams["backend"]
    rows, history = _rows_and_history()
    fig = curves.learning_curve_figure(rows, history, {"random": -3.0, "greedy": 9.0}, "t")
    ax_e, ax_t = fig.axes[:2]
    line = next(ln for ln in ax_e.get_lines() if ln.get_gid() == "curve:evaluation")
    # Step 200: seed means 4 and 8 -> 6; step 400: 6 and 10 -> 8 (IQM of 2 seeds = mean).
    np.testing.assert_allclose(line.get_xdata(), [200, 400])
    np.testing.assert_allclose(line.get_ydata(), [6.0, 8.0])
    band = ax_e.collections[0].get_paths()[0].vertices[:, 1]
    assert band.min() < 6.0 and band.max() > 8.0  # the interval over seeds brackets the estimates
    refs = sorted(round(ln.get_ydata()[0], 6) for ln in ax_e.get_lines()
                  if ln.get_gid().startswith("reference:"))
    assert refs == [-3.0, 9.0]
    lo, hi = ax_e.get_ylim()
    assert lo < -3.0 and hi > 9.0 and ax_e.get_yscale() == "linear"  # data and references held
    # The training curve drops the chunk where seed 1 ended no episode (every point: 2 seeds).
    train = next(ln for ln in ax_t.get_lines() if ln.get_gid() == "curve:training")
    np.testing.assert_allclose(train.get_xdata(), [100, 200, 300])
    labels = [t.get_text() for t in fig.legends[0].get_texts()]
    assert labels == ["evaluation (2 seeds)", "training (2 seeds)", "greedy policy", "random policy"]
    assert len(fig.legends) == 1 and "IQM over seeds" in ax_e.get_ylabel()
    fig.canvas.draw()
    legend = fig.legends[0].get_window_extent()
    assert all(legend.y1 <= ax.get_window_extent().y0 for ax in (ax_e, ax_t))  # below the data
    assert matplotlib.rcParams["backend"] == backend


def _run_dir(path, algo, level, refs):
    path.mkdir()
    cfg = {"seeds": [0, 1], "algo": algo, "task_id": "catmouse-grid-v0", "task_config_hash": "abc"}
    (path / "config.json").write_text(json.dumps(cfg))
    rows = [{"step": st, "seed": s, "metrics": {"team_return": [level * st / 2_000_000 + s]}}
            for st in (1_000_000, 2_000_000) for s in (0, 1)]
    (path / "eval_history.jsonl").write_text("".join(json.dumps(r) + "\n" for r in rows))
    if refs:
        (path / curves.REFERENCE_FILE).write_text(json.dumps({"ident": {}, "team_return": refs}))
    return path


def test_curves_command_compares_runs_in_one_figure(tmp_path, capsys):
    import xml.etree.ElementTree as ET

    from swarm_bench.cli import main

    a = _run_dir(tmp_path / "a", "ippo", 10.0, {"random": -1.0, "greedy": 3.0})
    b = _run_dir(tmp_path / "b", "mappo", 20.0, None)
    assert main(["curves", str(a), str(b), "--out", str(tmp_path / "cmp.svg"), "--label", "IPPO",
                 "--label", "MAPPO"]) == 0
    assert "cmp.svg" in capsys.readouterr().out
    ids = [el.get("id") for el in ET.parse(tmp_path / "cmp.svg").getroot().iter() if el.get("id")]
    assert {"curve:IPPO", "curve:MAPPO", "reference:greedy", "reference:random"} <= set(ids)
    fig = curves.comparison_figure([a, b], ["IPPO", "MAPPO"], estimator="mean")
    line = next(ln for ln in fig.axes[0].get_lines() if ln.get_gid() == "curve:MAPPO")
    np.testing.assert_allclose(line.get_ydata(), [10.5, 20.5])  # mean of seeds 0 and 1
    fig.canvas.draw()
    assert {"1M", "2M"} <= {t.get_text() for t in fig.axes[0].get_xticklabels()}  # not 1000000
    assert main(["curves", str(a), str(a), "--out", str(tmp_path / "x.png")]) == 2
    assert "two runs have the label" in capsys.readouterr().err
    assert main(["curves", str(tmp_path), "--out", str(tmp_path / "x.png")]) == 2
    assert "is not a run directory" in capsys.readouterr().err


def test_y_limits_hold_every_value_and_outliers_go_symlog():
    from swarm_bench.figures.curves import Curve, Panel, outlier_linthresh, sample_efficiency_figure, y_limits

    vals = [np.r_[np.linspace(0, 10, 50), 1e9]]
    lo, hi = y_limits(vals, always=[-5.0])
    assert lo < -5.0 and hi >= 1e9                      # nothing clipped, the reference held
    assert outlier_linthresh(vals, always=[-5.0]) == 10.0  # the bulk stays linear
    assert outlier_linthresh([np.linspace(0, 10, 50)]) is None
    assert y_limits([np.array([np.nan])]) is None
    # A diverged evaluation (-1e6 among returns near 5) is drawn, on a symlog axis.
    per_seed = np.array([[4.0, 5, 6, 5, 6, 7, 6, -1e6], [5.0, 6, 7, 6, 7, 6, 7, -1e6]])
    fig = sample_efficiency_figure([Panel("t", [Curve("c", np.arange(1, 9) * 100, per_seed)])],
                                   estimator="mean", n_boot=50)
    ax = fig.axes[0]
    assert ax.get_yscale() == "symlog" and ax.get_ylim()[0] <= -1e6 and ax.get_ylim()[1] >= 7.0


def test_curves_of_two_tasks_get_a_panel_each_holding_every_curve(tmp_path):
    a = _run_dir(tmp_path / "a", "ippo", 10.0, {"random": -1.0, "greedy": 3.0})
    b = _run_dir(tmp_path / "b", "ippo", -4000.0, None)  # another task, another scale
    cfg = json.loads((b / "config.json").read_text())
    cfg.update(task_id="catmouse-swarm-v0", task_config_hash="x")
    (b / "config.json").write_text(json.dumps(cfg))
    fig = curves.comparison_figure([a, b], ["grid", "swarm"], estimator="mean")
    assert [ax.get_title() for ax in fig.axes] == ["catmouse-grid-v0", "catmouse-swarm-v0"]
    for ax, label in zip(fig.axes, ["grid", "swarm"], strict=True):
        (line,) = [ln for ln in ax.get_lines() if ln.get_gid().startswith("curve:")]
        assert line.get_gid() == f"curve:{label}"
        lo, hi = ax.get_ylim()
        assert lo <= line.get_ydata().min() and line.get_ydata().max() <= hi   # every point inside
    assert {ln.get_gid() for ln in fig.axes[0].get_lines()} >= {"reference:greedy", "reference:random"}
    assert not [ln for ln in fig.axes[1].get_lines() if ln.get_gid().startswith("reference:")]


def test_write_learning_curve_and_cached_reference_returns(tmp_path, monkeypatch):
    rows, history = _rows_and_history()
    path = curves.write_learning_curve(tmp_path, rows, history, {"random": 1.0}, "title")
    assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    env = swarm_bench.make("catmouse-grid-v0", max_steps=5)
    cfg = {"task_config_hash": env.config_hash, "eval_seed": 0, "eval_episodes": 4}
    refs = curves.reference_returns(tmp_path, cfg, env)
    assert set(refs) == {"random", "greedy"}
    assert all(np.isfinite(v) for v in refs.values())
    stored = json.loads((tmp_path / curves.REFERENCE_FILE).read_text())
    assert stored["team_return"] == pytest.approx(refs)

    def boom(*a, **k):
        raise AssertionError("recomputed although cached")

    monkeypatch.setattr(swarm_bench.evaluation, "make_evaluator", boom)
    assert curves.reference_returns(tmp_path, cfg, env) == refs
    with pytest.raises(AssertionError, match="recomputed"):  # another key set: recomputed
        curves.reference_returns(tmp_path, {**cfg, "eval_seed": 1}, env)
    # A cache written by an older reference policy is recomputed, never reused.
    monkeypatch.setattr(curves, "REFERENCE_VERSION", curves.REFERENCE_VERSION + 1)
    with pytest.raises(AssertionError, match="recomputed"):
        curves.reference_returns(tmp_path, cfg, env)
    assert curves.reference_returns(tmp_path, {**cfg, "eval_episodes": 0}, env) == {}


def test_reference_line_puts_the_run_beside_greedy_and_random(tmp_path):
    # The Quickstart's case: most episodes catch nothing, so the IQM sits at the no-catch
    # return (-40) while the mean (what the references are) is -34.3.
    summary = {"team_return": {"mean": -34.3, "ci95": [-35.7, -32.75], "iqm": -38.8,
                               "iqm_ci95": [-40, -37.5]}}
    (tmp_path / "eval.json").write_text(json.dumps({"summary": summary, "metadata": {"eval_seed": 3}}))
    assert curves.reference_line(tmp_path) is None  # no references cached yet
    ident = {"task_config_hash": "h", "eval_seed": 3, "episodes": 100}
    (tmp_path / curves.REFERENCE_FILE).write_text(
        json.dumps({"ident": ident, "team_return": {"greedy": -29.7, "random": -40.0}}))
    line = curves.reference_line(tmp_path)
    assert line == ("team return -34.3 mean [-35.7, -32.75] (IQM -38.8); scripted means on evaluation "
                    "key set 3 (100 episodes): greedy -29.7, random -40: below greedy")
    for ci, verdict in (([-29.0, -28.0], "beats greedy"), ([-31.0, -29.0], "level with greedy")):
        better = {"summary": {"team_return": {**summary["team_return"], "ci95": ci}},
                  "metadata": {"eval_seed": 3}}
        assert curves.reference_line(tmp_path, better).endswith(verdict)
    # Another key set's evaluation is not put beside them.
    other = {"summary": summary, "metadata": {"eval_seed": 4}}
    assert curves.reference_line(tmp_path, other) is None
