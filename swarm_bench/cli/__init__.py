"""The ``swarm-bench`` command line: ``list``, ``bench``, ``train``, ``eval``, ``render``,
``experiment`` and ``leaderboard``, one module each.

Every command module exposes ``add_arguments(parser)`` and ``run(args) -> int``; it only
parses its arguments and prints, over library functions a Python user calls the same way,
and nothing outside this package imports it. :func:`main` (:mod:`.dispatch`) is the
console script. Register a new command in :data:`.dispatch._COMMANDS`.

This file holds nothing else on purpose: importing the command ``list`` or ``eval`` binds
that name in this package's namespace, which would shadow the builtin for code here.
"""

from swarm_bench.cli.dispatch import build_parser, main, os_error_line

__all__ = ["build_parser", "main", "os_error_line"]
