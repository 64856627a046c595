"""Leaderboard boards, the submission schema and the validator: every rejection has a crafted case.

Submissions here are built by hand (synthetic returns, small parameter files written with
``params_io.save_params``) against a board written into ``tmp_path`` (2 seeds, 4 episodes),
so no training is needed.
"""

from __future__ import annotations

import copy
import hashlib
import json
import os
import tomllib
from pathlib import Path

import numpy as np
import pytest

import swarm_bench
from swarm_bench.cli import main
from swarm_bench.leaderboard import board as board_mod
from swarm_bench.leaderboard import files, schema, validate
from swarm_bench.leaderboard.board import check_installed_hashes, load_board
from swarm_bench.leaderboard.params_io import save_params
from swarm_bench.leaderboard.validate import validate_submission

TASKS = ("catmouse-grid-v0", "lumberjacks-grid-v0", "catmouse-continuous-v0")
HASHES = {"catmouse-grid-v0": "7bffe1dec29f", "lumberjacks-grid-v0": "4231475ce420",
          "catmouse-continuous-v0": "1cd17278054a"}
EPISODES = 4
#: What each task can pay in one episode (swarm_bench.leaderboard.bounds, default parameters).
RANGES = {"catmouse-grid-v0": (-100.0, 120.0), "lumberjacks-grid-v0": (-200.0, 120.0),
          "catmouse-continuous-v0": (-40.0, 120.0)}


def board_text(name: str = "test-board", min_seeds: int = 2, episodes: int = EPISODES,
               hashes: dict[str, str] | None = None, budget: int = 1000, extra: str = "",
               reference: float = 10.0) -> str:
    hashes = hashes or HASHES
    tasks = "".join(
        f'\n[[tasks]]\nid = "{t}"\nconfig_hash = "{h}"\nenv_steps = {budget}\n'
        f'return_range = {list(RANGES.get(t, (-1000.0, 1000.0)))}\n'
        f'[tasks.reference]\nrandom = -5.0\nreference = {reference}\nreference_name = "ippo"\n'
        for t, h in hashes.items())
    text = (f'name = "{name}"\nversion = 1\ndescription = "test"\nmetric = "team_return"\n'
            f'min_seeds = {min_seeds}\nswarm_bench_versions = ["{swarm_bench.__version__}"]\n{extra}'
            f'[protocol]\nepisodes_per_seed = {episodes}\neval_seed = 0\nverify_tolerance = 1e-3\n{tasks}')
    # Recorded like a real board's (validate checks the board's own digests too).
    try:
        board = board_mod.parse_board(tomllib.loads(text))
    except (ValueError, tomllib.TOMLDecodeError):
        return text  # a deliberately broken board: left as it is
    return (f'pins_digest = "{board_mod.pins_digest(board.pins)}"\n' + text
            + f'\n[[versions]]\nversion = 1\ndigest = "{board.digest}"\n')


def write_board(tmp_path: Path, **kw) -> board_mod.Board:
    name = kw.get("name", "test-board")
    path = tmp_path / f"{name}.toml"
    path.write_text(board_text(**kw))
    return load_board(path)


@pytest.fixture
def board(tmp_path):
    return write_board(tmp_path)


def _params(seed: int) -> dict:
    rng = np.random.default_rng(seed)
    return {"actor": {"params": {"Dense_0": {"kernel": rng.normal(size=(3, 4)).astype(np.float32),
                                             "bias": np.zeros(4, np.float32)}}}}


def make_submission(root: Path, n_seeds: int = 2, with_params: bool = True, name: str = "20261214_my-method"):
    """A valid submission folder for the test board; returns (folder, submission dict)."""
    folder = root / "subs" / name
    folder.mkdir(parents=True)
    results = {}
    for t in TASKS:
        seeds = {}
        for k in range(n_seeds):
            # Grid tasks pay whole numbers (validate checks it); the continuous task fractions.
            entry = {"returns": [float(k + i) / (1 if "grid" in t else 3) for i in range(EPISODES)]}
            if with_params:
                rel = f"params/{t}/seed_{k}.safetensors"
                sha = save_params(folder / rel, _params(k), {"task_id": t, "algo": "ippo", "seed": k})
                entry["params"] = {"file": rel, "sha256": sha}
            seeds[str(k)] = entry
        results[t] = {"config_hash": HASHES[t], "env_steps": 1000, "wall_clock_s": 12.5,
                      "eval": {"episodes": EPISODES, "eval_seed": 0},
                      "architecture": {"algo": "ippo", "belief": False, "algo_config": {"lr": 0.0005}},
                      "seeds": seeds}
    sub = {"schema_version": 1, "board": "test-board",
           "method": {"name": "My method", "slug": "my-method", "description": "text"},
           "code": {"url": "https://github.com/example/method", "commit": "0123abc"},
           "licence": "Apache-2.0", "swarm_bench_version": swarm_bench.__version__,
           "software": {"jax": "0.10.2", "jaxlib": "0.10.2"}, "devices": "cpu: cpu (1 device(s))",
           "hyperparameters": {"lr": 0.0005, "layers": [128, 128], "nested": {"a": None}},
           "results": results}
    write(folder, sub)
    return folder, sub


