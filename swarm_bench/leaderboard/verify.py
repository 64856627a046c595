"""Re-evaluate a submission's parameters; run no submitted code (``swarm-bench leaderboard verify``).

What it does, per task of a valid submission that ships parameters and names a
registered ``architecture``:

1. Rebuilds the network from the package's own architectures
   (``architecture.algo`` / ``belief`` / ``algo_config``, the code of this installed
   swarm-bench) and loads each seed's parameters through safetensors only
   (:func:`swarm_bench.leaderboard.params_io.load_params`, names, shapes and dtypes
   checked against the rebuilt network).
2. **Public keys.** Re-evaluates every seed on the board's public evaluation keys
   ``eval_keys(eval_seed, episodes_per_seed)``: the mean team return of each seed must
   match the claimed one within ``board.protocol.verify_tolerance`` relative to
   ``max(1, |claimed|)`` (float reassociation on another device changes the last digits;
   a different policy changes far more), and so must every episode's return, but for at
   most :data:`EPISODE_MISMATCH_SHARE` of them (another device may flip a near-tied
   action): returns shifted up and down around an unchanged mean are caught here.
3. **Held-out keys.** Evaluates the same parameters on as many episodes of keys derived
   from a maintainer secret (environment variable :data:`SECRET_ENV`, never committed),
   which no submitter can have tuned against. The record says whether the held-out
   mean (over seeds and episodes) falls inside the *public interval* (the 95% two-level
   bootstrap interval of the mean of the returns re-evaluated on the public keys,
   :func:`swarm_bench.stats.bootstrap_ci`, seeds then episodes resampled; it equals the
   interval of the claimed returns for an honest entry, and claimed returns cannot widen it).
   Because the held-out mean is itself an estimate from
   as many episodes, the entry is *flagged* only when the held-out mean's own 95%
   interval does not overlap the public interval (an honest baseline's point estimate
   fell just outside by episode noise alone).
4. ``--retrain`` (package baselines only: the architecture is registered, so the
   training code is ours): trains the same algorithm and config from scratch for the
   claimed env steps and seeds, evaluates on the public keys and records whether the
   retrained mean lies inside the public interval (and the per-seed difference, which
   is zero up to reassociation on the device class the submission was made on).

Writes the record (atomically) *beside* the submission folder, as
``<folder>.verification.json`` (:func:`verification_path`; ``--out`` names another file),
never into it: a ``verification.json`` inside a folder is accepted only where the board pins
it, so the record written into the folder made the next ``validate`` of that very folder fail
(issue 34). To publish, a maintainer copies the record into the folder as
``verification.json`` and pins both files in the board (the command prints how). The record grants
no tier by itself (anyone can write such a file): a maintainer who ran it with the
secret pins the folder in the board file (``[[pinned]]``, tier ``verified``, the sha256
of both files), and only that pin makes ``build`` publish the entry as verified; the
command prints the table to paste. ``status`` is
``"verified"`` when every task passed 2 and 3 (and 4 when asked), ``"failed"``
otherwise, ``"public-only"`` with ``--public-only`` (no secret; not counted as verified by
the board), ``"not-verifiable"`` when the submission ships no parameters or no
architecture. Exit code 0 for verified / public-only, 1 otherwise.
"""

from __future__ import annotations

import hashlib
import os
from pathlib import Path
from typing import Any

import numpy as np

#: Environment variable holding the maintainers' held-out secret.
SECRET_ENV = "SWARM_BENCH_HOLDOUT_SECRET"
#: Root of held-out evaluation keys; distinct from evaluation.EVAL_SEED_BASE and training seeds.
HOLDOUT_SEED_BASE = 0x40_1D_0B_7A
FORMAT = "swarm-bench-verification-v1"


def heldout_keys(secret: str, board_name: str, board_version: int, episodes: int):
    """``[episodes]`` PRNG keys derived from the maintainer ``secret`` and the board identity.

    Deterministic for a fixed secret; disjoint in derivation from the public
    ``evaluation.eval_keys`` (another root, then two ``fold_in`` of a SHA-256 digest).
    """
    import jax

    if not secret:
        raise ValueError(f"{SECRET_ENV} is empty; set it to the maintainers' secret or pass --public-only")
    digest = hashlib.sha256(f"{secret}|{board_name}|v{board_version}".encode()).digest()
    key = jax.random.key(HOLDOUT_SEED_BASE)
    for i in range(2):
        key = jax.random.fold_in(key, int.from_bytes(digest[4 * i: 4 * i + 4], "little"))
    return jax.random.split(key, episodes)


