"""Registry: task ids, versions, validated overrides, config hashes, CLI list."""

import dataclasses

import pytest

import swarm_bench
from swarm_bench import registry
from swarm_bench.cli import main
from swarm_bench.core.config import apply_overrides, parse_cli_overrides


def test_family_name_resolves_to_latest_version():
    env = swarm_bench.make("catmouse-grid")
    assert env.task_id == "catmouse-grid-v0"
    assert swarm_bench.make("catmouse-grid-v0").config_hash == env.config_hash


def test_unknown_task_lists_registered_ones():
    with pytest.raises(ValueError, match="catmouse-grid-v0"):
        swarm_bench.make("catmouse-gird")
    with pytest.raises(ValueError, match="unknown task"):
        swarm_bench.make("catmouse-grid-v7")


def test_unknown_key_names_key_suggests_and_lists_valid_keys():
    with pytest.raises(ValueError) as exc:
        swarm_bench.make("catmouse-grid", n_cat=3)
    msg = str(exc.value)
    assert "'n_cat'" in msg and "Did you mean 'n_cats'" in msg and "grid_size" in msg


@pytest.mark.parametrize("overrides, fragment", [
    ({"n_cats": 2.5}, "n_cats=2.5 has the wrong type"),
    ({"n_cats": "three"}, "wrong type"),
    ({"obs_radius": -1}, "obs_radius=-1 is out of range"),
    ({"comm_radius": -2}, "comm_radius=-2 is out of range"),
    ({"n_mice": 20}, "exceeds the 16 cells"),
    ({"step_cost": float("nan")}, "must be finite"),
    ({"n_cats": True}, "wrong type"),
])
def test_impossible_values_raise_with_key_and_range(overrides, fragment):
    with pytest.raises(ValueError, match=fragment):
        swarm_bench.make("catmouse-grid", **overrides)


def test_special_allowed_value_and_string_parsing():
    env = swarm_bench.make("catmouse-grid", comm_radius=-1)
    assert env.comm_radius == -1
    cfg = apply_overrides(env.cfg, parse_cli_overrides(["n_cats=3", "step_cost=-0.5"]), owner="t")
    assert cfg.n_cats == 3 and cfg.step_cost == -0.5
    with pytest.raises(ValueError, match="key=value"):
        parse_cli_overrides(["n_cats"])


def test_config_hash_tracks_params_not_key_order():
    base = swarm_bench.make("catmouse-grid")
    changed = swarm_bench.make("catmouse-grid", n_cats=3)
    assert base.config_hash != changed.config_hash
    # Setting a parameter to its default value is the same variant.
    assert swarm_bench.make("catmouse-grid", n_cats=2).config_hash == base.config_hash
    a = swarm_bench.make("catmouse-grid", n_cats=3, grid_size=5).config_hash
    b = swarm_bench.make("catmouse-grid", grid_size=5, n_cats=3).config_hash
    assert a == b
    cfg = base.cfg
    assert registry.config_hash("catmouse-grid-v0", cfg) == base.config_hash
    assert registry.config_hash("catmouse-grid-v1", cfg) != base.config_hash


def test_task_files_are_complete_and_spaces_follow_params():
    for tid in swarm_bench.task_ids():
        spec = registry.resolve(tid)
        assert spec.description and spec.gym_id.startswith("swarm_bench/")
        assert tid.endswith(f"-v{spec.version}")
    small = swarm_bench.make("catmouse-grid", n_cats=3, obs_radius=2)
    assert small.num_agents == 3
    assert small.observation_space.shape == (2 * 25 + 2 + 3 + 1,)
    assert dataclasses.is_dataclass(small.cfg)


def test_cli_list_table_and_verbose_hash(capsys):
    assert main(["list"]) == 0
    out = capsys.readouterr().out
    assert "catmouse-grid-v0" in out and "Discrete(9)" in out
    assert main(["list", "--verbose"]) == 0
    out = capsys.readouterr().out
    assert swarm_bench.make("catmouse-grid").config_hash in out


