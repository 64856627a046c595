"""The ``swarm-bench`` dispatcher: build the parser, run the named command, report errors.

A command's module (:data:`_COMMANDS`) is imported only when that command runs, so
``swarm-bench list`` starts fast. The errors a user can cause (a ``ValueError`` raised
below, a refused file operation, running out of device memory) become one line on stderr
and exit status 2; Ctrl-C and SIGTERM one line naming how to go on, and 130 or 143.
"""

from __future__ import annotations

import argparse
import errno
import importlib
import os
import sys

from swarm_bench.core.device_memory import is_out_of_memory

_COMMANDS = {
    "list": ("swarm_bench.cli.list", "list registered tasks"),
    "bench": ("swarm_bench.cli.bench", "measure env-steps/s of a task per batch size"),
    "train": ("swarm_bench.cli.train", "train a baseline on a task"),
    "eval": ("swarm_bench.cli.eval", "evaluate a run directory or a scripted policy"),
    "render": ("swarm_bench.cli.render",
               "write a video (MP4, GIF) or a still (PNG, SVG, PDF) of a trained or scripted policy"),
    "curves": ("swarm_bench.cli.curves", "draw the evaluation curves of several runs in one figure"),
    "experiment": ("swarm_bench.cli.experiment", "run and report experiment grids (experiments/*.toml)"),
    "leaderboard": ("swarm_bench.cli.leaderboard", "validate, submit, verify and build leaderboard entries"),
}


