"""Regenerate the figures of docs/gallery.md (and the README GIF) in one command.

    python scripts/gallery.py                      # trains experiments/quick.toml into runs/quick first
    python scripts/gallery.py --runs runs/quick    # reuse (or resume) that experiment directory

Writes docs/img/gallery/*.png and *.svg and docs/img/catmouse-continuous.gif:

- the quick-look experiment (experiments/quick.toml, 2 seeds, about 5 minutes on a 2-core
  CPU; skipped when done): its report's panel grid and aggregate figures, one run's
  learning curve, and two runs compared (``swarm-bench curves``);
- paper-style stills of a greedy episode of catmouse-continuous-v1 and catmouse-grid;
- the README GIF: a greedy episode of catmouse-continuous at 720 x 480 pixels.
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
OUT = ROOT / "docs" / "img" / "gallery"
GIF = ROOT / "docs" / "img" / "catmouse-continuous.gif"


def _experiment(runs: Path) -> dict[str, Path]:
    from swarm_bench.experiments import load_plan
    from swarm_bench.experiments.report import write_report
    from swarm_bench.experiments.runner import run_dir_of, run_plan

    plan = load_plan(ROOT / "experiments" / "quick.toml")
    run_plan(plan, runs, progress=False)
    write_report(runs)
    fig = runs / "report" / "figures"
    for what in ("curves", "aggregate"):
        for ext in ("png", "svg"):
            shutil.copyfile(fig / f"agents-{what}.{ext}", OUT / f"experiment-{what}.{ext}")
    by = {(c.algo, c.variant): run_dir_of(runs, c.run_id) for c in plan.cells}
    return {"ippo": by[("ippo", "2 agents")], "mappo": by[("mappo", "2 agents")]}


def _run_figures(run: dict[str, Path]) -> None:
    from swarm_bench.baselines.curves import comparison_figure, learning_curve_figure
    from swarm_bench.figures.style import save_figure

    d = run["ippo"]
    read = lambda name: [json.loads(x) for x in (d / name).read_text().splitlines() if x.strip()]  # noqa: E731
    refs = json.loads((d / "reference_returns.json").read_text())["team_return"]
    fig = learning_curve_figure(read("metrics.jsonl"), read("eval_history.jsonl"), refs,
                                "catmouse-grid-v0 ippo, 2 cats (quick look)")
    save_figure(fig, OUT / "learning-curve", ("png", "svg"))
    fig = comparison_figure([run["ippo"], run["mappo"]], ["IPPO", "MAPPO"],
                            title="catmouse-grid-v0, 2 cats: IPPO vs MAPPO (quick look)")
    save_figure(fig, OUT / "compare", ("png", "svg"))


def _stills_and_gif() -> None:
    import swarm_bench
    from swarm_bench.policies import make_policy
    from swarm_bench.rendering.episodes import render_episodes

    for task, name, steps in (("catmouse-continuous-v1", "still-continuous", 90),
                              ("catmouse-grid", "still-grid", 30)):
        env = swarm_bench.make(task, comm_radius=1.5 if "continuous" in task else 1)
        for ext in ("png", "svg"):
            render_episodes(env, make_policy("greedy", env), None, str(OUT / f"{name}.{ext}"), seed=1,
                            max_steps=steps)
    env = swarm_bench.make("catmouse-continuous")
    info = render_episodes(env, make_policy("greedy", env), None, str(GIF), seed=0, size=480, fps=12,
                           max_steps=120)
    print(f"README GIF: {info['frames']} frames, {GIF.stat().st_size / 1e6:.2f} MB")


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--runs", default=str(ROOT / "runs" / "quick"), help="experiment directory of quick.toml")
    args = p.parse_args(argv)
    os.makedirs(OUT, exist_ok=True)
    runs = _experiment(Path(args.runs))
    _run_figures(runs)
    _stills_and_gif()
    print(f"gallery: {OUT}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
