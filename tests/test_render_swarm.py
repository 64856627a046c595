"""Continuous frames of a swarm stay readable: from ``draw.SWARM_FROM`` cats on, no ids,
observation discs or range rings, thin links, and every body a dot of at least
``draw.MIN_DOT_PX`` pixels (swarm_bench.rendering.arena), with a legend of only what is drawn."""

import jax
import numpy as np

import swarm_bench
from swarm_bench.core.locality import locality_info
from swarm_bench.rendering import render
from swarm_bench.rendering.arena import link_slots
from swarm_bench.rendering.draw import AGENT, SWARM_FROM, ArenaMap, swarm_style
from swarm_bench.rendering.frames import legend, painter

SIZE = 96


def test_a_swarm_frame_draws_dots_and_links_only():
    n = SWARM_FROM
    env = swarm_bench.make("catmouse-swarm", n_cats=n, n_mice=n // 2)
    state = jax.jit(env.reset)(jax.random.key(0))[0]
    frame = render(env, state, size=SIZE)[0]
    assert frame.shape == (SIZE, SIZE + SIZE // 2, 3) and swarm_style(n) and not swarm_style(n - 1)
    labels = [item.label for item in legend(env)]
    assert "agent" in labels and "comm link" in labels
    assert not {"agent (id)", "observation radius", "comm radius"} & set(labels)
    # Every cat is a visible blue dot (its 0.1 m body alone is a third of a pixel here).
    amap = ArenaMap(float(env.world_size), SIZE)
    pos = np.asarray(state.qpos).reshape(-1, 2)[:n]
    blue = [np.linalg.norm(frame[int(round(r)), int(round(c))].astype(float) - AGENT) < 60
            for c, r in amap.to_pixel(pos) if 0 <= c < SIZE and 0 <= r < SIZE]
    assert np.mean(blue) > 0.85
    # The scene holds the model's geoms plus exactly one capsule per communication link:
    # no discs, no labels; its budget grows as 32 slots per cat beyond 256, not as n^2.
    links = int(np.triu(np.asarray(locality_info(pos, env.comm_radius, env.metric)["comm"]), 1).sum())
    arena = painter(env, SIZE)._arena
    assert links > 0 and arena.scene.ngeom - arena.model.ngeom == links
    assert link_slots(1024) == 32 * 1024 and link_slots(20) == 190


def _host(n, m, pos, tpos, t=2):
    from swarm_bench.rendering.frames import HostTrajectory

    pos, tpos = np.asarray(pos, np.float64), np.asarray(tpos, np.float64)
    info = locality_info(pos, 3.0, "euclidean")
    rep = lambda x: np.stack([np.asarray(x)] * t)  # noqa: E731  (a still from t equal states)
    return HostTrajectory(np.arange(t), rep(pos), rep(tpos), rep(np.arange(m) % 3 > 0), rep(np.ones(m)),
                          rep(info["comm"]), rep(info["components"]), np.zeros(t))


def _gids(path):
    import xml.etree.ElementTree as ET

    return {el.get("id"): el for el in ET.parse(path).getroot().iter() if el.get("id")}


def test_a_swarm_still_draws_dots_without_ids_and_never_clips_bodies_at_the_walls(tmp_path):
    from swarm_bench.rendering.still import legend_handles, write_still

    n, m = SWARM_FROM, SWARM_FROM // 2
    env = swarm_bench.make("catmouse-swarm", n_cats=n, n_mice=m)
    L = float(env.world_size)
    rng = np.random.default_rng(0)
    pos = rng.uniform(0.1, L - 0.1, (n, 2))
    pos[: n // 4, 0] = 0.1          # a quarter of the cats pressed against the left wall
    pos[n // 4: n // 2, 1] = L - 0.1  # and a quarter against the top one
    tpos = rng.uniform(0.1, L - 0.1, (m, 2))
    ids = _gids(write_still(tmp_path / "s.svg", env, _host(n, m, pos, tpos), frames=[0, 1]))
    assert sum(k.startswith("panel:") for k in ids) == 2
    assert {"agents", "mice", "caught", "links"} <= set(ids)
    # No per-agent ids, ranges, rings or trails: they pile up at the walls and hide the swarm.
    assert not [k for k in ids if k.split(":")[0] in {"id", "agent", "obs", "comm", "trail"}]
    # Bodies are never clipped to the axes (a dot on the wall shows whole, above the wall's line).
    assert "clip-path" not in ids["agents"].attrib and not ids["agents"].findall(".//*[@clip-path]")
    assert "agent" in [h.get_label() for h in legend_handles(env)]


def test_a_still_of_many_cats_below_the_swarm_style_drops_ids_but_keeps_ranges(tmp_path):
    from swarm_bench.rendering.draw import LABELS_UP_TO
    from swarm_bench.rendering.still import write_still

    n = LABELS_UP_TO + 1
    env = swarm_bench.make("catmouse-swarm", n_cats=n, n_mice=4)
    rng = np.random.default_rng(1)
    L = float(env.world_size)
    ids = _gids(write_still(tmp_path / "s.svg", env, _host(n, 4, rng.uniform(1, L - 1, (n, 2)),
                                                           rng.uniform(1, L - 1, (4, 2)), t=1)))
    assert sum(k.startswith("agent:") for k in ids) == n and not [k for k in ids if k.startswith("id:")]
    assert sum(k.startswith("comm:") for k in ids) == n
