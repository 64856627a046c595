"""Rendering: frame shapes, pixels where bodies, links and beliefs are, GL backend errors."""

from __future__ import annotations

import json
import os
import struct
import subprocess
import sys

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import swarm_bench
from swarm_bench.rendering import render
from swarm_bench.rendering.draw import COMPONENT, MOUSE, TREE, ArenaMap
from swarm_bench.rendering.grid import cell_centre

SIZE = 160


def near(pixel, colour, tol=45.0) -> bool:
    """The RGB ``pixel`` is within ``tol`` (Euclidean, 0-255 units) of ``colour``."""
    return float(np.linalg.norm(np.asarray(pixel, float) - np.asarray(colour, float))) < tol


def patch(frame, col, row, r=2) -> np.ndarray:
    """Mean colour of the (2r+1)^2 pixels around (col, row)."""
    c, rr = int(round(col)), int(round(row))
    return frame[rr - r:rr + r + 1, c - r:c + r + 1].reshape(-1, 3).mean(0)


def is_blue(p) -> bool:
    """Clearly blue (lit MuJoCo spheres are brighter than their rgba, so compare hues)."""
    return p[2] - max(p[0], p[1]) > 50


def is_red(p) -> bool:
    """Clearly red."""
    return p[0] - max(p[1], p[2]) > 50


def reset(env, seed=0):
    """A reset state (jitted: eager MJX runs op by op and is far slower than compiling)."""
    return jax.jit(env.reset)(jax.random.key(seed))[0]


