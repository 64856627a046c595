"""Claims a task's own rules refute: returns no episode of the task can produce.

``validate`` runs :func:`return_problems` on every task's returns (a problem makes the
submission invalid); ``build`` adds :func:`plausibility_flags` to the published entry, for
boards built from folders nobody validated. What is checked, from the task's config alone:

- **range**: every return inside what one episode can pay (:mod:`.bounds`, the board's
  ``return_range``), integers compared exactly;
- **integrality**: on a task whose rewards are whole numbers (the grid tasks at their
  default rewards, :func:`.bounds.config_return_step`), every return is a whole number
  (``x + 0.5`` is no grid result);
- **plausibility**: evaluation episodes start from different random states, so a task's
  returns are never all identical over every seed and episode, except at the floor of the
  range (a policy that never scores pays exactly the step costs every episode). "Every
  episode exactly 120.0" is refused.

Not checked (docs/reliability.md, "Known limits"): a distribution that is possible but
unlikely against the reference policies (e.g. far better than any baseline with a
baseline's spread). ``verify`` re-evaluates the parameters; only that proves a claim.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

from swarm_bench.leaderboard.bounds import ABS_SLACK, return_problem, within

#: Returns listed one by one per seed and check; the rest are counted.
MAX_LISTED = 5
#: How far from a whole number a grid return may be (float32 sums of whole numbers are exact).
INTEGER_TOLERANCE = 1e-4

_FIX = "report the team_return values swarm-bench eval measured"


def _numbers(rets: Sequence[Any]) -> list[tuple[int, float | int]]:
    out = []
    for i, r in enumerate(rets):
        if isinstance(r, bool) or not isinstance(r, int | float) or r != r:  # NaN: reported already
            continue
        out.append((i, r))
    return out


def return_problems(task: str, seeds: Mapping[str, Any], rng: tuple[float, float],
                    step: float | None) -> list[tuple[str | None, int | None, str, str]]:
    """``(seed key or None, episode index or None, problem, fix)`` for every refuted return.

    ``seeds``: the task's ``{"0": {"returns": [...]}, ...}``; ``rng``: its return range;
    ``step``: 1.0 when its returns are whole numbers (:func:`.bounds.config_return_step`).
    """
    out: list[tuple[str | None, int | None, str, str]] = []
    values: list[float] = []
    for k, entry in seeds.items():
        rets = entry.get("returns") if isinstance(entry, Mapping) else None
        if not isinstance(rets, list):
            continue
        bad_range, bad_int = [], []
        for i, r in _numbers(rets):
            why = return_problem(r, *rng)
            if why is not None:
                bad_range.append((i, why))
                continue
            values.append(float(r))
            if step is not None and abs(float(r) - round(float(r))) > INTEGER_TOLERANCE:
                bad_int.append((i, r))
        for i, why in bad_range[:MAX_LISTED]:
            out.append((k, i, f"return {why} (task {task})", "report the team_return values swarm-bench eval "
                        "measured; no episode of this task can pay more or less"))
        if len(bad_range) > MAX_LISTED:
            out.append((k, None, f"... and {len(bad_range) - MAX_LISTED} more returns outside the task's "
                        f"range [{rng[0]:g}, {rng[1]:g}]", _FIX))
        for i, r in bad_int[:MAX_LISTED]:
            out.append((k, i, f"return {r!r} is not a whole number, but every reward of task {task} is (its "
                        "returns are sums of whole numbers)", _FIX))
        if len(bad_int) > MAX_LISTED:
            out.append((k, None, f"... and {len(bad_int) - MAX_LISTED} more returns that are not whole "
                        "numbers", _FIX))
    why = _implausible(values, rng)
    if why is not None:
        out.append((None, None, f"{why} (task {task})", _FIX + " on the board's evaluation keys (episodes "
                    "start from different random states)"))
    return out


def _implausible(values: Sequence[float], rng: tuple[float, float]) -> str | None:
    if len(values) < 2 or min(values) != max(values):
        return None
    v = values[0]
    if within(v, rng[0], rng[0] + 2 * ABS_SLACK):
        return None  # the floor: a policy that never scores pays exactly the step costs each episode
    return (f"all {len(values)} returns of every seed and episode are exactly {v:g}: evaluation episodes "
            "start from different random states, so no policy scores identically on all of them "
            "(except at the floor of the task's range, by never scoring)")


def plausibility_flags(task: str, result: Mapping[str, Any], rng: tuple[float, float]) -> list[str]:
    """Flags ``build`` publishes for a task's result whose returns are implausible (see module doc)."""
    seeds = result.get("seeds") if isinstance(result, Mapping) else None
    if not isinstance(seeds, Mapping):
        return []
    lists = [e["returns"] for e in seeds.values()
             if isinstance(e, Mapping) and isinstance(e.get("returns"), list)]
    values = [float(r) for rets in lists for _, r in _numbers(rets)]
    why = _implausible(values, rng)
    return [f"implausible: {why} (task {task})"] if why is not None else []
