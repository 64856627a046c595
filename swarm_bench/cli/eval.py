"""``swarm-bench eval``: evaluate a trained run directory or a scripted policy.

Two forms::

    swarm-bench eval RUN_DIR [--episodes 1000] [--override key=value ...]
    swarm-bench eval TASK [key=value ...] --policy {random,greedy} --out DIR [--seeds 10]

The first loads the run with ``swarm_bench.baselines.load_policy`` and evaluates every
training seed on the same evaluation key set ``--eval-seed`` (so all seeds and all
algorithms face the same initial states), then (re)writes ``RUN_DIR/eval.json``. With
``--override n_cats=256 n_mice=128`` the run's policy runs unchanged on its task at those
settings (transfer to another swarm size; needs a size-invariant observation such as
``obs=local``) and the file goes to ``RUN_DIR/transfer_<settings>_<episodes>ep_key<seed>/``
(or ``--out``), never over the run's own. The
second evaluates a scripted policy on ``--seeds`` independent evaluation key sets
``eval_seed, eval_seed + 1, ...`` (standing in for training seeds, so the statistics are
computed the same way) and writes ``DIR/eval.json``. Task overrides (``key=value``)
must follow TASK directly. The work is done by
:func:`swarm_bench.baselines.run_eval.write_run_eval` and
:func:`swarm_bench.evaluation.evaluate_scripted`; see :mod:`swarm_bench.evaluation` for
the metrics and the file layout, :mod:`swarm_bench.stats` for the intervals.
"""

from __future__ import annotations

import argparse
import sys
from typing import Any

# Kept here (not imported from swarm_bench.policies) so building the CLI parser stays
# free of JAX imports; evaluate_scripted validates the name.
_POLICY_NAMES = ("greedy", "random")
#: Per-agent rows (return_agent_<i>) are printed only up to this many agents (a swarm's are
#: in eval.json).
_MAX_AGENT_ROWS = 16
#: Metrics shown in the printed table, in this order (others follow alphabetically).
_TABLE_ORDER = ("team_return", "discounted_return", "catch_rate", "episode_length", "belief_error")


def add_arguments(p: argparse.ArgumentParser) -> None:
    """Options of ``swarm-bench eval``."""
    p.add_argument("target", metavar="RUN_DIR|TASK",
                   help="a run directory written by 'swarm-bench train', or a task id with --policy")
    p.add_argument("overrides", nargs="*", metavar="key=value",
                   help="task parameter overrides (only with --policy; put them right after TASK)")
    p.add_argument("--override", nargs="+", action="extend", default=[], metavar="key=value",
                   help="RUN_DIR only: evaluate the trained policy unchanged on its task with these "
                        "settings, e.g. --override n_cats=256 n_mice=128 (size-invariant observations only)")
    p.add_argument("--policy", default=None, metavar="{" + ",".join(_POLICY_NAMES) + "}",
                   help="evaluate this scripted policy on TASK instead of a run directory")
    p.add_argument("--episodes", type=int, default=1000, help="evaluation episodes per seed (default 1000)")
    p.add_argument("--out", default=None,
                   help="output directory for eval.json (required with --policy; RUN_DIR by default)")
    p.add_argument("--seeds", type=int, default=10,
                   help="scripted policies: independent evaluation key sets (default 10)")
    p.add_argument("--eval-seed", type=int, default=0,
                   help="index of the (first) evaluation key set (default 0)")
    p.add_argument("--gamma", type=float, default=0.99, help="discount of discounted_return (default 0.99)")
    p.add_argument("--batch-size", type=int, default=None,
                   help="at most this many episodes in parallel (default: all of one seed)")
    p.add_argument("--n-boot", type=int, default=2000, help="bootstrap replicates (default 2000)")


def run(args: argparse.Namespace) -> int:
    """Evaluate, write ``eval.json``, print a summary table; returns 0."""
    settings = dict(episodes=args.episodes, eval_seed=args.eval_seed, gamma=args.gamma,
                    batch_size=args.batch_size, n_boot=args.n_boot)
    if args.policy is not None:
        from swarm_bench.core.config import parse_cli_overrides
        from swarm_bench.evaluation import evaluate_scripted

        if args.out is None:
            raise ValueError("--policy needs --out DIR (where eval.json is written)")
        if args.override:
            raise ValueError("--override is for a run directory; with --policy put key=value right after "
                             "TASK")
        obj, path = evaluate_scripted(args.target, args.policy, args.out, parse_cli_overrides(args.overrides),
                                      seeds=args.seeds, **settings)
    else:
        from swarm_bench.baselines.run_eval import write_run_eval
        from swarm_bench.core.config import parse_cli_overrides

        if args.overrides:
            raise ValueError("task overrides are only accepted with --policy; to evaluate a run at other "
                             f"settings use --override {' '.join(args.overrides)}")
        obj, path = write_run_eval(args.target, args.out, overrides=parse_cli_overrides(args.override),
                                   warn=lambda msg: print(f"warning: {msg}", file=sys.stderr), **settings)
    print(format_summary(obj["summary"]))
    from swarm_bench.baselines.curves import reference_line

    line = reference_line(args.target, obj) if args.policy is None and not args.override else None
    if line:  # the run's own settings: its cached references share these evaluation keys
        print(line)
    print(f"wrote {path}")
    return 0


def format_summary(summary: dict[str, dict[str, Any]]) -> str:
    """Plain-text table: metric, mean, IQM, 95% CI of the mean, seeds x episodes."""
    names = [m for m in _TABLE_ORDER if m in summary]
    names += sorted(m for m in summary if m not in names)
    per_agent = [m for m in names if m.startswith("return_agent_")]
    if len(per_agent) > _MAX_AGENT_ROWS:
        names = [m for m in names if m not in per_agent]
    rows = [("metric", "mean", "IQM", "95% CI", "seeds x episodes")]
    for m in names:
        s = summary[m]
        per_seed = s["n_episodes"] // max(s["n_seeds"], 1)
        rows.append((m, f"{s['mean']:.4g}", f"{s['iqm']:.4g}",
                     f"[{s['ci95'][0]:.4g}, {s['ci95'][1]:.4g}]", f"{s['n_seeds']} x {per_seed}"))
    widths = [max(len(r[i]) for r in rows) for i in range(len(rows[0]))]
    lines = ["  ".join(c.ljust(w) for c, w in zip(r, widths, strict=True)).rstrip() for r in rows]
    lines.insert(1, "  ".join("-" * w for w in widths))
    lines.append("team_return / discounted_return: summed over all agents; return_agent_<i>: agent i alone"
                 + (f" ({len(per_agent)} agents: in eval.json, not shown)" if len(per_agent) > _MAX_AGENT_ROWS
                    else ""))
    return "\n".join(lines)