def write(folder: Path, sub) -> None:
    (folder / "submission.json").write_text(json.dumps(sub, indent=1))


def problems_at(probs, where: str, word: str = "") -> list:
    return [p for p in probs if p.where == where and word.lower() in p.problem.lower()]


def assert_problem(probs, where: str, word: str = "") -> None:
    hits = problems_at(probs, where, word)
    assert hits, f"no problem at {where!r} containing {word!r}; got:\n" + "\n".join(map(str, probs))
    assert all(p.fix for p in hits)


G = '$.results["catmouse-grid-v0"]'


# --- boards ----------------------------------------------------------------------------------------

def test_real_board_loads_and_matches_installed_tasks():
    b = load_board("swarm-300k")
    assert b.task_ids == TASKS and b.min_seeds == 5 and b.protocol.episodes_per_seed == 1000
    assert [t.config_hash for t in b.tasks] == [HASHES[t] for t in TASKS]
    assert all(t.env_steps == 300_000 for t in b.tasks)
    # The fixed reference scores are the IPPO baseline entry's means (to the 3 decimals written).
    sub = json.loads((board_mod.submissions_dir() / "20261214_ippo" / "submission.json").read_text())
    for t in b.tasks:
        seeds = sub["results"][t.id]["seeds"].values()
        mean = sum(sum(e["returns"]) / len(e["returns"]) for e in seeds) / len(seeds)
        assert t.reference.reference_name == "ippo" and abs(t.reference.reference - mean) < 1e-3
    assert b.baseline_submissions == ("20261214_ppo", "20261214_ippo", "20261214_ippo-belief",
                                      "20261214_mappo")
    assert board_mod.boards_dir() / "swarm-300k.toml" == Path(b.source)
    assert load_board(b.source) == b
    assert check_installed_hashes(b) == []
    with pytest.raises(KeyError):
        b.task("nope-v0")


@pytest.mark.parametrize("mutate, match", [
    (lambda s: s.replace("reference = 10.0", "reference = -5.0", 1), "reference == random"),
    (lambda s: s.replace("metric =", 'colour = "red"\nmetric ='), "unknown key"),
    (lambda s: s.replace("[[tasks]]\nid", '[[tasks]]\nbogus = 1\nid', 1), "unknown key"),
    (lambda s: s.replace("min_seeds = 2\n", ""), "missing key"),
    (lambda s: s.replace('id = "catmouse-grid-v0"', 'id = "Cat_Mouse"'), "not a valid"),
    (lambda s: s.replace('config_hash = "7bffe1dec29f"', 'config_hash = "XYZ"'), "config hash"),
    (lambda s: s.replace("env_steps = 1000", "env_steps = 0", 1), ">= 1"),
    (lambda s: s.replace("min_seeds = 2", 'min_seeds = "2"'), "integer"),
    (lambda s: s.replace("eval_seed = 0", "eval_seed = true"), "integer"),
    (lambda s: s.replace("verify_tolerance = 1e-3", "verify_tolerance = nan"), "finite"),
    (lambda s: s.replace('metric = "team_return"', 'metric = "catch_rate"'), "unsupported metric"),
    (lambda s: s.replace('version = 1', 'version = 1\nbaseline_submissions = ["20261214_ippo"]'),
     "pinned by content"),
    (lambda s: s + s[s.index("[[tasks]]"):s.index("[[tasks]]", s.index("[[tasks]]") + 1)], "more than once"),
    (lambda s: s.replace("[protocol]", "[protocol"), "not valid TOML"),
])
def test_board_rejections(tmp_path, mutate, match):
    path = tmp_path / "test-board.toml"
    path.write_text(mutate(board_text()))
    with pytest.raises(ValueError, match=match):
        load_board(path)


def test_board_name_lookup_and_file_name(tmp_path):
    (tmp_path / "other.toml").write_text(board_text())
    with pytest.raises(ValueError, match="rename the file"):
        load_board(tmp_path / "other.toml")
    with pytest.raises(ValueError, match="unknown board 'no-such-board'"):
        load_board("no-such-board")
    with pytest.raises(ValueError, match="not valid"):
        load_board("Bad Name")


