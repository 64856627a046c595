"""The layout of docs/architecture.md, checked on the import graph.

Every ``import`` counts, also those inside function bodies (lazy imports hide edges from
a reader but not from this test): commands sit on top and nothing imports them, the
benchmark harnesses stand apart from the library, and each command module only parses
arguments and prints (its work is a library function).
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
#: Where each installed package's files are in the checkout (pyproject's package-dir).
SOURCES = {"swarm_bench": ROOT / "swarm_bench", "swarm_bench.baselines": ROOT / "baselines"}
COMMANDS = ("list", "bench", "train", "eval", "render", "curves", "experiment", "leaderboard")


def _modules() -> dict[str, Path]:
    """Dotted module name -> file, for every module of the package as installed."""
    out = {}
    for pkg, root in SOURCES.items():
        for path in sorted(root.rglob("*.py")):
            rel = path.relative_to(root).with_suffix("")
            parts = [p for p in rel.parts if p != "__init__"]
            out[".".join([pkg, *parts])] = path
    return out


def _imports(name: str, path: Path) -> set[str]:
    """Every module ``path`` imports, anywhere in the file (absolute names)."""
    tree = ast.parse(path.read_text(), str(path))
    pkg = name if path.name == "__init__.py" else name.rpartition(".")[0]
    found = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            found.update(a.name for a in node.names)
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                up = pkg.split(".")[: len(pkg.split(".")) - node.level + 1]
                base = ".".join([*up, *([base] if base else [])])
            found.add(base)
            found.update(f"{base}.{a.name}" for a in node.names)
    return found


MODULES = _modules()
IMPORTS = {name: _imports(name, path) for name, path in MODULES.items()}


def _importers(prefix: str) -> dict[str, list[str]]:
    """Modules outside ``prefix`` that import something inside it."""
    inside = lambda m: m == prefix or m.startswith(prefix + ".")
    return {name: sorted(m for m in imported if inside(m))
            for name, imported in IMPORTS.items()
            if not inside(name) and any(inside(m) for m in imported)}


def test_one_module_per_command_and_the_old_modules_are_gone():
    for command in COMMANDS:
        assert f"swarm_bench.cli.{command}" in MODULES, command
    for old in ("swarm_bench.cli_list", "swarm_bench.bench", "swarm_bench.train_cli", "swarm_bench.eval_cli",
                "swarm_bench.render_cli", "swarm_bench.experiment_cli", "swarm_bench.leaderboard.cli",
                "swarm_bench.adapters_bench"):
        assert old not in MODULES, old


def test_nothing_below_the_commands_imports_a_command():
    assert _importers("swarm_bench.cli") == {}


def test_the_library_does_not_import_the_benchmarks():
    # Only the commands (``swarm-bench bench``) stand above the harnesses.
    users = {n for n in _importers("swarm_bench.benchmarks") if not n.startswith("swarm_bench.cli.")}
    assert users == set()


def test_benchmarks_live_in_one_place():
    names = {n for n in MODULES if n.startswith("swarm_bench.benchmarks.")}
    assert {"swarm_bench.benchmarks.throughput", "swarm_bench.benchmarks.adapters",
            "swarm_bench.benchmarks.bench_vs_mpe", "swarm_bench.benchmarks.bench_v1"} <= names
    # A harness is named bench*/*_bench; outside swarm_bench.benchmarks only the bench command is.
    last = lambda n: n.rsplit(".", 1)[-1]
    named = [n for n in MODULES if last(n).startswith("bench") or last(n).endswith("_bench")]
    strays = [n for n in named if n != "swarm_bench"
              and not n.startswith(("swarm_bench.benchmarks", "swarm_bench.cli."))]
    assert strays == []


#: The modules that know a run directory, one concept each (baselines/run.py re-exports them).
RUN_MODULES = ("swarm_bench.baselines.run", "swarm_bench.baselines.run_dir",
               "swarm_bench.baselines.checkpoint", "swarm_bench.baselines.create_run",
               "swarm_bench.baselines.loading", "swarm_bench.baselines.transfer",
               "swarm_bench.baselines.run_eval", "swarm_bench.baselines.video")


def test_run_directories_have_one_owner():
    # Create, lock, load and evaluate: train, eval, render, experiment and the leaderboard all
    # reach run directories through the run modules (render via load_policy).
    users = {u for m in RUN_MODULES for u in _importers(m)}
    for user in ("swarm_bench.cli.train", "swarm_bench.cli.eval", "swarm_bench.baselines.driver",
                 "swarm_bench.baselines.inference", "swarm_bench.experiments.runner",
                 "swarm_bench.leaderboard.submit", "swarm_bench.leaderboard.verify"):
        assert user in users, user
    for name, imported in IMPORTS.items():
        if name.startswith("swarm_bench.leaderboard."):
            assert "swarm_bench.baselines.driver._evaluator" not in imported, name


@pytest.mark.parametrize("command", COMMANDS)
def test_a_command_defines_no_library_function(command):
    # A command module's public functions are its parser and its entry point; anything a
    # Python user would call lives in the library.
    tree = ast.parse(MODULES[f"swarm_bench.cli.{command}"].read_text())
    public = [n.name for n in tree.body if isinstance(n, ast.FunctionDef) and not n.name.startswith("_")]
    assert set(public) <= {"add_arguments", "run", "format_summary"}, public
