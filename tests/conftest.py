"""Test-suite settings: CPU only, no GPU preallocation, deterministic matmuls, one JAX
compilation cache per test run, and the slowest files of the last whole run scheduled first.

Sharing compiled programs (docs/architecture.md): most of the suite's time is XLA compiling
programs on one core. Within one process, tests share them through session- or
module-scoped fixtures and ``jax.jit`` caches; across processes (the two xdist workers and
every subprocess a test starts, which inherit the environment) through JAX's persistent
compilation cache in a fresh temporary directory that the first pytest process of the run
creates and removes at its end. A cached program is the same executable XLA would build
again, so results are bit-identical (tests/test_rollout_digests.py runs with it); nothing
is kept between runs, so every CI run still compiles from a clean clone.
"""

import os
import shutil
import tempfile
from pathlib import Path

import slow_first

os.environ.setdefault("JAX_PLATFORMS", "cpu")
os.environ.setdefault("XLA_PYTHON_CLIENT_PREALLOCATE", "false")

# Set before JAX is imported (it reads these once). A directory given by the caller is used
# as it is and never removed; SWARM_BENCH_TEST_CACHE_OWNER marks the one this run created.
_OWNER = "SWARM_BENCH_TEST_CACHE_OWNER"
if "JAX_COMPILATION_CACHE_DIR" not in os.environ:
    os.environ["JAX_COMPILATION_CACHE_DIR"] = tempfile.mkdtemp(prefix="swarm-bench-test-jax-cache-")
    os.environ[_OWNER] = str(os.getpid())
# Programs that compile in under 0.3 s are cheaper to rebuild than to write and read back.
os.environ.setdefault("JAX_PERSISTENT_CACHE_MIN_COMPILE_TIME_SECS", "0.3")

import jax  # noqa: E402

import swarm_bench  # noqa: E402,F401  (applies the XLA CPU workaround before JAX starts a backend)
from swarm_bench.core.io import atomic_write_text  # noqa: E402

jax.config.update("jax_default_matmul_precision", "highest")

# Longest-processing-time first (tests/slow_first.py): with --dist loadfile a file is one unit
# of work and the workers take files in collection order, so the files that took the longest in
# the last whole run (tests/durations.json) start first; files not listed there follow in the
# usual order. The hooks below rewrite tests/durations.json after every whole run.
SLOW_FIRST = tuple(slow_first.order(slow_first.load()))

_ran: dict[str, float] = {}        # seconds per test file in this run (the controller's view)
_finished: set[str] = set()        # node ids whose teardown reported


def pytest_collection_modifyitems(session, config, items):
    """Move the files of :data:`SLOW_FIRST` to the front (a stable sort keeps each file whole)."""
    rank = {name: i for i, name in enumerate(SLOW_FIRST)}
    items.sort(key=lambda item: rank.get(item.path.name, len(rank)))


def pytest_runtest_logreport(report):
    """Add each phase's wall time to its file (under xdist the controller sees every worker's)."""
    name = report.nodeid.split("::")[0].rsplit("/", 1)[-1]
    _ran[name] = _ran.get(name, 0.0) + report.duration
    if report.when == "teardown":
        _finished.add(report.nodeid)


def pytest_sessionfinish(session, exitstatus):
    """After a whole run (every test file collected, no -k/-m, every item torn down) write
    this run's durations to tests/durations.json, which orders the next run's files."""
    config = session.config
    if hasattr(config, "workerinput") or config.option.collectonly:
        return
    tests_dir = Path(__file__).parent
    present = {p.name for p in tests_dir.glob("test_*.py")}
    args = {(config.invocation_params.dir / a.split("::")[0]).resolve() for a in config.args}
    whole = (args == {tests_dir.resolve()} and not config.option.keyword and not config.option.markexpr
             and session.testscollected > 0 and len(_finished) == session.testscollected
             and int(exitstatus) in (0, 1) and present <= set(_ran) | _no_items(tests_dir, present))
    if whole:
        workers = getattr(config.option, "numprocesses", None) or 0
        text = slow_first.dump(slow_first.updated(slow_first.load(), _ran, present), workers)
        if not slow_first.PATH.exists() or slow_first.PATH.read_text() != text:
            atomic_write_text(slow_first.PATH, text)


def _no_items(tests_dir: Path, present: set[str]) -> set[str]:
    """Test files without a single ``def test_`` (helpers named test_*: nothing to time)."""
    return {f for f in present if "def test_" not in (tests_dir / f).read_text()}


def pytest_unconfigure(config):
    """The process that created the run's compilation cache removes it (workers never do)."""
    if os.environ.get(_OWNER) == str(os.getpid()) and not hasattr(config, "workerinput"):
        shutil.rmtree(os.environ["JAX_COMPILATION_CACHE_DIR"], ignore_errors=True)