#: Share of a seed's episodes whose claimed return may differ from its re-evaluation beyond
#: the tolerance: on another device float reassociation can flip a near-tied action and so
#: change a whole episode; on the same device none differ.
EPISODE_MISMATCH_SHARE = 0.01


def episode_mismatches(claimed: np.ndarray, reevaluated: np.ndarray,
                       tolerance: float) -> tuple[int, float, int]:
    """``(mismatched, largest |difference|, allowed)`` of one seed's per-episode returns.

    An episode mismatches when its claimed and re-evaluated returns differ by more than
    ``tolerance * max(1, |claimed|)``; ``allowed`` is :data:`EPISODE_MISMATCH_SHARE` of the
    episodes (rounded down). Lists of different lengths mismatch everywhere.
    """
    c = np.asarray(claimed, np.float64)
    r = np.asarray(reevaluated, np.float64)
    if c.shape != r.shape:
        return int(max(c.size, r.size)), float("inf"), 0
    diff = np.abs(c - r)
    bad = diff > tolerance * np.maximum(1.0, np.abs(c))
    return int(bad.sum()), float(diff.max()) if diff.size else 0.0, int(EPISODE_MISMATCH_SHARE * c.size)


def _setup_for(task_id: str, task: dict[str, Any]):
    """``(env, setup)`` rebuilt from a submission task's ``architecture`` (our code only)."""
    from swarm_bench.baselines.run import build_from_config

    arch = task["architecture"]
    run_cfg = {"algo": arch["algo"], "belief": bool(arch["belief"]), "task_id": task_id,
               "task_overrides": {}, "task_config_hash": task["config_hash"],
               "algo_config": arch["algo_config"], "total_steps": int(task["env_steps"])}
    return build_from_config(run_cfg)


def _load_seed_params(root: Path, task: dict[str, Any], setup) -> dict[int, Any]:
    import jax

    from swarm_bench.leaderboard.params_io import load_params

    template = jax.eval_shape(setup.policy.init, jax.random.key(0))
    return {int(s): load_params(root / entry["params"]["file"], template, sha256=entry["params"]["sha256"])
            for s, entry in sorted(task["seeds"].items(), key=lambda kv: int(kv[0]))}


def _team_means(runner, params_by_seed: dict[int, Any], keys) -> dict[int, np.ndarray]:
    return {s: np.asarray(runner(p, keys)["team_return"], dtype=np.float64)
            for s, p in params_by_seed.items()}


def _retrain(setup, seeds: list[int]) -> dict[int, Any]:
    """Train ``setup`` from scratch for every seed (the package's own loop); ``{seed: params}``."""
    from swarm_bench.baselines.run import seed_slice
    from swarm_bench.baselines.train import seed_keys, vmapped_chunk, vmapped_init

    state = vmapped_init(setup, seed_keys(seeds))
    done = 0
    while done < setup.num_updates:
        n = min(setup.cfg.chunk_updates, setup.num_updates - done)
        state, _ = vmapped_chunk(setup, state, n)
        done += n
    return {s: seed_slice(state.params, i) for i, s in enumerate(seeds)}


