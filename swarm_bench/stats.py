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


# ---------------------------------------------------------------------------------------
# Suite-level statistics over a [n_runs, n_tasks] score matrix (the leaderboard).
#
# These follow rliable (Agarwal et al., 2021, "Deep RL at the edge of the statistical
# precipice") exactly, in NumPy only, so the leaderboard build needs neither rliable nor
# arch at run time; ``tests/test_leaderboard_stats.py`` checks them against rliable.
#
# - ``scores[n, m]`` is the (normalised) score of run ``n`` on task ``m``: one value per
#   training seed, not per episode.
# - The **stratified bootstrap** (rliable's ``StratifiedBootstrap``) resamples runs with
#   replacement independently inside every task: replicate ``b`` uses
#   ``scores[idx[b, n, m], m]`` with ``idx[b, :, m]`` drawn uniformly from ``0..n_runs-1``.
#   Tasks are kept (no task bootstrap): the interval answers "what if we reran the seeds
#   on this task set?".
# - Intervals are percentile intervals (``numpy.quantile``, linear interpolation, the
#   same as arch's ``np.percentile``) at level ``1 - alpha``.
# - Every draw comes from ``numpy.random.default_rng(seed)``: the same inputs and seed give
#   the same interval, bit for bit.
# ---------------------------------------------------------------------------------------

#: Bootstrap replicates for the suite-level intervals unless told otherwise.
DEFAULT_N_BOOT_SUITE = 10_000


def normalise(returns: Any, random_score: float, reference_score: float) -> np.ndarray | float:
    """Normalised score ``(x - random_score) / (reference_score - random_score)``.

    ``returns`` is a scalar or array of raw returns (any shape); the result has the same
    shape (a float for a scalar). 0 means "as good as the random policy", 1 means "as good
    as the reference policy". The two anchors are fixed per board (never derived from the
    entries), so one entry's score never depends on another entry.
    """
    r, ref = float(random_score), float(reference_score)
    if not (np.isfinite(r) and np.isfinite(ref)):
        raise ValueError(f"random_score and reference_score must be finite, got {r} and {ref}")
    if ref == r:
        raise ValueError(
            f"reference_score equals random_score ({r}); the normalisation is undefined. "
            "Pick a reference policy that scores differently from the random policy."
        )
    x = np.asarray(returns, dtype=np.float64)
    out = (x - r) / (ref - r)
    return float(out) if out.ndim == 0 else out


def _as_score_matrix(scores: Any, name: str = "scores") -> np.ndarray:
    """Validate a ``[n_runs, n_tasks]`` matrix of finite scores; return it as float64."""
    a = np.asarray(scores, dtype=np.float64)
    if a.ndim != 2:
        raise ValueError(
            f"{name} must be a 2-D [n_runs, n_tasks] matrix, got shape {a.shape}; "
            "for a single task pass x[:, None]"
        )
    if a.shape[0] < 1 or a.shape[1] < 1:
        raise ValueError(f"{name} needs at least one run and one task, got shape {a.shape}")
    if not np.all(np.isfinite(a)):
        raise ValueError(f"{name} has NaN or inf values; statistics need finite scores")
    return a


def _check_boot_args(n_boot: int, alpha: float) -> None:
    if not 0.0 < alpha < 1.0:
        raise ValueError(f"alpha must be in (0, 1), got {alpha}")
    if int(n_boot) != n_boot or n_boot < 1:
        raise ValueError(f"n_boot must be a positive integer, got {n_boot}")


def aggregate_iqm(scores: Any) -> float:
    """Interquartile mean over all run x task scores of a ``[n_runs, n_tasks]`` matrix.

    Equals rliable's ``metrics.aggregate_IQM``: ``scipy.stats.trim_mean(scores, 0.25,
    axis=None)`` (pool all ``n_runs * n_tasks`` values, drop ``floor(25%)`` at each end,
    average the rest).
    """
    return float(iqm(_as_score_matrix(scores), axis=None))


def per_task_iqm(scores: Any) -> np.ndarray:
    """IQM over the runs of each task separately: ``[n_runs, n_tasks] -> [n_tasks]``."""
    return np.atleast_1d(iqm(_as_score_matrix(scores), axis=0))


def stratified_bootstrap_indices(rng: np.random.Generator, n_runs: int, n_tasks: int,
                                 n_boot: int) -> np.ndarray:
    """Run indices ``[n_boot, n_runs, n_tasks]`` of a stratified bootstrap.

    ``idx[b, :, m]`` are ``n_runs`` draws with replacement from ``0..n_runs-1``, independent
    for every task ``m`` and replicate ``b`` (rliable's ``StratifiedBootstrap``).
    """
    return rng.integers(0, n_runs, size=(n_boot, n_runs, n_tasks))