def test_installed_hash_check_reports_mismatch(tmp_path):
    b = write_board(tmp_path, hashes={**HASHES, "catmouse-grid-v0": "0" * 12})
    msgs = check_installed_hashes(b)
    assert len(msgs) == 1 and "catmouse-grid-v0" in msgs[0] and "7bffe1dec29f" in msgs[0]


# --- schema file ---------------------------------------------------------------------------------

def test_committed_schema_is_generated():
    assert schema.schema_path().read_text() == schema.schema_text()
    sch = json.loads(schema.schema_text())
    assert sch["$schema"] == "https://json-schema.org/draft/2020-12/schema"


def test_valid_submission_conforms_to_schema_and_passes(tmp_path, board):
    folder, sub = make_submission(tmp_path)
    probs = validate.Problems()
    validate.check_schema(sub, json.loads(schema.schema_path().read_text()), "$", probs)
    assert probs == []
    assert validate_submission(folder, board) == []
    no_params, _ = make_submission(tmp_path / "b", with_params=False)
    assert validate_submission(no_params, board) == []


# --- JSON-level problems -------------------------------------------------------------------------

def test_duplicate_keys_and_non_finite_numbers(tmp_path, board):
    folder, sub = make_submission(tmp_path)
    text = json.dumps(sub)
    text = text.replace('"licence": "Apache-2.0"', '"licence": "Apache-2.0", "licence": "MIT"')
    text = text.replace('"wall_clock_s": 12.5', '"wall_clock_s": NaN', 1)
    text = text.replace('"returns": [0.0', '"returns": [Infinity', 1)
    text = text.replace('"lr": 0.0005, "layers"', '"lr": 1e999, "layers"')
    (folder / "submission.json").write_text(text)
    probs = validate_submission(folder, board)
    assert_problem(probs, "$.licence", "duplicate key")
    assert_problem(probs, f"{G}.wall_clock_s", "NaN")
    assert_problem(probs, f'{G}.seeds["0"].returns[0]', "Infinity")
    assert_problem(probs, "$.hyperparameters.lr", "not finite")


def test_invalid_json_and_encoding(tmp_path, board):
    folder, _ = make_submission(tmp_path)
    (folder / "submission.json").write_text('{"schema_version": 1,')
    assert_problem(validate_submission(folder, board), "submission.json", "not valid JSON")
    (folder / "submission.json").write_bytes(b'{"a": "\xff"}')
    assert_problem(validate_submission(folder, board), "submission.json", "UTF-8")
    (folder / "submission.json").unlink()
    assert_problem(validate_submission(folder, board), "submission.json", "missing")


def test_unknown_missing_and_wrong_type_keys_at_every_level(tmp_path, board):
    folder, sub = make_submission(tmp_path)
    sub["extra_top"] = 1
    sub["method"]["tagline"] = "x"
    del sub["code"]["commit"]
    sub["software"]["tensorflow"] = "2"
    sub["results"]["catmouse-grid-v0"]["eval"]["gamma"] = 0.99
    sub["results"]["catmouse-grid-v0"]["seeds"]["0"]["notes"] = "x"
    sub["results"]["catmouse-grid-v0"]["seeds"]["1"]["params"]["size"] = 3
    sub["results"]["catmouse-grid-v0"]["architecture"]["layers"] = 2
    del sub["results"]["lumberjacks-grid-v0"]["wall_clock_s"]
    sub["results"]["lumberjacks-grid-v0"]["env_steps"] = 1000.0
    sub["results"]["lumberjacks-grid-v0"]["seeds"]["0"]["returns"][1] = "3"
    sub["schema_version"] = 2
    sub["devices"] = ["cpu"]
    sub["hyperparameters"] = [1]
    write(folder, sub)
    probs = validate_submission(folder, board)
    L = '$.results["lumberjacks-grid-v0"]'
    for where in ("$.extra_top", "$.method.tagline", "$.software.tensorflow", f"{G}.eval.gamma",
                  f'{G}.seeds["0"].notes', f'{G}.seeds["1"].params.size', f"{G}.architecture.layers"):
        assert_problem(probs, where, "unknown key")
    assert_problem(probs, "$.code.commit", "missing")
    assert_problem(probs, f"{L}.wall_clock_s", "missing")
    assert_problem(probs, f"{L}.env_steps", "expected a JSON integer")
    assert_problem(probs, f'{L}.seeds["0"].returns[1]', "expected a JSON number")
    assert_problem(probs, "$.schema_version", "must be 1")
    assert_problem(probs, "$.devices", "expected a JSON string")
    assert_problem(probs, "$.hyperparameters", "expected a JSON object")