@pytest.mark.parametrize("task_id", swarm_bench.task_ids())
def test_every_task_renders_uint8_frames_of_the_documented_shape(task_id):
    env = swarm_bench.make(task_id)
    traj = jax.jit(jax.vmap(env.reset))(jax.random.split(jax.random.key(0), 2))[0]  # 2 states, one compile
    s0 = jax.tree.map(lambda x: x[0], traj)
    one = render(env, s0, size=SIZE)
    assert one.shape == (1, SIZE, SIZE + SIZE // 2, 3) and one.dtype == np.uint8
    two = render(env, traj, rewards=np.ones((2, env.num_agents)), size=SIZE)
    assert two.shape == (2, SIZE, SIZE + SIZE // 2, 3)
    np.testing.assert_array_equal(two[0][:, :SIZE], one[0][:, :SIZE])  # same state, same board
    assert not np.array_equal(two[1][:, :SIZE], one[0][:, :SIZE])     # another state, another board
    assert one[0].std() > 10  # a drawing, not a blank canvas


@pytest.fixture(scope="module")
def continuous():
    """3 cats, 2 mice, small observation discs (so links and bodies are not tinted much)."""
    env = swarm_bench.make("catmouse-continuous-v0", n_cats=3, n_mice=2, obs_radius=0.2, comm_radius=1.0)
    return env, reset(env)


def _place(state, n_cats, cats, mice):
    pos = np.concatenate([np.asarray(cats, np.float32), np.asarray(mice, np.float32)])
    assert len(pos) * 2 == state.qpos.shape[0] and len(cats) == n_cats
    return state.replace(qpos=jnp.asarray(pos.reshape(-1)))


def test_continuous_bodies_light_the_pixels_of_their_positions(continuous):
    env, state = continuous
    amap = ArenaMap(env.world_size, SIZE)
    # Far apart: no communication links cross the probed pixels.
    cats, mice = [(1.0, 3.0), (3.5, 0.5), (0.5, 0.5)], [(3.0, 3.0), (2.0, 1.5)]
    frame = render(env, _place(state, 3, cats, mice), size=SIZE)[0]
    for xy in cats:
        assert is_blue(patch(frame, *amap.to_pixel(xy), r=1)), xy
    for xy in mice:
        assert is_red(patch(frame, *amap.to_pixel(xy), r=1)), xy
    # Move cat 0 and mouse 0: their old pixels show the floor now, the new ones the bodies.
    moved = render(env, _place(state, 3, [(2.5, 2.0), *cats[1:]], [(1.0, 1.0), mice[1]]), size=SIZE)[0]
    assert not is_blue(patch(moved, *amap.to_pixel(cats[0]), r=1))
    assert is_blue(patch(moved, *amap.to_pixel((2.5, 2.0)), r=1))
    assert not is_red(patch(moved, *amap.to_pixel(mice[0]), r=1))
    assert is_red(patch(moved, *amap.to_pixel((1.0, 1.0)), r=1))
    # A caught mouse is drawn grey; the other one stays red.
    caught = render(env, _place(state, 3, cats, mice).replace(caught=jnp.array([True, False])), size=SIZE)[0]
    p = patch(caught, *amap.to_pixel(mice[0]), r=1)
    assert np.ptp(p) < 30 and p.mean() < 170, p  # dark grey; the floor is lighter (> 180)
    assert is_red(patch(caught, *amap.to_pixel(mice[1]), r=1))


def test_continuous_communication_edge_only_between_agents_in_range(continuous):
    env, state = continuous
    amap = ArenaMap(env.world_size, SIZE)
    # Cats 0 and 1 are 0.8 m apart (linked); cat 2 is 1.5 m from cat 1 (no link).
    cats = [(0.8, 2.0), (1.6, 2.0), (3.1, 2.0)]
    frame = render(env, _place(state, 3, cats, [(0.3, 0.3), (3.7, 0.3)]), size=SIZE)[0]
    linked = patch(frame, *amap.to_pixel((1.2, 2.0)), r=0)
    unlinked = patch(frame, *amap.to_pixel((2.35, 2.0)), r=0)
    assert near(linked, COMPONENT[0], 60), linked
    assert not near(unlinked, COMPONENT[0], 100) and not near(unlinked, COMPONENT[1], 100), unlinked


def _grid_state(env, cats, mice):
    return reset(env).replace(cat_pos=jnp.asarray(cats, jnp.int32), mouse_pos=jnp.asarray(mice, jnp.int32),
                              caught=jnp.zeros((len(mice),), bool))


def test_grid_entities_and_links_are_drawn_in_their_cells():
    env = swarm_bench.make("catmouse-grid-v0", grid_size=6, n_cats=3, n_mice=1, obs_radius=0, comm_radius=1)
    px = SIZE / 6
    # Cats 0 and 1 are diagonal neighbours (linked, Chebyshev 1); cat 2 is 3 cells from cat 1.
    cats, mice = [(0, 0), (1, 1), (1, 4)], [(4, 2)]
    frame = render(env, _grid_state(env, cats, mice), size=SIZE)[0]
    for rc in cats:  # blue discs (the white id in the middle lightens the patch)
        assert is_blue(patch(frame, *cell_centre(np.array(rc), px))), rc
    assert near(patch(frame, *cell_centre(np.array([4.1, 2.0]), px)), MOUSE)  # triangle body
    assert not is_blue(patch(frame, *cell_centre(np.array([3, 3]), px)))     # an empty cell
    a, b, c = (cell_centre(np.array(p, float), px) for p in cats)
    assert near(patch(frame, *((a + b) / 2), r=0), COMPONENT[0], 60)
    mid_far = patch(frame, *((b + c) / 2), r=0)
    assert not any(near(mid_far, col, 100) for col in COMPONENT[:3]), mid_far


def test_lumberjacks_trees_are_green_squares():
    env = swarm_bench.make("lumberjacks-grid-v0", grid_size=5, n_agents=1, n_trees=2)
    state = reset(env).replace(agent_pos=jnp.array([[0, 0]], jnp.int32),
                               tree_pos=jnp.array([[3, 3], [4, 0]], jnp.int32),
                               tree_cut=jnp.array([False, True]))
    frame = render(env, state, size=SIZE)[0]
    px = SIZE / 5
    assert near(patch(frame, *cell_centre(np.array([3, 3]), px)), TREE)
    assert not near(patch(frame, *cell_centre(np.array([4, 0]), px)), TREE)  # cut: a grey stump
    # An agent standing on the tree covers its centre, not the strength badge in the corner.
    on_tree = render(env, state.replace(agent_pos=jnp.array([[3, 3]], jnp.int32)), size=SIZE)[0]
    assert is_blue(patch(on_tree, *cell_centre(np.array([3, 3]), px)))
    corner = (4 * px - 2 - 0.3 * px * 0.1, 4 * px - 2 - 0.3 * px * 0.5)  # inside the badge, beside the digit
    assert near(patch(on_tree, *corner, r=0), TREE)


def test_gaussian_belief_ellipse_is_drawn_at_the_belief_mean():
    env = swarm_bench.make("catmouse-continuous-v0", belief=True, n_cats=2, n_mice=1, obs_radius=0.3)
    state = reset(env)
    b = state.belief.b
    far = jnp.full_like(b.mean, 0.2)  # every entity parked in a corner, sharp...
    cov = jnp.broadcast_to(0.002 * jnp.eye(2), b.cov.shape)
    amap = ArenaMap(env.world_size, SIZE)

    def with_mouse_at(xy):
        mean = far.at[0, 2].set(jnp.asarray(xy, jnp.float32))  # ...except agent 0's mouse (entity 2)
        inner = state.inner.replace(qpos=jnp.array([3.5, 3.5, 3.5, 3.0, 0.5, 3.5], jnp.float32))
        return state.replace(inner=inner, belief=state.belief.replace(b=b.replace(mean=mean, cov=cov)))

    frame = render(env, with_mouse_at((3.0, 1.0)), size=SIZE, agent=0)[0]
    panel = frame[:, SIZE:2 * SIZE]
    assert frame.shape == (SIZE, 2 * SIZE + SIZE // 2, 3)
    assert near(patch(panel, *amap.to_pixel((3.0, 1.0)), r=1), MOUSE, 90)
    assert not near(patch(panel, *amap.to_pixel((1.0, 3.0)), r=1), MOUSE, 90)
    moved = render(env, with_mouse_at((1.0, 3.0)), size=SIZE, agent=0)[0][:, SIZE:2 * SIZE]
    assert near(patch(moved, *amap.to_pixel((1.0, 3.0)), r=1), MOUSE, 90)
    assert not near(patch(moved, *amap.to_pixel((3.0, 1.0)), r=1), MOUSE, 90)
    # Agent 1's belief differs (all parked), so its panel has no mouse there.
    other = render(env, with_mouse_at((3.0, 1.0)), size=SIZE, agent=1)[0][:, SIZE:2 * SIZE]
    assert not near(patch(other, *amap.to_pixel((3.0, 1.0)), r=1), MOUSE, 90)


def test_categorical_belief_heat_map_is_hottest_where_the_belief_is():
    env = swarm_bench.make("catmouse-grid-v0", belief=True, grid_size=4, n_cats=2, n_mice=1)
    state = reset(env)
    b = state.belief.b
    onehot = jnp.zeros((16,)).at[3 * 4 + 1].set(1.0)  # cell (3, 1)
    prob = b.prob.at[0, 2].set(onehot)
    state = state.replace(belief=state.belief.replace(b=b.replace(prob=prob)))
    panel = render(env, state, size=SIZE, agent=0)[0][:, SIZE:2 * SIZE]
    px = SIZE / 4
    hot = patch(panel, (1 + 0.5) * px, (3 + 0.3) * px)
    cold = patch(panel, (2 + 0.5) * px, (0 + 0.3) * px)
    assert near(hot, MOUSE, 40) and not near(cold, MOUSE, 120)


def test_bad_inputs_raise_clear_errors():
    env = swarm_bench.make("catmouse-grid-v0")
    state = reset(env)
    with pytest.raises(ValueError, match="belief=True"):
        render(env, state, agent=0)
    batched = jax.tree.map(lambda x: jnp.stack([jnp.stack([x, x])] * 2), state)
    with pytest.raises(ValueError, match="leading time axis"):
        render(env, batched)
    with pytest.raises(ValueError, match="rewards must be"):
        render(env, state, rewards=np.zeros((3, 2)))
    with pytest.raises(ValueError, match="out of range"):
        render(swarm_bench.make("catmouse-grid-v0", belief=True), state, agent=5)


def test_no_gl_backend_gives_one_line_naming_the_fix():
    # A real EGL failure: libglvnd finds no vendor library. MUJOCO_GL=egl means no fallback.
    code = ("from swarm_bench.rendering import gl\n"
            "try:\n    gl.context(16, 16)\nexcept gl.NoGLBackend as e:\n    print('ERR', e)\n")
    env = dict(os.environ, MUJOCO_GL="egl", __EGL_VENDOR_LIBRARY_FILENAMES="/nonexistent/none.json")
    out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, timeout=120)
    lines = [ln for ln in out.stdout.splitlines() if ln.startswith("ERR")]
    assert len(lines) == 1, out.stdout + out.stderr
    assert "MUJOCO_GL=egl" in lines[0] and "apt-get install libegl1" in lines[0]


def test_broken_egl_falls_back_to_osmesa_with_the_same_pixels(tmp_path):
    # Needs libosmesa6 (installed by the CI script). MUJOCO_GL unset: egl is probed first.
    code = ("import json, sys, numpy as np, swarm_bench\n"
            "from swarm_bench.rendering import gl\n"
            "from swarm_bench.rendering.arena import ArenaRenderer\n"
            "env = swarm_bench.make('catmouse-continuous-v0')\n"
            "args = [np.asarray(a) for a in json.loads(sys.argv[2])]\n"
            "np.save(sys.argv[1], ArenaRenderer(env, 96).frame(*args)); print('BACKEND', gl.backend())\n")
    env = {k: v for k, v in os.environ.items() if k not in ("MUJOCO_GL", "PYOPENGL_PLATFORM")}
    env["__EGL_VENDOR_LIBRARY_FILENAMES"] = "/nonexistent/none.json"
    from swarm_bench.rendering.arena import ArenaRenderer

    env_here = swarm_bench.make("catmouse-continuous-v0")
    qpos = np.linspace(0.5, 3.5, 2 * (2 + 6)).tolist()
    args = [qpos, [qpos[:2], qpos[2:4]], [True] * 5 + [False], [[False, True], [True, False]], [0, 0]]
    out = subprocess.run([sys.executable, "-c", code, str(tmp_path / "f.npy"), json.dumps(args)], env=env,
                         capture_output=True, text=True, timeout=300)
    assert "BACKEND osmesa" in out.stdout, out.stdout + out.stderr[-2000:]
    here = ArenaRenderer(env_here, 96).frame(*[np.asarray(a) for a in args])  # this process: egl
    assert here.std() > 10
    np.testing.assert_array_equal(np.load(tmp_path / "f.npy"), here)


def test_paper_style_frame_has_a_plain_floor_dark_walls_and_crossed_caught_mice(continuous):
    env, state = continuous
    amap = ArenaMap(env.world_size, SIZE)
    cats, mice = [(1.0, 3.0), (3.5, 0.5), (0.5, 0.5)], [(3.0, 3.0), (2.0, 1.5)]
    frame = render(env, _place(state, 3, cats, mice).replace(caught=jnp.array([True, False])), size=SIZE)[0]
    # Two empty floor spots a checker square apart look the same, and light.
    a, b = patch(frame, *amap.to_pixel((2.2, 2.6))), patch(frame, *amap.to_pixel((2.7, 2.6)))
    assert np.abs(a - b).max() < 3 and a.min() > 200, (a, b)
    wall = patch(frame, *amap.to_pixel((-0.05, 2.0)), r=0)
    assert wall.max() < 60, wall  # a solid dark edge
    assert patch(frame, *amap.to_pixel(mice[0]), r=0).max() < 40  # the cross's centre is black


def _still_ids(path):
    import xml.etree.ElementTree as ET

    root = ET.parse(path).getroot()  # the SVG parses as XML
    return [el.get("id") for el in root.iter() if el.get("id")]


def test_still_is_one_figure_with_one_legend_in_png_svg_and_pdf(tmp_path):
    from swarm_bench.rendering.frames import to_host
    from swarm_bench.rendering.still import STILL_FRAMES, write_still

    env = swarm_bench.make("catmouse-grid-v0", grid_size=6, n_cats=3, n_mice=2, obs_radius=1, comm_radius=1)
    state = _grid_state(env, [(0, 0), (1, 1), (1, 4)], [(4, 2), (5, 5)])
    state = state.replace(caught=jnp.array([False, True]))
    states = jax.tree.map(lambda x: jnp.stack([x] * 8), state).replace(t=jnp.arange(8, dtype=jnp.int32))
    host, _ = to_host(env, states, np.ones((8, 3)))
    svg = write_still(tmp_path / "s.svg", env, host)
    ids = _still_ids(svg)
    n = STILL_FRAMES
    assert sum(i.startswith("panel:") for i in ids) == n
    assert sum(i.startswith("agent:") for i in ids) == 3 * n
    assert sum(i.startswith("link:") for i in ids) == n  # cats 0 and 1 only (Chebyshev 1)
    assert sum(i.startswith("caught:") for i in ids) == n and sum(i.startswith("mouse:") for i in ids) == n
    assert sum(i.startswith("comm:") for i in ids) == sum(i.startswith("obs:") for i in ids) == 3 * n
    assert sum(i.startswith("legend") for i in ids) == 1  # one legend for the whole figure
    png = write_still(tmp_path / "s.png", env, host)
    w, h = struct.unpack(">II", png.read_bytes()[16:24])
    assert 1100 <= w <= 1600 and 900 <= h <= 1400, (w, h)  # 3 x 2 panels of 2.3 in at 200 dpi
    assert write_still(tmp_path / "s.pdf", env, host).read_bytes()[:5] == b"%PDF-"


def test_render_command_writes_a_vector_still_of_a_continuous_episode(tmp_path, capsys):
    from swarm_bench.cli import main

    out = tmp_path / "c.svg"
    assert main(["render", "catmouse-continuous-v0", "n_cats=2", "n_mice=2", "--max-steps", "5",
                 "--out", str(out)]) == 0
    ids = _still_ids(out)
    assert sum(i.startswith("panel:") for i in ids) == 6 and sum(i.startswith("agent:") for i in ids) == 12
    assert "floor" in ids
    assert main(["render", "catmouse-grid-v0", "--belief", "--agent", "0", "--out",
                 str(tmp_path / "b.pdf")]) == 2
    assert "stills" in capsys.readouterr().err


def test_comm_ring_stands_out_on_the_disc_outline_and_the_legend_has_a_metres_scale():
    # Default radii: the communication ring lies exactly on the observation disc's outline.
    from swarm_bench.rendering.draw import ArenaMap, LegendItem, dash_shade, scale_metres
    from swarm_bench.rendering.frames import legend

    env = swarm_bench.make("catmouse-continuous-v0", n_cats=1, n_mice=1)
    assert env.obs_radius == env.comm_radius
    state = _place(reset(env), 1, [(2.0, 2.0)], [(0.3, 0.3)])
    frame = render(env, state, size=SIZE)[0]
    amap = ArenaMap(env.world_size, SIZE)
    cx, cy = amap.to_pixel((2.0, 2.0))
    r = amap.metres(env.comm_radius)
    ring = [frame[int(round(cy - (r + dr) * np.sin(a))), int(round(cx + (r + dr) * np.cos(a)))]
            for a in np.linspace(0, 2 * np.pi, 240, endpoint=False) for dr in (-0.5, 0.5)]
    # The dashes (the component colour at 45%) against the solid outline (the colour itself,
    # max channel 255) and the light floor: before, both were the same colour.
    dark = [p for p in ring if np.asarray(p, float).max() < 150]
    assert len(dark) > 80, len(dark)
    assert dash_shade((200, 100, 0)) == (90, 45, 0)
    scale = [i for i in legend(env, SIZE) if i.shape == "scale"]
    assert scale == [LegendItem("0.5 m", "scale", scale[0].colour, amap.metres(0.5))]
    assert scale_metres(64.2) == 10.0 and scale_metres(4.2) == 0.5 and scale_metres(0.9) == 0.1
    assert not [i for i in legend(swarm_bench.make("catmouse-grid-v0"), SIZE) if i.shape == "scale"]


def _episode(states, ts):
    """States stacked on a time axis with step counters ``ts`` (a drop starts a new episode)."""
    traj = jax.tree.map(lambda *x: jnp.stack(x), *states)
    return traj.replace(t=jnp.asarray(ts, traj.t.dtype))


def _blueness(p) -> float:
    return float(p[2]) - float(p[0])


def test_continuous_trail_fades_into_the_past_and_stops_at_a_new_episode(continuous):
    from swarm_bench.rendering.draw import BACKGROUND, TRAIL_STEPS, trail_shade
    from swarm_bench.rendering.frames import episode_starts, legend, trail_window

    env, state = continuous
    amap = ArenaMap(env.world_size, SIZE)
    others, mice = [(3.5, 0.5), (0.5, 0.5)], [(3.6, 3.6), (3.0, 1.5)]
    path = [(1.0, 2.0), (1.5, 2.0), (2.0, 2.0)]
    states = [_place(state, 3, [p, *others], mice) for p in path]
    states.append(_place(state, 3, [(3.0, 3.0), *others], mice))   # t drops: a new episode
    frames = render(env, _episode(states, [0, 1, 2, 0]), size=SIZE)
    old, new = amap.to_pixel((1.25, 2.0)), amap.to_pixel((1.72, 2.0))
    assert _blueness(patch(frames[0], *old, r=0)) < 15            # no trail before the cat moved
    assert _blueness(patch(frames[2], *old, r=0)) > 40            # the trail behind it
    # Newer segments are darker than older ones (the direction of motion reads).
    assert patch(frames[2], *new, r=0).sum() < patch(frames[2], *old, r=0).sum() - 60
    assert _blueness(patch(frames[3], *old, r=0)) < 15            # the last episode's trail is gone
    assert trail_shade((0, 0, 0), 1.0) > trail_shade((0, 0, 0), 0.0)
    assert trail_shade(BACKGROUND, 0.5) == BACKGROUND
    starts = episode_starts(np.array([0, 1, 2, 0, 1, 0]))
    np.testing.assert_array_equal(starts, [0, 0, 0, 3, 3, 5])
    assert trail_window(starts, 4) == slice(3, 5)
    assert trail_window(np.zeros(30, int), 20) == slice(20 - TRAIL_STEPS, 21)
    assert "trail" in {i.shape for i in legend(env, SIZE)}


def test_grid_trail_runs_through_the_cells_a_cat_left():
    env = swarm_bench.make("catmouse-grid-v0", grid_size=6, n_cats=1, n_mice=1, obs_radius=0, comm_radius=0)
    px = SIZE / 6
    cells = [(0, 1), (1, 1), (2, 1), (2, 2)]
    states = [_grid_state(env, [c], [(5, 5)]) for c in cells]
    frames = render(env, _episode(states, [0, 1, 2, 3]), size=SIZE)
    between = cell_centre(np.array([0.5, 1.0]), px)  # halfway from the first cell to the second
    assert _blueness(patch(frames[0], *between, r=0)) < 15 and _blueness(patch(frames[3], *between, r=0)) > 40
    assert _blueness(patch(frames[3], *cell_centre(np.array([0.5, 3.0]), px), r=0)) < 15  # never went there