def _stratified_replicates(scores: np.ndarray, stat: Callable[[np.ndarray], np.ndarray],
                           n_boot: int, rng: np.random.Generator) -> np.ndarray:
    """``stat`` over ``n_boot`` stratified resamples of ``scores``: ``[n_boot, ...]``.

    ``stat`` maps a batch ``[b, n_runs, n_tasks]`` to ``[b, ...]``. Replicates are drawn in
    chunks (bounded memory); the chunking does not change the random stream.
    """
    n_runs, n_tasks = scores.shape
    task_idx = np.arange(n_tasks)
    chunk = max(1, _CHUNK_ELEMENTS // (n_runs * n_tasks))
    out = []
    for start in range(0, n_boot, chunk):
        b = min(chunk, n_boot - start)
        idx = stratified_bootstrap_indices(rng, n_runs, n_tasks, b)
        out.append(np.asarray(stat(scores[idx, task_idx])))
    return np.concatenate(out, axis=0)


def _percentile_interval(reps: np.ndarray, alpha: float) -> tuple[np.ndarray, np.ndarray]:
    lo, hi = np.quantile(reps, [alpha / 2.0, 1.0 - alpha / 2.0], axis=0)
    return lo, hi


def _batched_iqm_all(batch: np.ndarray) -> np.ndarray:
    return iqm(batch.reshape(batch.shape[0], -1), axis=-1)


def _batched_iqm_tasks(batch: np.ndarray) -> np.ndarray:
    return iqm(batch, axis=1)


def aggregate_iqm_ci(scores: Any, n_boot: int = DEFAULT_N_BOOT_SUITE, seed: int = 0,
                     alpha: float = 0.05) -> dict[str, Any]:
    """Aggregate and per-task IQM of a ``[n_runs, n_tasks]`` matrix with stratified intervals.

    Returns a JSON-ready dict:
        ``iqm``: :func:`aggregate_iqm` of ``scores`` (float);
        ``ci``: ``[low, high]`` stratified-bootstrap percentile interval of it (level
        ``1 - alpha``);
        ``task_iqm``: ``[n_tasks]`` list, :func:`per_task_iqm`;
        ``task_ci``: ``[n_tasks]`` list of ``[low, high]``: each task's interval from the
        same replicates (inside one task the stratified bootstrap is the ordinary run
        bootstrap);
        ``n_runs``, ``n_tasks``, ``n_boot``, ``seed``, ``alpha``.
    """
    a = _as_score_matrix(scores)
    _check_boot_args(n_boot, alpha)
    rng = np.random.default_rng(seed)

    def stat(batch: np.ndarray) -> np.ndarray:
        return np.concatenate([_batched_iqm_all(batch)[:, None], _batched_iqm_tasks(batch)], axis=1)

    reps = _stratified_replicates(a, stat, int(n_boot), rng)
    lo, hi = _percentile_interval(reps, alpha)
    task_iqm = per_task_iqm(a)
    return {
        "iqm": aggregate_iqm(a),
        "ci": [float(lo[0]), float(hi[0])],
        "task_iqm": [float(v) for v in task_iqm],
        "task_ci": [[float(lo[i + 1]), float(hi[i + 1])] for i in range(a.shape[1])],
        "n_runs": int(a.shape[0]),
        "n_tasks": int(a.shape[1]),
        "n_boot": int(n_boot),
        "seed": int(seed),
        "alpha": float(alpha),
    }


def _batched_poi(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """P(X > Y) per replicate: ``x [b, n, T]``, ``y [b, m, T]`` -> ``[b]`` (mean over tasks)."""
    gt = (x[:, :, None, :] > y[:, None, :, :]).mean(axis=(1, 2))
    eq = (x[:, :, None, :] == y[:, None, :, :]).mean(axis=(1, 2))
    return (gt + 0.5 * eq).mean(axis=-1)


def average_probability_of_improvement(scores_x: Any, scores_y: Any) -> float:
    """P(X > Y) averaged over tasks, for ``[n_x, n_tasks]`` and ``[n_y, n_tasks]`` scores.

    Per task ``m``: ``P_m = (1 / (n_x n_y)) sum_ij ([x_im > y_jm] + 0.5 [x_im == y_jm])``,
    the Mann-Whitney U statistic of X over Y divided by ``n_x n_y``: the chance that a
    random run of X beats a random run of Y on that task (ties count half). Returns the
    mean of ``P_m`` over tasks, as rliable's ``metrics.probability_of_improvement``. 0.5
    means no difference; 1 means every run of X beats every run of Y on every task.
    """
    x = _as_score_matrix(scores_x, "scores_x")
    y = _as_score_matrix(scores_y, "scores_y")
    if x.shape[1] != y.shape[1]:
        raise ValueError(
            f"scores_x has {x.shape[1]} tasks but scores_y has {y.shape[1]}; "
            "both need one column per task, in the same order"
        )
    return float(_batched_poi(x[None], y[None])[0])


def average_probability_of_improvement_ci(scores_x: Any, scores_y: Any,
                                          n_boot: int = DEFAULT_N_BOOT_SUITE, seed: int = 0,
                                          alpha: float = 0.05) -> dict[str, Any]:
    """:func:`average_probability_of_improvement` with a stratified-bootstrap interval.

    X's and Y's runs are resampled independently, each inside every task (rliable's
    ``StratifiedIndependentBootstrap``). Returns ``{"p": float, "ci": [low, high],
    "n_boot", "seed", "alpha"}``.
    """
    x = _as_score_matrix(scores_x, "scores_x")
    y = _as_score_matrix(scores_y, "scores_y")
    p = average_probability_of_improvement(x, y)
    _check_boot_args(n_boot, alpha)
    rng = np.random.default_rng(seed)
    n_tasks = x.shape[1]
    task_idx = np.arange(n_tasks)
    per_rep = x.shape[0] * y.shape[0] * n_tasks
    chunk = max(1, _CHUNK_ELEMENTS // per_rep)
    reps = []
    for start in range(0, int(n_boot), chunk):
        b = min(chunk, int(n_boot) - start)
        ix = stratified_bootstrap_indices(rng, x.shape[0], n_tasks, b)
        iy = stratified_bootstrap_indices(rng, y.shape[0], n_tasks, b)
        reps.append(_batched_poi(x[ix, task_idx], y[iy, task_idx]))
    lo, hi = _percentile_interval(np.concatenate(reps), alpha)
    return {"p": p, "ci": [float(lo), float(hi)], "n_boot": int(n_boot), "seed": int(seed),
            "alpha": float(alpha)}


def _as_taus(taus: Any) -> np.ndarray:
    t = np.asarray(taus, dtype=np.float64).reshape(-1)
    if t.size == 0 or not np.all(np.isfinite(t)):
        raise ValueError("taus must be a non-empty 1-D array of finite thresholds")
    return t


def performance_profile(scores: Any, taus: Any) -> np.ndarray:
    """Score distribution: fraction of all run x task scores strictly above each ``tau``.

    ``scores [n_runs, n_tasks]``, ``taus [n_tau]`` -> ``[n_tau]`` in ``[0, 1]``, as rliable's
    ``create_performance_profile`` with ``use_score_distribution=True``.
    """
    a = _as_score_matrix(scores)
    t = _as_taus(taus)
    return (a.reshape(-1)[:, None] > t[None, :]).mean(axis=0)


def performance_profile_ci(scores: Any, taus: Any, n_boot: int = DEFAULT_N_BOOT_SUITE,
                           seed: int = 0, alpha: float = 0.05) -> dict[str, Any]:
    """:func:`performance_profile` with pointwise stratified-bootstrap bands.

    Returns ``{"taus": [n_tau], "profile": [n_tau], "low": [n_tau], "high": [n_tau],
    "n_boot", "seed", "alpha"}`` (lists of floats): at every ``tau`` the percentile interval
    of the fraction above ``tau`` over stratified resamples of the runs.
    """
    a = _as_score_matrix(scores)
    t = _as_taus(taus)
    _check_boot_args(n_boot, alpha)
    rng = np.random.default_rng(seed)

    def stat(batch: np.ndarray) -> np.ndarray:
        flat = batch.reshape(batch.shape[0], -1)
        # One vectorised pass per threshold keeps memory at [b, n_runs * n_tasks].
        return np.stack([(flat > tau).mean(axis=1) for tau in t], axis=1)

    reps = _stratified_replicates(a, stat, int(n_boot), rng)
    lo, hi = _percentile_interval(reps, alpha)
    return {
        "taus": [float(v) for v in t],
        "profile": [float(v) for v in performance_profile(a, t)],
        "low": [float(v) for v in lo],
        "high": [float(v) for v in hi],
        "n_boot": int(n_boot),
        "seed": int(seed),
        "alpha": float(alpha),
    }