def test_schema_keywords_read_strictly(tmp_path):
    # jsonschema's defaults would accept all three; the board's files mean them strictly.
    _, sub = make_submission(tmp_path)
    sub["schema_version"] = 1.0                       # a float is not the format version 1
    sub["method"]["slug"] += "\n"                     # Python's $ would match before the newline
    seeds = sub["results"]["catmouse-grid-v0"]["seeds"]
    seeds["x"] = {"returns": "not checked"}          # an invalid key name is the one problem
    probs = validate.Problems()
    validate.check_schema(sub, json.loads(schema.schema_path().read_text()), "$", probs)
    assert_problem(probs, "$.schema_version", "must be 1")
    assert_problem(probs, "$.method.slug", "does not match")
    assert_problem(probs, f"{G}.seeds.x", "does not match")
    assert [p for p in probs if p.where.startswith(f"{G}.seeds.x")] == \
        [p for p in probs if p.where == f"{G}.seeds.x"] and len(probs) == 3


# --- board-dependent problems --------------------------------------------------------------------

def test_seeds_cherry_picked_too_few_and_unequal(tmp_path, board):
    folder, sub = make_submission(tmp_path, n_seeds=3, with_params=False)
    seeds = sub["results"]["catmouse-grid-v0"]["seeds"]
    seeds["3"] = seeds.pop("2")                                    # {0, 1, 3}
    sub["results"]["lumberjacks-grid-v0"]["seeds"].pop("2")        # 2 seeds, others 3
    sub["results"]["catmouse-continuous-v0"]["seeds"]["01"] = seeds["0"]
    write(folder, sub)
    probs = validate_submission(folder, board)
    assert_problem(probs, f"{G}.seeds", "not exactly 0..2 (missing [2])")
    assert_problem(probs, "$.results", "different numbers of seeds")
    assert_problem(probs, '$.results["catmouse-continuous-v0"].seeds["01"]', "does not match")
    one, _ = make_submission(tmp_path / "one", n_seeds=1, with_params=False)
    assert_problem(validate_submission(one, board), f"{G}.seeds", "at least 2")


def test_hash_budget_protocol_returns_and_version(tmp_path, board):
    folder, sub = make_submission(tmp_path, with_params=False)
    g = sub["results"]["catmouse-grid-v0"]
    g["config_hash"] = "0123456789ab"
    g["env_steps"] = 1001
    g["eval"] = {"episodes": 5, "eval_seed": 1}
    g["seeds"]["1"]["returns"] = g["seeds"]["1"]["returns"][:-1]
    sub["results"]["lumberjacks-grid-v0"]["env_steps"] = 0
    sub["swarm_bench_version"] = "9.9.9"
    write(folder, sub)
    probs = validate_submission(folder, board)
    assert_problem(probs, f"{G}.config_hash", "differs from the board's")
    assert_problem(probs, f"{G}.config_hash", "differs from the installed task's")
    assert_problem(probs, f"{G}.env_steps", "exceed the board budget")
    assert_problem(probs, '$.results["lumberjacks-grid-v0"].env_steps', "must be >= 1")
    assert_problem(probs, f"{G}.eval.episodes", "5 episodes")
    assert_problem(probs, f"{G}.eval.eval_seed", "key set 1")
    assert_problem(probs, f'{G}.seeds["1"].returns', "3 returns")
    assert_problem(probs, "$.swarm_bench_version", "not accepted")


def test_installed_hash_differs_from_board(tmp_path):
    # A board whose hash is not what the installed task computes: a submission claiming it
    # matches the board but not the installation.
    fake = write_board(tmp_path, hashes={**HASHES, "catmouse-grid-v0": "aaaaaaaaaaaa"})
    folder, sub = make_submission(tmp_path, with_params=False)
    sub["results"]["catmouse-grid-v0"]["config_hash"] = "aaaaaaaaaaaa"
    write(folder, sub)
    probs = validate_submission(folder, fake)
    assert_problem(probs, f"{G}.config_hash", "installed task's 7bffe1dec29f")
    assert not problems_at(probs, f"{G}.config_hash", "board's")


