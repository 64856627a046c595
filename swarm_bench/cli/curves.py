"""``swarm-bench curves``: the evaluation curves of several runs in one figure.

::

    swarm-bench curves RUN_DIR [RUN_DIR ...] --out compare.pdf [--label NAME ...]
                       [--estimator iqm|mean] [--title TEXT]

One panel per task (runs of different tasks never share a y-axis), one curve per run
(IQM or mean over its seeds with the 95% bootstrap interval over seeds), greedy and
random reference lines where a panel's runs share a task configuration; the y-limits
hold every curve. ``--out`` ending in .png, .svg or .pdf writes that file; a name without a
suffix writes all three. The work is :func:`swarm_bench.baselines.curves.write_comparison`.
"""

from __future__ import annotations

import argparse


def add_arguments(p: argparse.ArgumentParser) -> None:
    """Options of ``swarm-bench curves``."""
    p.add_argument("runs", nargs="+", metavar="RUN_DIR", help="run directories of 'swarm-bench train'")
    p.add_argument("--out", required=True, help="figure file (.png, .svg, .pdf) or a stem for all three")
    p.add_argument("--label", action="append", default=None, metavar="NAME",
                   help="legend label of each run, once per run in order (default: '<algo> (<dir>)')")
    p.add_argument("--estimator", default="iqm", choices=("iqm", "mean"),
                   help="summary over seeds at each evaluation (default iqm)")
    p.add_argument("--title", default=None, help="figure title")


def run(args: argparse.Namespace) -> int:
    """Write the figure and print its paths."""
    from swarm_bench.baselines.curves import write_comparison

    paths = write_comparison(args.runs, args.out, args.label, args.estimator, args.title)
    print("wrote " + ", ".join(str(p) for p in paths))
    return 0
