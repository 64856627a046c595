"""Sizes that cannot fit (issue 33): refused in one line before anything is allocated or compiled.

The memory estimate (``baselines.memory.estimate_run_bytes``) is checked against the arrays a
run really holds, on seeded random small configurations (shapes only: ``jax.eval_shape``, no
compile); the products that cannot fit (``hidden_size=65536 hidden_layers=16``,
``num_envs=1048576 num_steps=100000``) are refused by ``train`` without leaving anything in
``--out``; and every option that sizes an array (``eval --n-boot``, ``--seeds``, experiment
``seeds``, ``render --episodes/--max-steps/--size``) has a cap, with no echoed value past 80
characters.
"""

from __future__ import annotations

import math
import random
import re
import time

import jax
import pytest

from swarm_bench import cli
from swarm_bench.baselines import memory
from swarm_bench.baselines.create_run import MAX_SEEDS, new_run
from swarm_bench.baselines.loading import state_template
from swarm_bench.baselines.run_dir import seeds_text

#: The small settings of tests/test_train_cli.py (same task, same kind of network).
BASE = {"num_envs": 8, "num_steps": 8, "num_minibatches": 2, "update_epochs": 1, "hidden_size": 16,
        "chunk_updates": 1}


def _nbytes(tree) -> int:
    return sum(math.prod(x.shape) * x.dtype.itemsize for x in jax.tree.leaves(tree)
               if not jax.dtypes.issubdtype(x.dtype, jax.dtypes.prng_key))


def _setup(algo: str, seeds: int, **algo_ov):
    _, _, setup = new_run("catmouse-grid", {}, algo, {**BASE, **algo_ov}, list(range(seeds)), 256,
                          eval_episodes=0)
    return setup


def _one_line(capsys) -> str:
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "Traceback" not in err, err
    return err


def _echoes_are_short(msg: str) -> None:
    """No number or word of a message is longer than 80 characters (a value echoed whole)."""
    assert max(len(w) for w in re.split(r"[\s,()\[\]]+", msg)) <= 80, msg


def _random_configs(n: int, seed: int):
    rng = random.Random(seed)
    for _ in range(n):
        yield (rng.choice(["ippo", "mappo"]), rng.randint(1, 3),
               {"hidden_size": rng.choice([8, 16, 32]), "hidden_layers": rng.randint(1, 3),
                "num_envs": rng.choice([2, 4, 8]), "num_steps": rng.choice([2, 4, 8])})


@pytest.mark.parametrize("algo, seeds, ov", list(_random_configs(4, seed=33)))
def test_the_estimate_is_a_lower_bound_of_the_real_arrays(algo, seeds, ov):
    """Parameters and optimiser state, and the rollout buffer, against their real shapes: an
    estimate above them would refuse runs that fit."""
    setup = _setup(algo, seeds, **ov)
    est = memory.estimate_run_bytes(setup, seeds)
    state = state_template(setup, list(range(seeds)))
    assert est["parameters"] <= _nbytes((state.params, state.opt_state))
    assert est["parameters"] >= 3 * _nbytes(state.params) * 0.99  # weights and Adam's two moments
    first = lambda tree: jax.tree.map(lambda x: x[0], tree)  # seed 0 of the seed-vmapped state
    traj = jax.eval_shape(lambda st: setup.rollout(setup.env, setup.policy, first(st.params), first(st.env),
                                                   setup.cfg.num_steps)[1], state)
    assert 0 < est["rollout"] <= _nbytes(traj) * seeds
    assert est["total"] == est["parameters"] + est["rollout"] + est["batch"]
    # Doubling any size makes the estimate grow.
    for key in ("hidden_size", "num_envs", "num_steps"):
        bigger = memory.estimate_run_bytes(_setup(algo, seeds, **{**ov, key: 2 * ov[key]}), seeds)
        assert bigger["total"] > est["total"], key
    assert memory.estimate_run_bytes(setup, seeds + 1)["total"] > est["total"]


@pytest.mark.parametrize("over", [["hidden_size=65536", "hidden_layers=16"],
                                  ["num_envs=1048576", "num_steps=100000"]])
def test_sizes_that_cannot_fit_are_refused_before_the_run_directory(tmp_path, capsys, over):
    out = tmp_path / "run"
    t = time.time()
    assert cli.main(["train", "catmouse-grid", *over, "--steps", "1000", "--no-progress",
                     "--out", str(out)]) == 2
    got = capsys.readouterr()
    err = got.err
    assert err.count("\n") == 1 and "Traceback" not in err, err
    assert "needs at least" in err and "holds" in err and "make these smaller" in err, err
    assert over[0].split("=")[0] in err and over[1].split("=")[0] in err
    _echoes_are_short(err)
    assert not out.exists()  # nothing left: the same command with smaller sizes is not refused
    assert "training" not in got.out  # no start banner for a run that never starts
    assert time.time() - t < 60  # nothing compiled (the JAX OverflowError came after 19.6 s)