def test_tasks_missing_or_not_on_board_and_unknown_board(tmp_path, board):
    folder, sub = make_submission(tmp_path, with_params=False)
    sub["results"]["catmouse-grid-v1"] = sub["results"].pop("catmouse-grid-v0")
    write(folder, sub)
    probs = validate_submission(folder, board)
    assert_problem(probs, G, "has no results")
    assert_problem(probs, '$.results["catmouse-grid-v1"]', "not on board")
    sub["board"] = "no-such-board"
    write(folder, sub)
    assert_problem(validate_submission(folder), "$.board", "unknown board")
    assert_problem(validate_submission(folder, board), "$.board", "validating against board")


def test_folder_name_slug_and_date(tmp_path, board):
    folder, sub = make_submission(tmp_path, with_params=False, name="20261399_My_Method")
    sub["method"]["slug"] = "My_Method"
    write(folder, sub)
    probs = validate_submission(folder, board)
    assert_problem(probs, ".", "not <yyyymmdd>_<slug>")
    assert_problem(probs, "$.method.slug", "does not match")
    bad_date, _ = make_submission(tmp_path / "d", with_params=False, name="20261399_my-method")
    assert_problem(validate_submission(bad_date, board), ".", "not a valid date")
    other, sub = make_submission(tmp_path / "o", with_params=False, name="20261214_other")
    assert_problem(validate_submission(other, board), "$.method.slug", "differs from the folder's slug")


@pytest.mark.parametrize("url, word", [
    ("http://github.com/a/b", "does not match"),
    ("https://user:pw@github.com/a/b", "credentials"),
    ("https://github.com/a b", "whitespace"),
    ("javascript:alert(1)", "not https"),
    ("https://github.com/a\u0007b", "control"),
])
def test_bad_code_url(tmp_path, board, url, word):
    folder, sub = make_submission(tmp_path, with_params=False)
    sub["code"]["url"] = url
    write(folder, sub)
    probs = validate_submission(folder, board)
    assert problems_at(probs, "$.code.url", word), probs


@pytest.mark.parametrize("commit", ["xyz1234", "ABCDEF1", "abc12", "a" * 41])
def test_bad_commit(tmp_path, board, commit):
    folder, sub = make_submission(tmp_path, with_params=False)
    sub["code"]["commit"] = commit
    write(folder, sub)
    assert problems_at(validate_submission(folder, board), "$.code.commit")


def test_architecture_checks(tmp_path, board):
    folder, sub = make_submission(tmp_path, with_params=False)
    sub["results"]["catmouse-grid-v0"]["architecture"]["algo"] = "qmix"
    sub["results"]["lumberjacks-grid-v0"]["architecture"]["belief"] = True
    sub["results"]["catmouse-continuous-v0"]["architecture"]["algo_config"] = {"learning_rate": 1}
    write(folder, sub)
    probs = validate_submission(folder, board)
    assert_problem(probs, f"{G}.architecture.algo", "not a swarm-bench baseline")
    assert_problem(probs, '$.results["lumberjacks-grid-v0"].architecture.belief', "belief")
    assert_problem(probs, '$.results["catmouse-continuous-v0"].architecture.algo_config', "unknown key")


# --- files ---------------------------------------------------------------------------------------

P0 = "params/catmouse-grid-v0/seed_0.safetensors"


def test_params_paths_that_leave_the_folder(tmp_path, board):
    folder, sub = make_submission(tmp_path)
    seeds = sub["results"]["catmouse-grid-v0"]["seeds"]
    seeds["0"]["params"]["file"] = "../../outside.safetensors"
    seeds["1"]["params"]["file"] = "/etc/passwd"
    lj = sub["results"]["lumberjacks-grid-v0"]["seeds"]
    lj["0"]["params"]["file"] = "params\\lumberjacks-grid-v0\\seed_0.safetensors"
    lj["1"]["params"]["file"] = "params/lumberjacks-grid-v0/seed_0.safetensors"  # another seed's file
    write(folder, sub)
    probs = validate_submission(folder, board)
    for k in ("0", "1"):
        assert_problem(probs, f'{G}.seeds["{k}"].params.file', "leaves the submission folder")
    assert_problem(probs, '$.results["lumberjacks-grid-v0"].seeds["0"].params.file', "leaves")
    assert_problem(probs, '$.results["lumberjacks-grid-v0"].seeds["1"].params.file', "not the file name")
    # The files those entries should have named are now unreferenced.
    assert_problem(probs, P0, "not referenced")


