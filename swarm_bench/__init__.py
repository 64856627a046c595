"""swarm-bench: cooperative multi-agent RL under local observation and communication.

    import swarm_bench
    env = swarm_bench.make("catmouse-grid")          # latest version
    env = swarm_bench.make("catmouse-continuous-v0", n_cats=4)
    swarm_bench.list_tasks()
    frames = swarm_bench.render(env, states)         # [T, H, W, 3] uint8, docs/rendering.md

Importing the package is cheap: task modules (and JAX/MuJoCo) load on ``make``. It also
registers every task with Gymnasium (``swarm_bench/CatMouseGrid-v0`` ...), which only
records entry points.
"""

from swarm_bench import _xla_cpu

_xla_cpu.apply()  # before any JAX backend exists; see swarm_bench/_xla_cpu.py

from swarm_bench.registry import list_tasks, make, task_ids  # noqa: E402

__version__ = "0.1.0"
__all__ = ["make", "list_tasks", "task_ids", "render", "__version__"]


def render(env, states, **kwargs):
    """Frames ``[T, H, W, 3]`` uint8 of one env state or a ``[T]``-stacked trajectory.

    See :func:`swarm_bench.rendering.frames.render` for the options (``rewards``,
    ``agent``, ``size``); imported on first use so ``import swarm_bench`` stays cheap.
    """
    from swarm_bench.rendering import render as _render

    return _render(env, states, **kwargs)


def _register_gymnasium() -> None:
    try:
        from swarm_bench.gymnasium import register_all
    except ImportError:  # gymnasium adapter not available
        return
    register_all()


_register_gymnasium()