def verify_task(root: Path, task_id: str, task: dict[str, Any], board, secret: str | None,
                retrain: bool = False, batch_size: int | None = None) -> dict[str, Any]:
    """Verification record of one task (see the module docstring); never raises on a mismatch."""
    from swarm_bench import evaluation, stats
    from swarm_bench.baselines.run import run_evaluator

    env, setup = _setup_for(task_id, task)
    params = _load_seed_params(root, task, setup)
    runner = run_evaluator(env, setup, batch_size)  # without batch_size: compiled once per configuration
    proto = board.protocol
    claimed = {int(s): np.asarray(e["returns"], dtype=np.float64) for s, e in task["seeds"].items()}
    lo, hi = stats.bootstrap_ci([claimed[s] for s in sorted(claimed)], "mean", seed=0)
    rec: dict[str, Any] = {"claimed_mean": float(np.mean([claimed[s].mean() for s in sorted(claimed)])),
                           "claimed_interval": [lo, hi], "flags": []}

    public = _team_means(runner, params, evaluation.eval_keys(proto.eval_seed, proto.episodes_per_seed))
    per_seed = {}
    for s in sorted(claimed):
        c, r = float(claimed[s].mean()), float(public[s].mean())
        mean_ok = abs(c - r) <= proto.verify_tolerance * max(1.0, abs(c))
        # Episode by episode too: returns shifted up and down around an unchanged mean
        # would pass the mean check while widening the claimed interval.
        n_bad, worst, allowed = episode_mismatches(claimed[s], public[s], proto.verify_tolerance)
        ok = mean_ok and n_bad <= allowed
        per_seed[str(s)] = {"claimed": c, "reevaluated": r, "episodes_mismatched": n_bad,
                            "max_episode_abs_diff": worst, "ok": bool(ok)}
        if not mean_ok:
            rec["flags"].append(f"seed {s}: re-evaluated mean {r:.4f} differs from the claimed {c:.4f} "
                                f"by more than the tolerance {proto.verify_tolerance} (relative)")
        if n_bad > allowed:
            rec["flags"].append(f"seed {s}: {n_bad} of {claimed[s].size} episode returns differ from their "
                                f"re-evaluation by more than the tolerance (at most {allowed} may, for "
                                f"another device's rounding; largest difference {worst:.4g})")
    rec["public"] = {"tolerance": proto.verify_tolerance, "seeds": per_seed,
                     "ok": all(v["ok"] for v in per_seed.values())}
    # The held-out and retrain checks compare against the interval of what the parameters
    # really score on the public keys (equal to the claimed one for an honest entry), so
    # claimed returns cannot widen it.
    lo, hi = stats.bootstrap_ci([np.asarray(public[s], np.float64) for s in sorted(claimed)], "mean",
                                seed=0)
    rec["public_interval"] = [lo, hi]

    if secret is not None:
        keys = heldout_keys(secret, board.name, board.version, proto.episodes_per_seed)
        held = _team_means(runner, params, keys)
        m = float(np.mean([held[s].mean() for s in sorted(held)]))
        hlo, hhi = stats.bootstrap_ci([held[s] for s in sorted(held)], "mean", seed=1)
        inside = bool(lo <= m <= hi)
        # The held-out mean is itself an estimate from as many episodes: an honest entry's
        # point can fall just outside the public interval by episode noise alone (seen
        # with a baseline). Flag only when the held-out interval misses the public one.
        # (The record's keys keep their names: "claimed" is what the claim was checked by.)
        consistent = bool(hlo <= hi and lo <= hhi)
        rec["heldout"] = {"mean": m, "interval": [hlo, hhi], "within_claimed_interval": inside,
                          "consistent_with_claim": consistent}
        if not consistent:
            rec["flags"].append(f"held-out mean {m:.3f} (interval [{hlo:.3f}, {hhi:.3f}]) is "
                                f"inconsistent with the public-key interval [{lo:.3f}, {hi:.3f}]")

    if retrain:
        new = _retrain(setup, sorted(claimed))
        again = _team_means(runner, new, evaluation.eval_keys(proto.eval_seed, proto.episodes_per_seed))
        m = float(np.mean([again[s].mean() for s in sorted(again)]))
        diff = max(abs(float(again[s].mean()) - float(claimed[s].mean())) for s in sorted(claimed))
        inside = bool(lo <= m <= hi)
        rec["retrain"] = {"mean": m, "within_claimed_interval": inside, "max_seed_abs_diff": diff}
        if not inside:
            rec["flags"].append(f"re-trained mean {m:.3f} lies outside the public-key interval "
                                f"[{lo:.3f}, {hi:.3f}]")
    rec["ok"] = not rec["flags"]
    return rec


def verification_path(folder: str | os.PathLike) -> Path:
    """Where ``verify`` writes the record of submission folder ``folder``: beside it, not in it."""
    root = Path(folder)
    return root.parent / f"{root.name}.verification.json"


