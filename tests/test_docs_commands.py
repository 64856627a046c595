"""Every ``swarm-bench`` command in README.md and docs/usage.md, read from the files, runs as written.

The commands are taken from the fenced blocks and the inline code spans (columns of
side-by-side blocks and ``\\`` continuations joined), so a renamed flag, a removed
choice, a misspelt task or override key, or a command that no longer exists fails here.
Concrete commands go through the real parser of their subcommand (``argparse``: unknown
flags, bad choices and types fail) and through the same task and override validation
``train`` does; synopsis lines (``TASK``, ``RUN_DIR``, ``{a,b}``, ``[...]``) must name a
real subcommand and only flags it has. The cheap ones (``--version``, ``list``) really
run. Nothing trains or compiles, so the file takes seconds.
"""

from __future__ import annotations

import importlib
import re
import shlex
from pathlib import Path

import pytest

from swarm_bench.cli import build_parser, main

ROOT = Path(__file__).resolve().parents[1]
FILES = ("README.md", "docs/usage.md")
#: Commands cheap enough to really run in-process (no JAX compilation, no files written).
RUN_FOR_REAL = {("--version",), ("list",), ("list", "--verbose")}
#: Tokens of a synopsis line: placeholders in capitals, alternatives, optional parts.
_PLACEHOLDER = re.compile(r"^(?:[A-Z][A-Z_]*|\.\.\.|.*[{}\[\]|].*|.*\.\.\..*)$")


def _columns(block: str) -> list[str]:
    """The text streams of a fenced block: side-by-side columns (runs of 4+ spaces) read one
    column at a time, with each column's ``#`` comments dropped."""
    streams: dict[int, list[str]] = {}
    for line in block.splitlines():
        for k, col in enumerate(re.split(r"(?<=\S)\s{4,}(?=\S)", line.strip())):
            if not col.startswith("#"):
                streams.setdefault(k, []).append(re.sub(r"\s+#\s.*$", "", col))
    return ["\n".join(lines).replace("\\\n", " ") for _, lines in sorted(streams.items())]


def doc_commands(name: str) -> list[str]:
    """Every ``swarm-bench ...`` command of ``name`` (a path under the repository root)."""
    text = (ROOT / name).read_text(encoding="utf-8")
    found = []
    blocks = re.findall(r"```[a-z]*\n(.*?)```", text, flags=re.S)
    for block in blocks:
        for stream in _columns(block):
            for line in stream.splitlines():
                for part in line.split("&&"):
                    m = re.search(r"(?:^|\s)(?:\S*/)?(swarm-bench(?:\s.*)?)$", part.strip())
                    if m and not part.strip().startswith(("import", "from")):
                        found.append(m.group(1).strip())
    prose = re.sub(r"```[a-z]*\n.*?```", "", text, flags=re.S)
    for span in re.findall(r"`([^`]+)`", prose):
        span = " ".join(span.split())
        if re.match(r"^(?:[A-Z_]+=\S+ )*swarm-bench(?: |$)", span):  # also XLA_FLAGS=... swarm-bench
            found.append(span)
    return found


def _is_synopsis(tokens: list[str]) -> bool:
    return any(_PLACEHOLDER.match(t) for t in tokens[1:])


COMMANDS = sorted({(name, cmd) for name in FILES for cmd in doc_commands(name)})


def test_the_files_have_the_commands_this_test_reads():
    # The reader itself: a block column, a continuation, a chain and an inline span are found.
    readme = doc_commands("README.md")
    assert "swarm-bench --version" in readme and "swarm-bench list [--verbose]" in readme
    assert any(c.startswith("swarm-bench train catmouse-continuous --steps 300000") for c in readme)
    usage = doc_commands("docs/usage.md")
    hosts = [c for c in usage if "--coordinator" in c]
    assert len(hosts) == 2 and {c.split("--process-id ")[1].split()[0] for c in hosts} == {"0", "1"}
    assert len(COMMANDS) >= 25


@pytest.mark.parametrize("where,command", COMMANDS, ids=[f"{w}:{c[:60]}" for w, c in COMMANDS])
def test_documented_command_parses_and_validates(where, command, capsys, monkeypatch):
    tokens = shlex.split(command)
    env = [t for t in tokens if re.match(r"^[A-Z_]+=", t)]
    tokens = [t for t in tokens if t not in env]
    assert tokens[0] == "swarm-bench", command
    argv = tokens[1:]
    if not argv or argv[0].startswith("--"):
        assert argv in ([], ["--version"]) or not argv, f"{where}: {command!r}"
        if argv:
            with pytest.raises(SystemExit) as exit_:
                main(argv)
            assert exit_.value.code == 0 and capsys.readouterr().out.startswith("swarm-bench ")
        return
    sub = argv[0]
    top = build_parser(sub)
    subparsers = next(a for a in top._actions if a.dest == "command")
    assert sub in subparsers.choices, f"{where}: {command!r}: no command {sub!r}"
    parser = subparsers.choices[sub]
    flags = {s for a in parser._actions for s in a.option_strings}
    if _is_synopsis(tokens):
        for t in argv[1:]:
            for flag in re.findall(r"(?<![\w-])(--?[a-z][\w-]*)", t):
                assert flag in flags, f"{where}: {command!r}: {sub} has no {flag} (has {sorted(flags)})"
        return
    if tuple(argv) in RUN_FOR_REAL:
        assert main(argv) == 0, f"{where}: {command!r} failed: {capsys.readouterr().err}"
        return
    # main's own parsing (overrides after options included), with the command's work replaced
    # by a recorder: the parsed arguments are what the command would have run with.
    module = importlib.import_module(subparsers.choices[sub].get_default("_module"))
    seen = []
    monkeypatch.setattr(module, "run", lambda a: seen.append(a) or 0)
    try:
        assert main(argv) == 0
    except SystemExit:
        pytest.fail(f"{where}: {command!r} does not parse: {capsys.readouterr().err.strip()}")
    (args,) = seen
    _validate(where, command, args)


def _validate(where: str, command: str, args) -> None:
    """What ``train``/``eval``/``render``/``bench`` would refuse before any work: an unknown
    task id, or an override key or value the task or the algorithm rejects."""
    import os

    from swarm_bench.core.config import parse_cli_overrides
    from swarm_bench.registry import resolve

    target = getattr(args, "task", None) or getattr(args, "target", None)
    if args.command not in ("train", "eval", "render", "bench") or not target:
        return
    if "/" in target or os.sep in target or target.startswith("runs"):
        return  # a run directory a previous command of the docs writes
    try:
        spec = resolve(target)
    except ValueError as exc:
        pytest.fail(f"{where}: {command!r}: {exc}")
    overrides = parse_cli_overrides(getattr(args, "overrides", None) or [])
    if args.command == "train":
        from swarm_bench.baselines.create_run import resolve_task, split_overrides

        task_ov, _ = split_overrides(spec, overrides, args.algo)
        resolve_task(spec, task_ov)
    elif overrides:
        from swarm_bench.registry import resolved_config

        resolved_config(spec, overrides)