def test_symlinks_are_rejected(tmp_path, board):
    folder, _ = make_submission(tmp_path)
    secret = tmp_path / "secret.safetensors"
    secret.write_bytes((folder / P0).read_bytes())
    (folder / P0).unlink()
    os.symlink(secret, folder / P0)
    probs = validate_submission(folder, board)
    assert_problem(probs, P0, "symbolic link")
    # A symlinked params folder (escaping through a parent) is rejected as well.
    other, _ = make_submission(tmp_path / "b")
    real = tmp_path / "elsewhere"
    os.replace(other / "params", real)
    os.symlink(real, other / "params")
    probs = validate_submission(other, board)
    assert_problem(probs, "params", "symbolic link")
    assert_problem(probs, P0, "not a regular file inside")


def test_sha_mismatch_missing_corrupt_and_wrong_metadata(tmp_path, board):
    folder, sub = make_submission(tmp_path)
    seeds = sub["results"]["catmouse-grid-v0"]["seeds"]
    seeds["0"]["params"]["sha256"] = "0" * 64
    (folder / "params/catmouse-grid-v0/seed_1.safetensors").unlink()
    garbage = b"\x10\x00\x00\x00\x00\x00\x00\x00{not json at all}" + b"\x00" * 8
    lj = "params/lumberjacks-grid-v0/seed_0.safetensors"
    (folder / lj).write_bytes(garbage)
    lj_seed = sub["results"]["lumberjacks-grid-v0"]["seeds"]["0"]
    lj_seed["params"]["sha256"] = hashlib.sha256(garbage).hexdigest()
    # A well-formed file of the wrong seed (metadata says seed 0) under seed 1's name.
    cc = "params/catmouse-continuous-v0/seed_1.safetensors"
    sha = save_params(folder / cc, _params(0),
                      {"task_id": "catmouse-continuous-v0", "algo": "ippo", "seed": 0})
    sub["results"]["catmouse-continuous-v0"]["seeds"]["1"]["params"]["sha256"] = sha
    write(folder, sub)
    probs = validate_submission(folder, board)
    assert_problem(probs, P0, "sha256 is")
    assert_problem(probs, "params/catmouse-grid-v0/seed_1.safetensors", "missing")
    assert_problem(probs, lj, "not a valid safetensors")
    assert_problem(probs, cc, "metadata 'seed'")


def test_float64_tensor_rejected(tmp_path, board):
    from safetensors.numpy import save

    folder, sub = make_submission(tmp_path)
    data = save({"w": np.zeros(3, np.float64)}, metadata={"format": "swarm-bench-params-v1", "algo": "ippo",
                                                          "task_id": "catmouse-grid-v0", "seed": "0"})
    (folder / P0).write_bytes(data)
    sub["results"]["catmouse-grid-v0"]["seeds"]["0"]["params"]["sha256"] = hashlib.sha256(data).hexdigest()
    write(folder, sub)
    assert_problem(validate_submission(folder, board), P0, "not float32")


def test_disallowed_and_unreferenced_files(tmp_path, board):
    folder, sub = make_submission(tmp_path)
    (folder / "README.md").write_text("hi")
    (folder / ".DS_Store").write_bytes(b"x")
    (folder / "code").mkdir()
    (folder / "code" / "train.py").write_text("import os")
    (folder / "params" / "catmouse-grid-v0" / "notes.txt").write_text("x")
    (folder / "params" / "not-a-task").mkdir()
    os.mkfifo(folder / "params" / "catmouse-grid-v0" / "pipe")
    del sub["results"]["catmouse-grid-v0"]["seeds"]["1"]["params"]
    write(folder, sub)
    probs = validate_submission(folder, board)
    assert_problem(probs, "README.md", "not allowed")
    assert_problem(probs, ".DS_Store", "not allowed")
    assert_problem(probs, "code/", "folder not allowed")
    assert not problems_at(probs, "code/train.py")  # the rejected folder is reported once
    assert_problem(probs, "params/catmouse-grid-v0/notes.txt", "not allowed")
    assert_problem(probs, "params/not-a-task/", "folder not allowed")
    assert_problem(probs, "params/catmouse-grid-v0/pipe", "not a regular file")
    assert_problem(probs, "params/catmouse-grid-v0/seed_1.safetensors", "not referenced")
    (folder / "verification.json").write_text('{"format": "other"}')
    assert_problem(validate_submission(folder, board), "verification.json", "swarm-bench-verification-v1")


def test_size_limits(tmp_path, board, monkeypatch):
    folder, sub = make_submission(tmp_path)
    monkeypatch.setattr(files, "MAX_SUBMISSION_BYTES", 1000)
    assert_problem(validate_submission(folder, board), "submission.json", "more than the limit 1000")
    monkeypatch.undo()
    # A sparse 17 MiB params file: over the per-file limit (never read).
    big = folder / "params/catmouse-grid-v0/seed_1.safetensors"
    with open(big, "r+b") as fh:
        fh.truncate(17 * validate.MIB)
    probs = validate_submission(folder, board)
    assert_problem(probs, str(big.relative_to(folder)), "more than the limit")
    monkeypatch.setattr(files, "MAX_DIR_BYTES", 16 * validate.MIB)
    assert_problem(validate_submission(folder, board), ".", "more than the limit")