def build_parser(command: str | None = None) -> argparse.ArgumentParser:
    """The top-level parser; only ``command``'s module is imported for its options."""
    parser = argparse.ArgumentParser(
        prog="swarm-bench",
        description="Cooperative multi-agent RL under local observation and communication.",
    )
    from swarm_bench import __version__

    parser.add_argument("--version", action="version", version=f"swarm-bench {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for name, (module, help_text) in _COMMANDS.items():
        p = sub.add_parser(name, help=help_text, description=help_text)
        if name == command:
            importlib.import_module(module).add_arguments(p)
        p.set_defaults(_module=module)
    return parser


_OS_FIXES = {
    errno.ENOSPC: "free disk space or write somewhere else",
    errno.EDQUOT: "free disk space (quota) or write somewhere else",
    errno.EROFS: "the file system is read-only: write somewhere else (e.g. --out DIR)",
    errno.EACCES: "you may not write there: choose a directory you own (e.g. --out DIR)",
    errno.EPERM: "you may not write there: choose a directory you own (e.g. --out DIR)",
    errno.ENOTDIR: "a part of the path is a file, not a directory: give a directory path",
    errno.EEXIST: "a file is in the way: give another path",
    errno.EISDIR: "a directory is in the way: give a file path",
    errno.ENOENT: "check the path",
}


def os_error_line(exc: OSError) -> str:
    """One line for a file-system error: what failed, on which path, and what to do."""
    where = f" ({exc.filename})" if exc.filename else ""
    fix = _OS_FIXES.get(exc.errno, "check the path, its permissions and the free disk space")
    return f"{exc.strerror or exc}{where}; {fix}"


def out_of_memory_line(args: argparse.Namespace) -> str:
    """One line for ``RESOURCE_EXHAUSTED``: a training run names the largest ``num_envs`` that fits."""
    run_dir = getattr(args, "run_dir", None)  # set by train once it knows its run directory
    if args.command == "train" and run_dir is not None:
        from swarm_bench.baselines.memory import out_of_memory_line as train_line

        try:
            return train_line(run_dir, getattr(args, "run_cfg", None))
        except Exception:  # the search failed too: fall back to the general advice
            pass
    return ("out of device memory (RESOURCE_EXHAUSTED); run less at once: a smaller --batch (bench), "
            "num_envs=... or fewer --seeds (train), a smaller --batch-size (eval)")


def main(argv: list[str] | None = None) -> int:
    """Entry point of the ``swarm-bench`` console script; returns the exit status."""
    console = argv is None  # the console script / python -m swarm_bench.cli: this process is ours
    argv = sys.argv[1:] if argv is None else list(argv)
    command = next((a for a in argv if not a.startswith("-")), None)
    parser = build_parser(command if command in _COMMANDS else None)
    # key=value overrides may also follow the options (argparse alone only accepts
    # positionals before them): collect leftovers of that form, reject anything else.
    args, extra = parser.parse_known_args(argv)
    stray = [a for a in extra if "=" not in a or a.startswith("-")]
    if stray or (extra and not hasattr(args, "overrides")):
        parser.error(f"unrecognized arguments: {' '.join(stray or extra)}")
    if extra:
        args.overrides = list(args.overrides or []) + extra
    if not getattr(args, "command", None):
        parser.print_help()
        return 2
    if console:
        _arm_interrupt_watchdog(args)
    try:
        return int(importlib.import_module(args._module).run(args) or 0)
    except ValueError as exc:  # bad user input: one clear line, no traceback
        print(f"swarm-bench {args.command}: error: {exc}", file=sys.stderr)
        return 2
    except OSError as exc:  # the file system said no: read-only, full, a file where a folder goes
        print(f"swarm-bench {args.command}: error: {os_error_line(exc)}", file=sys.stderr)
        return 2
    except Exception as exc:
        if not is_out_of_memory(exc):
            raise
        print(f"swarm-bench {args.command}: error: {out_of_memory_line(args)}", file=sys.stderr)
        return 2
    except KeyboardInterrupt as exc:
        # Ctrl-C or SIGTERM: every file we write is replaced atomically, so nothing is
        # half-written; say so and how to go on instead of a page of traceback.
        code = _exit_code(exc)
        print(_interrupted_line(args, exc), file=sys.stderr)
        if console and "jax" in sys.modules:
            _exit_now(code)
        return code


#: Seconds after Ctrl-C or SIGTERM before the process ends anyway (see :func:`_arm_interrupt_watchdog`).
INTERRUPT_GRACE_S = 10.0


class Terminated(KeyboardInterrupt):
    """SIGTERM (``kill``, schedulers, containers), raised where Ctrl-C's KeyboardInterrupt is, so the
    same clean path runs (loggers closed, one line naming ``--resume``); the exit status is 143."""


def _exit_code(exc: BaseException) -> int:
    """128 + the signal number, as a shell reports a process ended by it: 143 for SIGTERM, 130 for SIGINT."""
    return 143 if isinstance(exc, Terminated) else 130


def _interrupted_line(args: argparse.Namespace, exc: BaseException | None = None) -> str:
    hint = getattr(args, "interrupt_hint", None)
    what = "terminated (SIGTERM)" if isinstance(exc, Terminated) else "interrupted"
    return f"\nswarm-bench {args.command}: {what}" + (f"; {hint}" if hint else "")


def _arm_interrupt_watchdog(args: argparse.Namespace) -> None:
    """Ctrl-C and SIGTERM always end the console process: the first SIGINT raises
    KeyboardInterrupt as usual (SIGTERM raises :class:`Terminated`, a KeyboardInterrupt; the
    clean path of :func:`main` closes loggers) and starts a timer that, if the process is
    still alive :data:`INTERRUPT_GRACE_S` seconds later, prints the same line and exits 130
    (143). A second signal of the same kind ends the process at once (its default action,
    which needs no Python code to run). Why: Python raises the interrupt in whatever bytecode
    the main thread runs next, and when that is a finaliser (``__del__``, a weakref callback:
    JAX runs many while it compiles) the exception is printed as "ignored" and training
    carried on (seen in CI: a Ctrl-C during compilation, then minutes of training); such a
    dropped interrupt now ends the process at once (``sys.unraisablehook``). A signal ignored
    by the parent stays ignored: a background job of a non-interactive shell inherits SIGINT
    ignored, so there only SIGTERM (``kill``) reaches it."""
    import signal
    import threading

    armed = []

    def late(exc: BaseException) -> None:
        print(_interrupted_line(args, exc), file=sys.stderr)
        _exit_now(_exit_code(exc))

    def on_signal(signum, frame):
        exc = Terminated() if signum == signal.SIGTERM else KeyboardInterrupt()
        if not armed:
            armed.append(threading.Timer(INTERRUPT_GRACE_S, late, (exc,)))
            armed[0].daemon = True
            armed[0].start()
        signal.signal(signum, signal.SIG_DFL)  # the next one ends the process, whatever it is doing
        raise exc

    if signal.getsignal(signal.SIGINT) is signal.default_int_handler:
        signal.signal(signal.SIGINT, on_signal)
    if signal.getsignal(signal.SIGTERM) is signal.SIG_DFL:
        signal.signal(signal.SIGTERM, on_signal)
    previous_hook = sys.unraisablehook

    def unraisable(info) -> None:
        # The interrupt surfaced in a finaliser, where Python prints and drops it: end now,
        # cleanly, instead of training on until the timer fires.
        if isinstance(info.exc_value, KeyboardInterrupt):
            late(info.exc_value)
        previous_hook(info)

    sys.unraisablehook = unraisable


def _exit_now(code: int) -> None:
    """End the process at once with ``code``, after flushing stdout and stderr.

    After Ctrl-C, XLA's compiler and runtime threads may still be running (a program being
    compiled, a dispatched chunk): a normal interpreter exit then destroys objects those
    threads use, and the MJX task died with "pure virtual method called" (rc -6) or a
    segfault after the clean message. ``os._exit`` skips that teardown. Nothing is lost:
    every run file is written atomically or appended and fsynced, and the loggers were
    closed on the way out (``swarm_bench.cli.train``).
    """
    for stream in (sys.stdout, sys.stderr):
        try:
            stream.flush()
        except (OSError, ValueError):
            pass
    os._exit(code)
