"""``swarm-bench leaderboard {validate,submit,verify,build}``: options and printing only.

Each sub-command calls one library function of :mod:`swarm_bench.leaderboard`:

- ``validate PATH``: :func:`~swarm_bench.leaderboard.validate.validate_path` (exit 1 when any problem);
- ``submit RUN_DIR ...``: :func:`~swarm_bench.leaderboard.submit.write_submission`;
- ``verify SUBMISSION``: :func:`~swarm_bench.leaderboard.verify.verify_submission` (exit 1 unless
  verified or public-only);
- ``build``: :func:`~swarm_bench.leaderboard.build.build_site`.

Library modules are imported only when their sub-command runs, so ``validate`` and ``build``
never import JAX.
"""

from __future__ import annotations

import argparse

from swarm_bench.leaderboard.board import DEFAULT_BOARD
from swarm_bench.leaderboard.verify import SECRET_ENV  # the verifier imports NumPy only, never JAX

_HELP = {
    "validate": "check submission folders (lists every problem)",
    "submit": "write a submission from finished training runs",
    "verify": "re-evaluate a submission's parameters, write verification.json",
    "build": "build the static leaderboard site",
}


def _add_validate(p: argparse.ArgumentParser) -> None:
    p.add_argument("path", metavar="PATH", help="a submission folder, or a folder of submission folders")
    p.add_argument("--json", action="store_true", help="print a machine-readable JSON report")
    p.add_argument("--board", default=None,
                   help="board name or .toml path to check against "
                        "(default: the board each submission names)")


def _add_submit(p: argparse.ArgumentParser) -> None:
    p.add_argument("run_dirs", nargs="+", metavar="RUN_DIR",
                   help="finished 'swarm-bench train' run directories, one per board task")
    p.add_argument("--board", default=DEFAULT_BOARD,
                   help=f"board name or .toml path (default {DEFAULT_BOARD})")
    p.add_argument("--name", required=True, help="method display name, e.g. 'IPPO'")
    p.add_argument("--slug", required=True, help="method id: lowercase words joined by hyphens, <= 40 chars")
    p.add_argument("--code-url", required=True, help="https:// URL of the code")
    p.add_argument("--commit", required=True, help="commit of the code (7-40 lowercase hex digits)")
    p.add_argument("--licence", required=True, help="licence (SPDX id, e.g. Apache-2.0)")
    p.add_argument("--description", default="", help="free text (<= 2000 characters)")
    p.add_argument("--date", default=None, help="submission date YYYYMMDD (default: today)")
    p.add_argument("--out", default=None, metavar="DIR",
                   help="folder in which <date>_<slug>/ is written (default: the repository's "
                        "leaderboard/submissions)")
    p.add_argument("--with-params", dest="with_params", action="store_true", default=True,
                   help="include the parameters of every seed (default; enables 'verify')")
    p.add_argument("--no-params", dest="with_params", action="store_false",
                   help="do not include parameters")
    p.add_argument("--force", action="store_true", help="replace an existing submission folder")
    p.add_argument("--batch-size", type=int, default=None,
                   help="re-evaluation: at most this many episodes in parallel (default: all)")


def _add_verify(p: argparse.ArgumentParser) -> None:
    p.add_argument("path", metavar="SUBMISSION", help="a submission folder <yyyymmdd>_<slug>")
    p.add_argument("--board", default=None, help="board name or path (default: the submission's board)")
    p.add_argument("--public-only", action="store_true",
                   help=f"skip the held-out evaluation (no {SECRET_ENV}); status becomes public-only")
    p.add_argument("--retrain", action="store_true",
                   help="also re-train package baselines from scratch and compare (slow)")
    p.add_argument("--batch-size", type=int, default=None,
                   help="at most this many evaluation episodes in parallel (default: all of one seed)")
    p.add_argument("--out", default=None, metavar="FILE",
                   help="where to write the record (default: <SUBMISSION>.verification.json beside the "
                        "folder; never inside it, so the folder still validates)")


def _add_build(p: argparse.ArgumentParser) -> None:
    p.add_argument("--submissions", default=None, metavar="DIR",
                   help="folder of submission folders (default: the repository's leaderboard/submissions)")
    p.add_argument("--out", default=None, metavar="DIR",
                   help="output folder (default: the repository's site/)")
    p.add_argument("--board", default=DEFAULT_BOARD, metavar="NAME",
                   help=f"board name or path of a board .toml (default: {DEFAULT_BOARD})")