def test_every_problem_is_listed_not_just_the_first(tmp_path, board):
    folder, sub = make_submission(tmp_path)
    sub["code"]["url"] = "http://x.org"
    sub["licence"] = ""
    sub["results"]["catmouse-grid-v0"]["env_steps"] = 10**9
    (folder / "junk.bin").write_bytes(b"0")
    write(folder, sub)
    probs = validate_submission(folder, board)
    for where in ("$.code.url", "$.licence", f"{G}.env_steps", "junk.bin"):
        assert problems_at(probs, where), where


# --- CLI -----------------------------------------------------------------------------------------

def test_cli_exit_codes_json_and_folder_of_submissions(tmp_path, capsys):
    bpath = tmp_path / "test-board.toml"
    bpath.write_text(board_text())
    good, _ = make_submission(tmp_path)
    bad, sub = make_submission(tmp_path, name="20261215_bad", with_params=False)
    sub["method"]["slug"] = "bad"
    sub["results"]["catmouse-grid-v0"]["seeds"].pop("1")
    write(bad, sub)
    assert main(["leaderboard", "validate", str(good), "--board", str(bpath)]) == 0
    assert "valid" in capsys.readouterr().out
    assert main(["leaderboard", "validate", str(good.parent), "--board", str(bpath), "--json"]) == 1
    report = json.loads(capsys.readouterr().out)
    assert report["valid"] is False
    assert report["submissions"][str(good)] == {"valid": True, "problems": []}
    bad_probs = report["submissions"][str(bad)]["problems"]
    assert bad_probs and all(set(p) == {"where", "problem", "fix"} for p in bad_probs)
    assert main(["leaderboard", "validate", str(bad), "--board", str(bpath)]) == 1
    out = capsys.readouterr().out
    assert f"{bad}: " in out and "fix:" in out and "1 invalid" in out
    assert main(["leaderboard", "validate", str(tmp_path / "missing")]) == 2
    assert "no such file" in capsys.readouterr().err
    assert main(["leaderboard", "validate", str(good), "--board", "no-such-board"]) == 2
    with pytest.raises(SystemExit) as exc:
        main(["leaderboard", "validate"])
    assert exc.value.code == 2
    assert main(["leaderboard"]) == 2


def test_no_problem_is_lost_when_schema_fails_badly(tmp_path, board):
    # A submission.json that is not an object at all still gives a clean problem list.
    folder, sub = make_submission(tmp_path)
    (folder / "submission.json").write_text("[1, 2]")
    probs = validate_submission(folder, board)
    assert_problem(probs, "$", "expected a JSON object")
    assert len(problems_at(probs, "params/catmouse-grid-v0/seed_0.safetensors", "not referenced")) == 1
    assert copy.deepcopy(probs) == probs


# --- the maintainers' pins, self-written verification, nesting, duplicates (issue 14) ---------------

def _pinned_board(tmp_path: Path, folder: Path, tier: str = "baseline") -> board_mod.Board:
    sha = hashlib.sha256((folder / "submission.json").read_bytes()).hexdigest()
    ver = folder / "verification.json"
    pin = board_mod.Pin(folder.name, tier, sha, hashlib.sha256(ver.read_bytes()).hexdigest()
                        if ver.is_file() else None)
    return write_board(tmp_path, extra=board_mod.pin_toml(pin))


def test_self_written_verification_is_rejected(tmp_path, board):
    folder, _ = make_submission(tmp_path)
    raw = (folder / "submission.json").read_bytes()
    (folder / "verification.json").write_text(json.dumps(
        {"format": "swarm-bench-verification-v1", "status": "verified",
         "submission_sha256": hashlib.sha256(raw).hexdigest(), "tasks": {}, "flags": []}))
    probs = validate_submission(folder, board)
    assert_problem(probs, "verification.json", "not accepted from a submitter")
    assert "maintainers" in problems_at(probs, "verification.json")[0].fix


def test_changed_pinned_baseline_is_no_longer_a_baseline(tmp_path):
    folder, sub = make_submission(tmp_path)
    b = _pinned_board(tmp_path, folder)
    assert b.baseline_submissions == (folder.name,)
    assert validate_submission(folder, b) == []
    for e in sub["results"]["catmouse-grid-v0"]["seeds"].values():
        e["returns"] = [r + 1000 for r in e["returns"]]
    write(folder, sub)
    assert_problem(validate_submission(folder, b), "submission.json", "no longer a baseline")