def test_cli_reports_bad_input_cleanly(capsys):
    assert main(["bench", "no-such-task", "--batch", "1", "--steps", "1"]) == 2
    assert "unknown task" in capsys.readouterr().err


def test_gymnasium_does_not_call_a_stable_version_out_of_date():
    # A preview version registered under the same Gymnasium name would make Gymnasium warn
    # that the stable version users should pick is outdated.
    import warnings

    import gymnasium

    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        gymnasium.make(swarm_bench.registry.resolve("catmouse-continuous").gym_id).close()
    assert not [w for w in caught if "out of date" in str(w.message)], [str(w.message) for w in caught]


@pytest.fixture
def task_files(tmp_path, monkeypatch):
    """A tasks/ folder with copies of the real task files (add broken ones to it)."""
    import shutil

    from swarm_bench.resources import tasks_dir

    d = tmp_path / "tasks"
    shutil.copytree(tasks_dir(), d)
    monkeypatch.setattr(registry, "tasks_dir", lambda: d)
    registry._load_specs.cache_clear()
    yield d
    monkeypatch.undo()
    registry._load_specs.cache_clear()


_GOOD = ('id = "catmouse-grid"\nversion = 5\nentry_point = "swarm_bench.envs.grid.catmouse:CatMouseGrid"\n'
         'description = "x"\n')


@pytest.mark.parametrize("name,text,asked,word", [
    ("catmouse-grid-v9.toml", _GOOD.replace("version = 5", "version = 9.7"), "catmouse-grid-v9",
     "version = 9.7 is not a non-negative TOML integer"),
    ("catmouse-grid-v8.toml", _GOOD.replace("version = 5", 'version = "8"'), "catmouse-grid-v8",
     "version = '8' is not"),
    ("catmouse-grid-v7.toml", _GOOD + "params = [1\n", "catmouse-grid-v7", "is not valid TOML"),
    ("catmouse-grid-v6.toml", _GOOD.replace("description", "desc"), "catmouse-grid-v6", "unknown key"),
    ("lumberjacks-grid-v0-copy.toml",
     'id = "lumberjacks-grid"\nversion = 0\n'
     'entry_point = "swarm_bench.envs.grid.lumberjacks:LumberjacksGrid"\ndescription = "again"\n',
     "lumberjacks-grid-v0", "declared by 2 task files"),
])
def test_malformed_task_file_names_itself_and_spares_the_others(task_files, name, text, asked, word):
    (task_files / name).write_text(text)
    with pytest.warns(registry.TaskFileWarning, match=word):
        ids = registry.task_ids()
    assert "catmouse-grid-v0" in ids and asked not in ids
    assert swarm_bench.make("catmouse-grid-v0").config_hash == "7bffe1dec29f"  # valid tasks still work
    assert swarm_bench.make("catmouse-grid").task_id == "catmouse-grid-v0"  # 9.7 never becomes v9
    with pytest.raises(ValueError, match=word):
        swarm_bench.make(asked)


def test_unknown_class_is_a_clear_error_for_that_task_only(task_files, capsys):
    (task_files / "catmouse-grid-v5.toml").write_text(_GOOD.replace("CatMouseGrid", "NoSuchClass"))
    assert "catmouse-grid-v5" in registry.task_ids()
    with pytest.raises(ValueError, match=r"task file catmouse-grid-v5.toml: entry_point .*NoSuchClass.* "
                                         r"names no class"):
        swarm_bench.make("catmouse-grid-v5")
    (task_files / "catmouse-grid-v5.toml").write_text(_GOOD.replace("grid.catmouse", "grid.nosuchmodule"))
    registry._load_specs.cache_clear()
    with pytest.raises(ValueError, match="names no class"):
        swarm_bench.make("catmouse-grid-v5")
    with pytest.warns(registry.TaskFileWarning, match="catmouse-grid-v5"):
        rows = registry.list_tasks()
    assert {r["id"] for r in rows} >= {"catmouse-grid-v0", "lumberjacks-grid-v0"}
