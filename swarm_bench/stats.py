"""Statistics for reporting results: IQM, bootstrap intervals, probability of improvement.

Conventions (rliable-style, adapted to one task at a time):

- Data come as ``values_per_seed``: a sequence with one 1-D array per training seed (or
  per independent evaluation key set for scripted policies), holding one value per
  evaluation episode. Seeds may have different episode counts.
- The **interquartile mean** (IQM) is ``scipy.stats.trim_mean(x, 0.25)`` of the pooled
  episode values: sort, drop ``floor(0.25 * n)`` values at each end, average the rest.
- **Confidence intervals** are percentile bootstrap intervals from a *two-level*
  (hierarchical) bootstrap in which the seed is the unit of replication: each bootstrap
  replicate draws ``n_seeds`` seeds with replacement, then, inside every drawn seed,
  draws that seed's episodes with replacement, pools the drawn episodes and applies the
  statistic. Resampling seeds captures run-to-run variation (the dominant source in RL);
  resampling episodes keeps a single-seed interval meaningful (it then reduces to the
  ordinary episode bootstrap). When episodes are i.i.d. across seeds (no seed effect),
  the two levels count the episode noise twice, so the interval is conservative (up to
  about sqrt(2) wider than necessary); with real seed-to-seed variation it is close to
  nominal. ``tests/test_stats.py`` checks both regimes by simulation.
- Every random draw comes from ``numpy.random.default_rng(seed)``: the same inputs and
  ``seed`` give the same interval.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import Any

import numpy as np

#: Bootstrap replicates per interval unless told otherwise.
DEFAULT_N_BOOT = 2000
# Largest number of gathered values per vectorised bootstrap chunk (bounds memory use).
_CHUNK_ELEMENTS = 4_000_000


def iqm(x: Any, axis: int | None = None) -> np.ndarray | float:
    """Interquartile mean: ``scipy.stats.trim_mean(x, 0.25, axis)`` without scipy.

    Sorts along ``axis`` (all values when ``axis`` is None), drops ``floor(0.25 * n)``
    values at each end and averages the rest; for ``n < 4`` nothing is dropped and
    the IQM equals the mean.
    """
    a = np.asarray(x, dtype=np.float64)
    if axis is None:
        a = a.reshape(-1)
        axis = 0
    n = a.shape[axis]
    if n == 0:
        raise ValueError("iqm of an empty array is undefined; pass at least one value")
    cut = int(0.25 * n)
    s = np.sort(a, axis=axis)
    kept = np.take(s, np.arange(cut, n - cut), axis=axis)
    out = kept.mean(axis=axis)
    return float(out) if out.ndim == 0 else out


def _mean(x: np.ndarray, axis: int = -1) -> np.ndarray:
    return np.mean(x, axis=axis)


_STATS: dict[str, Callable[..., Any]] = {"mean": _mean, "iqm": iqm}


def _resolve_stat(stat: str | Callable[..., Any]) -> Callable[..., Any]:
    if callable(stat):
        return stat
    if stat not in _STATS:
        raise ValueError(f"unknown statistic {stat!r}; use one of {sorted(_STATS)} or a callable")
    return _STATS[stat]


def _as_seed_arrays(values_per_seed: Any) -> list[np.ndarray]:
    """Validate ``values_per_seed`` and return a list of finite float64 1-D arrays."""
    if isinstance(values_per_seed, dict):
        values_per_seed = [values_per_seed[k] for k in sorted(values_per_seed)]
    if isinstance(values_per_seed, np.ndarray) and values_per_seed.ndim == 1:
        raise ValueError(
            "values_per_seed must hold one array per seed; got a single 1-D array. "
            "Wrap it as [values] for one seed, or pass a 2-D [n_seeds, n_episodes] array."
        )
    seeds = [np.asarray(v, dtype=np.float64).reshape(-1) for v in values_per_seed]
    if not seeds:
        raise ValueError("values_per_seed is empty; pass at least one seed with one episode")
    for i, v in enumerate(seeds):
        if v.size == 0:
            raise ValueError(f"seed #{i} has no episodes; every seed needs at least one value")
        if not np.all(np.isfinite(v)):
            raise ValueError(f"seed #{i} has NaN or inf values; statistics need finite values")
    return seeds


def bootstrap_ci(values_per_seed: Any, stat: str | Callable[..., Any] = "mean",
                 n_boot: int = DEFAULT_N_BOOT, seed: int = 0, alpha: float = 0.05,
                 resample_episodes: bool = True) -> tuple[float, float]:
    """Percentile interval of ``stat`` from the two-level bootstrap (module docstring).

    Args:
        values_per_seed: one 1-D array of per-episode values per seed (a list, a dict
            ``seed -> array`` taken in key order, or a 2-D ``[n_seeds, n_episodes]`` array).
        stat: ``"mean"``, ``"iqm"`` or a callable ``f(x, axis=-1)`` reducing the last axis
            (it gets the pooled episodes of one replicate along that axis).
        n_boot: bootstrap replicates.
        seed: seed of the ``numpy.random.Generator`` (deterministic result).
        alpha: 1 - confidence level (0.05 gives a 95% interval).
        resample_episodes: False resamples only seeds (top level), the rliable choice
            for per-run scores; True (default) also resamples episodes inside each seed.

    Returns:
        ``(low, high)``, the ``alpha/2`` and ``1 - alpha/2`` quantiles of the replicates.
    """
    if not 0.0 < alpha < 1.0:
        raise ValueError(f"alpha must be in (0, 1), got {alpha}")
    if n_boot < 1:
        raise ValueError(f"n_boot must be >= 1, got {n_boot}")
    f = _resolve_stat(stat)
    seeds = _as_seed_arrays(values_per_seed)
    rng = np.random.default_rng(seed)
    n_seeds = len(seeds)
    lengths = {v.size for v in seeds}
    reps = np.empty(n_boot, dtype=np.float64)
    if len(lengths) == 1:
        # Equal episode counts: gather [chunk, n_seeds, n_episodes] at once.
        data = np.stack(seeds)
        n_ep = data.shape[1]
        chunk = max(1, _CHUNK_ELEMENTS // (n_seeds * n_ep))
        for start in range(0, n_boot, chunk):
            b = min(chunk, n_boot - start)
            si = rng.integers(0, n_seeds, size=(b, n_seeds))
            if resample_episodes:
                ei = rng.integers(0, n_ep, size=(b, n_seeds, n_ep))
            else:
                ei = np.broadcast_to(np.arange(n_ep), (b, n_seeds, n_ep))
            sample = data[si[..., None], ei].reshape(b, n_seeds * n_ep)
            reps[start:start + b] = f(sample, axis=-1)
    else:
        # Ragged seeds: one replicate at a time (pooled sizes differ between replicates).
        for b in range(n_boot):
            si = rng.integers(0, n_seeds, size=n_seeds)
            parts = []
            for s in si:
                v = seeds[s]
                parts.append(v[rng.integers(0, v.size, size=v.size)] if resample_episodes else v)
            reps[b] = f(np.concatenate(parts)[None, :], axis=-1)[0]
    lo, hi = np.quantile(reps, [alpha / 2.0, 1.0 - alpha / 2.0])
    return float(lo), float(hi)


def summarise(values_per_seed: Any, n_boot: int = DEFAULT_N_BOOT, seed: int = 0,
              alpha: float = 0.05) -> dict[str, Any]:
    """Summary of one metric over seeds and episodes.

    Returns a JSON-ready dict:
        ``mean``: mean of the pooled episode values;
        ``iqm``: interquartile mean of the pooled episode values;
        ``ci95``: ``[low, high]`` two-level bootstrap interval of the mean (level
        ``1 - alpha``, 95% by default; the key keeps its name for a stable schema);
        ``iqm_ci95``: the same for the IQM;
        ``std``: standard deviation of the pooled episode values (ddof 0);
        ``seed_std``: standard deviation of the per-seed means (ddof 1; 0 for one seed);
        ``n_seeds``, ``n_episodes`` (total over seeds).
    """
    seeds = _as_seed_arrays(values_per_seed)
    pooled = np.concatenate(seeds)
    seed_means = np.array([v.mean() for v in seeds])
    ci = bootstrap_ci(seeds, "mean", n_boot=n_boot, seed=seed, alpha=alpha)
    iqm_ci = bootstrap_ci(seeds, "iqm", n_boot=n_boot, seed=seed + 1, alpha=alpha)
    return {
        "mean": float(pooled.mean()),
        "iqm": float(iqm(pooled)),
        "ci95": [ci[0], ci[1]],
        "iqm_ci95": [iqm_ci[0], iqm_ci[1]],
        "std": float(pooled.std()),
        "seed_std": float(seed_means.std(ddof=1)) if len(seeds) > 1 else 0.0,
        "n_seeds": len(seeds),
        "n_episodes": int(pooled.size),
    }


def probability_of_improvement(x_per_seed: Sequence[Any], y_per_seed: Sequence[Any]) -> float:
    """P(X > Y): chance a random run of algorithm X scores above a random run of Y.

    Each seed's score is the mean of its episode values (a scalar per seed is accepted
    too). Following rliable, ``P = (1 / (n m)) sum_i sum_j [x_i > y_j] + 0.5 [x_i == y_j]``
    over all pairs of runs: the normalised Mann-Whitney U statistic. 0.5 means no
    difference; 1 means every run of X beats every run of Y.
    """
    xs = np.array([v.mean() for v in _as_seed_arrays([np.atleast_1d(a) for a in x_per_seed])])
    ys = np.array([v.mean() for v in _as_seed_arrays([np.atleast_1d(a) for a in y_per_seed])])
    gt = (xs[:, None] > ys[None, :]).mean()
    eq = (xs[:, None] == ys[None, :]).mean()
    return float(gt + 0.5 * eq)
