"""``swarm-bench leaderboard {validate,submit,verify,build}``.

Each sub-command lives in its own module exposing ``add_arguments(parser)`` and
``run(args) -> int``. A module is imported only when its sub-command is parsed (the
sub-parser loads its options on first use), so building the parser imports nothing
heavy and a module that is not installed only breaks its own sub-command.
"""

from __future__ import annotations

import argparse
import importlib

_SUBCOMMANDS = {
    "validate": ("swarm_bench.leaderboard.validate", "check submission folders (lists every problem)"),
    "submit": ("swarm_bench.leaderboard.submit", "write a submission from finished training runs"),
    "verify": ("swarm_bench.leaderboard.verify", "re-evaluate a submission's parameters, write "
                                                 "verification.json"),
    "build": ("swarm_bench.leaderboard.build", "build the static leaderboard site"),
}


class _LazyParser(argparse.ArgumentParser):
    """A sub-parser that imports its module and adds the module's options when first used."""

    def __init__(self, *args, lazy_module: str | None = None, **kwargs) -> None:
        super().__init__(*args, **kwargs)
        self._lazy_module = lazy_module
        self._loaded = False

    def _load(self) -> None:
        if self._loaded or self._lazy_module is None:
            return
        self._loaded = True
        try:
            module = importlib.import_module(self._lazy_module)
        except ModuleNotFoundError as exc:
            if exc.name != self._lazy_module:
                raise
            self.error(f"this swarm-bench installation has no {self._lazy_module} module")
        module.add_arguments(self)

    def parse_known_args(self, args=None, namespace=None):  # noqa: D102 (argparse API)
        self._load()
        return super().parse_known_args(args, namespace)

    def format_help(self) -> str:  # noqa: D102 (argparse API)
        self._load()
        return super().format_help()


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Sub-commands of ``swarm-bench leaderboard`` (options load lazily per sub-command)."""
    sub = parser.add_subparsers(dest="lb_command", metavar="SUBCOMMAND", parser_class=_LazyParser)
    for name, (module, help_text) in _SUBCOMMANDS.items():
        p = sub.add_parser(name, help=help_text, description=help_text, lazy_module=module)
        p.set_defaults(_lb_module=module)


def run(args: argparse.Namespace) -> int:
    """Dispatch to the chosen sub-command's ``run(args)``; 2 (with usage) when none is given."""
    module = getattr(args, "_lb_module", None)
    if module is None:
        print("usage: swarm-bench leaderboard {" + ",".join(_SUBCOMMANDS) + "} ...\n"
              "  " + "\n  ".join(f"{k:<9} {v[1]}" for k, v in _SUBCOMMANDS.items()))
        return 2
    return int(importlib.import_module(module).run(args) or 0)