def test_generated_sizes_against_a_small_device(monkeypatch):
    """Seeded random sizes on a device of 64 MiB: refused exactly when the estimate is larger,
    in one line with short echoes."""
    monkeypatch.setattr(memory, "device_memory_bytes", lambda: (64 << 20, "test device memory"))
    import swarm_bench
    from swarm_bench.baselines.config import algo_config
    from swarm_bench.baselines.train import make_setup

    env = swarm_bench.make("catmouse-grid")
    rng = random.Random(34)
    seen = set()
    for _ in range(6):
        ov = {"hidden_size": rng.choice([16, 1024, 4096]), "hidden_layers": rng.randint(1, 4),
              "num_envs": rng.choice([8, 512, 4096]), "num_steps": rng.choice([8, 64, 256])}
        seeds = rng.randint(1, 4)
        setup = make_setup(env, "ippo", algo_config("ippo", {**BASE, **ov}), 256)  # new_run would check it
        need = memory.estimate_run_bytes(setup, seeds)["total"]
        try:
            memory.check_run_fits(setup, seeds)
            seen.add("fits")
            assert need <= 64 << 20
        except ValueError as exc:
            seen.add("refused")
            assert need > 64 << 20 and "\n" not in str(exc) and "test device memory" in str(exc)
            _echoes_are_short(str(exc))
    assert seen == {"fits", "refused"}  # the draws fall on both sides


def test_option_caps_are_one_line_errors(tmp_path, capsys):
    run = tmp_path / "nothing"
    run.mkdir()
    for argv, word in (
            (["eval", "catmouse-grid", "--policy", "greedy", "--n-boot", "1000000000", "--out", str(run)],
             "--n-boot must be in [1, 100,000]"),
            (["eval", "catmouse-grid", "--policy", "greedy", "--seeds", "100000", "--out", str(run)],
             "--seeds must be in [1, 1,000]"),
            (["eval", "catmouse-grid", "--policy", "greedy", "--episodes", str(10 ** 400), "--out", str(run)],
             "an integer of about 401 digits"),
            (["train", "catmouse-grid", "--seeds", "100000", "--out", str(tmp_path / "t")],
             f"--seeds must be in [1, {MAX_SEEDS}]"),
            (["render", "catmouse-grid", "--max-steps", "1000000000", "--out", str(tmp_path / "x.gif")],
             "past catmouse-grid-v0's own episode limit"),
            (["render", "catmouse-grid", "--episodes", "1000000000", "--max-steps", "1000000000",
              "--out", str(tmp_path / "x.gif")], "--episodes must be in [1, 100]"),
            (["render", "catmouse-grid", "--episodes", "100", "--out", str(tmp_path / "x.gif"),
              "max_steps=1000"], "a video holds at most 20,000"),
            (["render", "catmouse-grid", "--size", "100000", "--out", str(tmp_path / "x.gif")],
             "--size must be in [32, 2048]"),
            (["render", "catmouse-grid", "--size", "480", "--out", str(tmp_path / "x.png")],
             "stills (.png"),
    ):
        assert cli.main(argv) == 2, argv
        err = _one_line(capsys)
        assert word in err, (argv, err)
        _echoes_are_short(err)
    assert list(run.iterdir()) == [] and not (tmp_path / "t").exists() and not (tmp_path / "x.gif").exists()


def test_seed_lists_are_echoed_short():
    rng = random.Random(35)
    for _ in range(50):
        n = rng.choice([1, 3, 10, 30, 1000, 100_000])
        start = rng.randint(0, 2**31 - 1 - n)
        seeds = (list(range(start, start + n)) if rng.random() < 0.5
                 else rng.sample(range(2**31 - 1), min(n, 5000)))
        text = seeds_text(seeds)
        assert len(text) <= 80 and str(len(seeds)) in text or text == repr(seeds), text
        assert str(seeds[0]) in text


EXPERIMENT = """
format = "swarm-bench-experiment-v1"
title = "caps"
seeds = {seeds}
env_steps = 64
tasks = ["catmouse-grid"]
algorithms = ["ippo"]
[[experiment]]
name = "one"
base = {base}
variants = [{{}}]
labels = ["default"]
"""


@pytest.mark.parametrize("seeds, base, word", [
    ("100000000", "{ grid_size = 3 }", "seeds must be a count in [1, 1024]"),
    ("[" + ", ".join(map(str, range(2000))) + "]", "{ grid_size = 3 }", "a list of at most 1024"),
    ("2", "{ x = " + "[" * 5000 + "]" * 5000 + " }", "nested too deeply"),
    ("2", "{ x = " + "{ a = " * 5000 + "1" + " }" * 5000 + " }", "nested too deeply"),
])
def test_experiment_file_sizes_are_one_line_errors(tmp_path, seeds, base, word):
    from swarm_bench.experiments import load_plan

    path = tmp_path / "caps.toml"
    path.write_text(EXPERIMENT.format(seeds=seeds, base=base))
    with pytest.raises(ValueError, match=re.escape(word)) as exc:
        load_plan(path)
    assert "\n" not in str(exc.value) and str(path) in str(exc.value)
    # The file's own path is named, not echoed (pytest's temporary paths exceed 80 characters
    # under xdist); every value the message repeats must be short.
    _echoes_are_short(str(exc.value).replace(str(path), "FILE"))
