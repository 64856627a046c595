"""Test-suite settings: CPU only, no GPU preallocation, deterministic matmuls, one JAX
compilation cache per test run, and the slowest files scheduled first.

Sharing compiled programs (docs/testing.md): most of the suite's time is XLA compiling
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

jax.config.update("jax_default_matmul_precision", "highest")

# Longest-processing-time first: with --dist loadfile a file is one unit of work, and the
# workers take files in collection order, so a slow file collected last keeps one worker
# busy alone at the end. These files took the longest on the 2-core CI machine (the
# baseline in docs/performance.md); they start first, every other file follows in the usual
# order. A new slow file shows up in the --durations list of every CI run: add it here.
SLOW_FIRST = (
    "test_catmouse_continuous_v1.py",  # ~720 s of the 53-min loaded baseline
    "test_gymnasium.py",               # ~490 s
    "test_baselines.py",               # ~400 s
    "test_experiments.py",             # ~250 s
    "test_bench.py",                   # ~210 s
    "test_render_video.py",            # ~200 s
    "test_rollout_digests.py",         # ~190 s
    "test_pettingzoo.py",              # ~250 s, after test_gymnasium.py: it loads the same v0/v1 programs
    "test_train_cli.py",
    "test_catmouse_continuous.py",
    "test_run_integrity.py",
    "test_leaderboard_verify.py",
    "test_catmouse_continuous_v1_spawn.py",
    "test_parallel.py",
    "test_belief_wrapper.py",
    "test_leaderboard_submit.py",
    "test_compile_once.py",
    "test_xla_workaround.py",
)


def pytest_collection_modifyitems(session, config, items):
    """Move the files of :data:`SLOW_FIRST` to the front (a stable sort keeps each file whole)."""
    rank = {name: i for i, name in enumerate(SLOW_FIRST)}
    items.sort(key=lambda item: rank.get(item.path.name, len(rank)))


def pytest_unconfigure(config):
    """The process that created the run's compilation cache removes it (workers never do)."""
    if os.environ.get(_OWNER) == str(os.getpid()) and not hasattr(config, "workerinput"):
        shutil.rmtree(os.environ["JAX_COMPILATION_CACHE_DIR"], ignore_errors=True)
