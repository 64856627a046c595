"""What a task can pay: the range of one episode's team return, from the task's config alone.

A returned value outside this range is not a result of the task (a typo, an overflow, or a
forged entry), so ``validate`` and ``build`` reject it before anything is averaged (a
401-digit integer used to crash ``build``'s mean for the whole board). Boards record each
task's range (``return_range`` in ``[[tasks]]``) so that ``build`` checks without importing
the task (it never imports JAX); ``validate`` also checks that the board's range is the one
this module derives from the installed task.

The bounds are sound, not tight: every term of a step's reward is bounded from its config
(``max_steps``, the number of agents and targets, the per-step and per-catch rewards), and
the return of an episode is a sum of at most ``max_steps`` steps:

- Cat & Mouse (grid, continuous): each cat pays ``step_cost`` (<= 0) per step, each mouse is
  caught once and pays ``catch_reward`` to each of at most ``n_cats`` cats on it (times
  ``n_cats`` again under the grid's ``rules="paper-code"``); the continuous task's shaping
  costs each cat at most ``shaping_coef * obs_radius`` per step.
- Lumberjacks: each agent pays ``step_reward`` (<= 0) per step, each tree is cut once and
  pays ``tree_reward`` to each of at most ``n_agents`` agents.

A new task family must add its rule to :data:`_RULES` (a test checks every registered task
has one).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any

#: Slack on both ends, for float32 sums of rewards (-0.1 added 400 times is not exactly -40).
REL_SLACK = 1e-5
ABS_SLACK = 1e-3


def _catmouse(cfg: Any) -> tuple[float, float]:
    per_step = cfg.step_cost - getattr(cfg, "shaping_coef", 0.0) * getattr(cfg, "obs_radius", 0.0)
    pay = cfg.catch_reward * (cfg.n_cats if getattr(cfg, "rules", "swarm") == "paper-code" else 1)
    return cfg.max_steps * cfg.n_cats * per_step, cfg.n_mice * cfg.n_cats * pay


def _lumberjacks(cfg: Any) -> tuple[float, float]:
    return cfg.max_steps * cfg.n_agents * cfg.step_reward, cfg.n_trees * cfg.n_agents * cfg.tree_reward


#: Config class name -> ``(lowest, highest)`` team return of one episode.
_RULES: dict[str, Callable[[Any], tuple[float, float]]] = {
    "CatMouseGridConfig": _catmouse,
    "CatMouseContinuousConfig": _catmouse,
    "CatMouseContactConfig": _catmouse,
    "CatMouseSwarmConfig": _catmouse,          # v0's rewards (a catch pays every catching cat)
    "LumberjacksConfig": _lumberjacks,
}


def config_return_range(cfg: Any) -> tuple[float, float]:
    """``(lo, hi)``: bounds of one episode's team return under task config ``cfg`` (see module doc).

    ``ValueError`` for a config class without a rule.
    """
    rule = _RULES.get(type(cfg).__name__)
    if rule is None:
        raise ValueError(f"no return bounds known for task config {type(cfg).__name__}; add its rule to "
                         "swarm_bench.leaderboard.bounds._RULES")
    lo, hi = (float(v) for v in rule(cfg))
    return lo, hi


def task_return_range(task_id: str, **overrides: Any) -> tuple[float, float]:
    """:func:`config_return_range` of the installed task ``task_id`` (imports the task)."""
    from swarm_bench.registry import resolve, resolved_config

    return config_return_range(resolved_config(resolve(task_id), overrides))


#: Config classes whose every reward term is a sum of per-step and per-event constants, with
#: no shaping or distance terms: their team return is a sum of those constants.
_LATTICE = {"CatMouseGridConfig": ("step_cost", "catch_reward"),
            "LumberjacksConfig": ("step_reward", "tree_reward")}


def config_return_step(cfg: Any) -> float | None:
    """1.0 when every episode return of task config ``cfg`` is a whole number, else None.

    True for the grid tasks at whole-number rewards (the defaults: -1 per step, 10 per catch
    or tree): a return is then a sum of whole numbers, exact in float32 far beyond any
    episode's length. Other tasks (continuous, shaped) pay fractions.
    """
    keys = _LATTICE.get(type(cfg).__name__)
    if keys is None:
        return None
    return 1.0 if all(float(getattr(cfg, k)).is_integer() for k in keys) else None


def task_return_step(task_id: str) -> float | None:
    """:func:`config_return_step` of the installed task ``task_id`` at its defaults."""
    from swarm_bench.registry import resolve, resolved_config

    return config_return_step(resolved_config(resolve(task_id), {}))


def within(x: float, lo: float, hi: float) -> bool:
    """``lo <= x <= hi`` up to the float32 slack (:data:`REL_SLACK`, :data:`ABS_SLACK`)."""
    slack = ABS_SLACK + REL_SLACK * (abs(lo) + abs(hi))
    return lo - slack <= x <= hi + slack


def return_problem(x: Any, lo: float, hi: float) -> str | None:
    """Why ``x`` cannot be an episode return of a task paying ``[lo, hi]`` (None when it can).

    Integers of any size are compared exactly (no float conversion, which overflows), so
    the check is safe on any JSON number.
    """
    if isinstance(x, bool) or not isinstance(x, int | float):
        return f"{type(x).__name__} is not a number"
    if isinstance(x, float) and not math.isfinite(x):
        return f"{x} is not finite"
    if isinstance(x, int) and not (lo - 1 <= x <= hi + 1):
        digits = int(x.bit_length() * 0.30103) + 1  # str() of a huge int is itself slow
        shown = str(x) if x.bit_length() < 64 else f"an integer of about {digits} digits"
        return f"{shown} is outside [{lo:g}, {hi:g}], what the task can pay in one episode"
    if not within(float(x), lo, hi):
        return f"{x:g} is outside [{lo:g}, {hi:g}], what the task can pay in one episode"
    return None