def verify_submission(path: str | os.PathLike, board=None, secret: str | None = None,
                      retrain: bool = False, batch_size: int | None = None,
                      out: str | os.PathLike | None = None) -> dict[str, Any]:
    """Verify a submission folder and write its record to ``out`` (default :func:`verification_path`).

    Returns the record. The submission folder itself is never written.

    ``secret=None`` skips the held-out evaluation (status ``public-only``). Raises
    ``ValueError`` when the submission does not validate (run ``validate`` first).
    """
    import jax

    import swarm_bench
    from swarm_bench.baselines.run import device_description
    from swarm_bench.core.bounded import UnsafeFile
    from swarm_bench.core.io import atomic_write_json
    from swarm_bench.leaderboard.board import board_problems, load_board
    from swarm_bench.leaderboard.files import read_file
    from swarm_bench.leaderboard.jsonparse import parse_json_strict
    from swarm_bench.leaderboard.problems import Problems
    from swarm_bench.leaderboard.validate import validate_submission

    root = Path(path)
    try:  # the bounded reader: no symlink, no FIFO, at most MAX_SUBMISSION_BYTES (was read_bytes())
        raw = read_file(root, "submission.json")
    except UnsafeFile as exc:
        if exc.kind == "missing":
            raise ValueError(f"{root} has no submission.json; give a submission folder") from None
        raise ValueError(f"{exc}; run 'swarm-bench leaderboard validate {root}'") from None
    ok, sub = parse_json_strict(raw, "submission.json", Problems())
    if not ok or not isinstance(sub, dict):
        raise ValueError(f"{root}/submission.json is not valid JSON; run 'swarm-bench leaderboard validate'")
    board = board or load_board(sub.get("board", ""))
    bad_board = board_problems(board)  # the digests build checks, and the installed tasks' hashes
    if bad_board:
        raise ValueError(f"board {board.name} cannot be verified against: {bad_board[0]}")
    problems = validate_submission(root, board, trust=False)  # the record is rewritten below
    if problems:
        raise ValueError(f"{root} does not validate ({len(problems)} problem(s), first: "
                         f"{problems[0].problem}); "
                         "run 'swarm-bench leaderboard validate' and fix them before verifying")
    rec: dict[str, Any] = {
        "format": FORMAT,
        "submission_sha256": hashlib.sha256(raw).hexdigest(),
        "board": board.name, "board_version": board.version,
        "swarm_bench_version": swarm_bench.__version__, "jax": jax.__version__,
        "device": device_description(),
        "heldout": "run" if secret is not None else "skipped (--public-only)",
        "retrain": bool(retrain), "tasks": {}, "flags": [],
    }
    verifiable = all("architecture" in t and all("params" in e for e in t["seeds"].values())
                     for t in sub["results"].values())
    if not verifiable:
        rec["status"] = "not-verifiable"
        rec["flags"].append("the submission ships no parameters or no registered architecture for some task")
    else:
        for task_id in board.task_ids:
            t = verify_task(root, task_id, sub["results"][task_id], board, secret, retrain, batch_size)
            rec["tasks"][task_id] = t
            rec["flags"] += [f"{task_id}: {f}" for f in t["flags"]]
        if rec["flags"]:
            rec["status"] = "failed"
        else:
            rec["status"] = "verified" if secret is not None else "public-only"
    atomic_write_json(Path(out) if out is not None else verification_path(root), rec, indent=1)
    return rec


def verified_pin_toml(path: str | os.PathLike, record: str | os.PathLike | None = None) -> str:
    """The board ``[[pinned]]`` table (tier ``verified``) of a verified submission folder.

    ``record``: the verification record to pin (default: the folder's own
    ``verification.json`` when it has one, else :func:`verification_path`); it must be copied
    into the folder as ``verification.json`` byte for byte, which the pin's digest then covers.
    """
    from swarm_bench.core.bounded import read_bounded
    from swarm_bench.leaderboard.board import Pin, pin_toml
    from swarm_bench.leaderboard.files import MAX_SUBMISSION_BYTES, MAX_VERIFICATION_BYTES

    root = Path(path)
    if record is None:
        inside = root / "verification.json"
        record = inside if inside.is_file() else verification_path(root)
    sub = hashlib.sha256(read_bounded(root / "submission.json", MAX_SUBMISSION_BYTES)).hexdigest()
    ver = hashlib.sha256(read_bounded(record, MAX_VERIFICATION_BYTES)).hexdigest()
    return pin_toml(Pin(root.name, "verified", sub, ver))