def test_pin_tables_are_checked(tmp_path):
    good = '[[pinned]]\nfolder = "20261214_x"\ntier = "baseline"\nsubmission_sha256 = "' + "a" * 64 + '"\n'
    assert write_board(tmp_path, extra=good).pin("20261214_x").tier == "baseline"
    for extra, match in ((good.replace('"baseline"', '"gold"'), "is not one of"),
                         (good.replace("a" * 64, "a" * 63), "sha256"),
                         (good.replace('"baseline"', '"verified"'), "needs verification_sha256"),
                         (good + good, "pinned more than once"),
                         (good.replace("20261214_x", "x"), "submission folder name")):
        with pytest.raises(ValueError, match=match):
            write_board(tmp_path, extra=extra)


@pytest.mark.parametrize("depth", [600, 5000])
def test_deep_nesting_is_one_folders_problem(tmp_path, depth):
    write_board(tmp_path)
    deep, sub = make_submission(tmp_path, name="20261214_my-method")
    sub["hyperparameters"]["nested"] = "DEEP"
    write(deep, sub)
    text = (deep / "submission.json").read_text()
    (deep / "submission.json").write_text(text.replace('"DEEP"', "[" * depth + "]" * depth))
    fine, _ = make_submission(tmp_path, name="20261215_my-method")
    b = load_board(tmp_path / "test-board.toml")
    reports = validate.validate_path(tmp_path / "subs", b)
    assert reports[str(fine)] == []
    assert_problem(reports[str(deep)], "submission.json", "nested")


def test_copies_of_another_entry_are_flagged(tmp_path, board):
    first, sub = make_submission(tmp_path, name="20261214_my-method")
    copy_dir = tmp_path / "subs" / "20261215_copy"
    copy_dir.mkdir()
    copied = copy.deepcopy(sub)
    copied["method"]["slug"] = "copy"
    for res in copied["results"].values():  # same returns, no params (so params cannot differ)
        for e in res["seeds"].values():
            del e["params"]
    write(copy_dir, copied)
    reports = validate.validate_path(tmp_path / "subs", board)
    # Nothing pins either entry, and the folder dates are the submitters' own: both are flagged.
    assert_problem(reports[str(copy_dir)], "submission.json", "same returns as 20261214_my-method")
    assert_problem(reports[str(first)], "submission.json", "same returns as 20261215_copy")
    assert all("neither is pinned" in p.problem for p in reports[str(first)] + reports[str(copy_dir)])


def test_params_files_carry_a_digest_checked_on_load(tmp_path, board):
    from safetensors.numpy import save

    from swarm_bench.leaderboard.params_io import load_params

    folder, sub = make_submission(tmp_path)
    rel = "params/catmouse-grid-v0/seed_0.safetensors"
    path = folder / rel
    data = bytearray(path.read_bytes())
    data[-3] ^= 0x01  # one bit of the last tensor's bytes
    path.write_bytes(bytes(data))
    new_sha = hashlib.sha256(bytes(data)).hexdigest()
    sub["results"]["catmouse-grid-v0"]["seeds"]["0"]["params"]["sha256"] = new_sha  # sha "fixed" too
    write(folder, sub)
    assert_problem(validate_submission(folder, board), rel, "do not match the tensors_sha256")
    template = _params(0)
    with pytest.raises(ValueError, match="seed_0.safetensors is corrupt"):
        load_params(path, template)
    with pytest.raises(ValueError, match="expected " + "0" * 64):
        load_params(path, template, sha256="0" * 64)
    # A file without the embedded digest (the first baseline entries) needs the recorded sha256.
    old = tmp_path / "old.safetensors"
    flat = {"actor/params/Dense_0/kernel": template["actor"]["params"]["Dense_0"]["kernel"],
            "actor/params/Dense_0/bias": template["actor"]["params"]["Dense_0"]["bias"]}
    old.write_bytes(save(flat, metadata={"format": "swarm-bench-params-v1", "task_id": "t", "algo": "ippo",
                                         "seed": "0"}))
    with pytest.raises(ValueError, match="carries no tensors_sha256"):
        load_params(old, template)
    back = load_params(old, template, sha256=hashlib.sha256(old.read_bytes()).hexdigest())
    kernel = back["actor"]["params"]["Dense_0"]["kernel"]
    np.testing.assert_array_equal(kernel, flat["actor/params/Dense_0/kernel"])