def _run_validate(args: argparse.Namespace) -> int:
    """Validate, print the report; 0 when all valid, 1 when any problem."""
    import json

    from swarm_bench.leaderboard.board import load_board
    from swarm_bench.leaderboard.validate import format_report, report_json, validate_path

    board = load_board(args.board) if args.board else None
    reports = validate_path(args.path, board)
    if args.json:
        print(json.dumps(report_json(reports), indent=2))
    else:
        print(format_report(reports))
    return 0 if all(not v for v in reports.values()) else 1


def _run_submit(args: argparse.Namespace) -> int:
    """Write the submission; returns 0 (``ValueError`` with the reason otherwise)."""
    from swarm_bench.leaderboard.board import load_board
    from swarm_bench.leaderboard.submit import write_submission

    if args.batch_size is not None and args.batch_size < 1:
        raise ValueError(f"--batch-size must be >= 1, got {args.batch_size}")
    board = load_board(args.board)
    path = write_submission(args.run_dirs, board, name=args.name, slug=args.slug, code_url=args.code_url,
                            commit=args.commit, licence=args.licence, description=args.description,
                            date=args.date, out=args.out, with_params=args.with_params, force=args.force,
                            batch_size=args.batch_size)
    print(f"wrote {path} (valid for board {board.name}); check it with "
          f"'swarm-bench leaderboard validate {path}'")
    return 0


def _run_verify(args: argparse.Namespace) -> int:
    """Verify, print a summary, write verification.json; 0 when verified / public-only."""
    import os
    from pathlib import Path

    from swarm_bench.leaderboard.board import load_board
    from swarm_bench.leaderboard.verify import verification_path, verified_pin_toml, verify_submission

    secret = None
    if not args.public_only:
        secret = os.environ.get(SECRET_ENV)
        if not secret:
            raise ValueError(f"held-out verification needs the maintainers' secret in {SECRET_ENV}; "
                             "set it, or pass --public-only for a public-keys-only check")
    board = load_board(args.board) if args.board else None
    out = Path(args.out) if args.out else verification_path(args.path)
    rec = verify_submission(args.path, board, secret=secret, retrain=args.retrain, batch_size=args.batch_size,
                            out=out)
    for task_id, t in rec["tasks"].items():
        line = f"{task_id}: public {'ok' if t['public']['ok'] else 'MISMATCH'}"
        if "heldout" in t:
            line += f", held-out mean {t['heldout']['mean']:.3f} (claimed interval " \
                    f"[{t['claimed_interval'][0]:.3f}, {t['claimed_interval'][1]:.3f}])"
        if "retrain" in t:
            line += f", re-trained mean {t['retrain']['mean']:.3f}"
        print(line)
    for f in rec["flags"]:
        print(f"FLAG {f}")
    print(f"status: {rec['status']} -> {out} (written beside the submission, not into it)")
    if rec["status"] == "verified":
        print(f"the record grants nothing by itself; to publish the entry as verified, copy it to "
              f"{Path(args.path) / 'verification.json'}, add this table to the board file "
              f"({rec['board']}.toml) and commit all three:\n{verified_pin_toml(args.path, out)}", end="")
    return 0 if rec["status"] in ("verified", "public-only") else 1


def _run_build(args: argparse.Namespace) -> int:
    """Build the site and print its notes and where it went."""
    from swarm_bench.leaderboard.build import build_site

    board, out_dir, n, notes = build_site(args.submissions, args.out, args.board)
    for note in notes:
        print(note)
    print(f"leaderboard {board.name}: {n} entr{'y' if n == 1 else 'ies'} -> {out_dir}")
    return 0


_SUBCOMMANDS = {
    "validate": (_add_validate, _run_validate),
    "submit": (_add_submit, _run_submit),
    "verify": (_add_verify, _run_verify),
    "build": (_add_build, _run_build),
}


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Sub-commands of ``swarm-bench leaderboard`` and their options."""
    sub = parser.add_subparsers(dest="lb_command", metavar="SUBCOMMAND")
    for name, (add, run_fn) in _SUBCOMMANDS.items():
        p = sub.add_parser(name, help=_HELP[name], description=_HELP[name])
        add(p)
        p.set_defaults(_lb_run=run_fn)


def run(args: argparse.Namespace) -> int:
    """Dispatch to the chosen sub-command; 2 (with usage) when none is given."""
    run_fn = getattr(args, "_lb_run", None)
    if run_fn is None:
        print("usage: swarm-bench leaderboard {" + ",".join(_SUBCOMMANDS) + "} ...\n"
              "  " + "\n  ".join(f"{k:<9} {_HELP[k]}" for k in _SUBCOMMANDS))
        return 2
    return int(run_fn(args) or 0)
