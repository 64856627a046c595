"""catmouse-continuous drawn by MuJoCo itself: the task's composed scene, seen from its top camera.

Per frame the trajectory's ``qpos`` is copied into an ``MjData`` of a private copy of
``env.mj_model``, MuJoCo builds the scene, and the overlays are appended to that scene as
user geoms before ``mjr_render``: each cat's observation disc and communication links in
its component's colour, agent ids as geom labels; caught mice are greyed through the
copy's ``geom_rgba``. The discs' outlines, each cat's communication range (a dashed ring:
it can differ from the observation radius) and a cross on every caught mouse are drawn
on the image afterwards with Pillow (a ring of 48 MuJoCo capsules per cat made a frame 4x
slower in software GL). Paper style: the copy's floor is a plain light plane (no
checker texture) and its walls solid near-black edges. The top
camera is switched to an orthographic view matching
:class:`~swarm_bench.rendering.draw.ArenaMap`, so a metre maps to the same pixels in every
frame, in these outlines and in the belief panel.
"""

from __future__ import annotations

import copy

import mujoco
import numpy as np

from swarm_bench.rendering import gl
from swarm_bench.rendering.deps import need
from swarm_bench.rendering.draw import (
    AGENT,
    CAUGHT,
    LABELS_UP_TO,
    MIN_DOT_PX,
    MOUSE,
    ArenaMap,
    component_colours,
    dash_shade,
    draw_trails,
    swarm_style,
)

#: Height (m) of the flat overlays above the floor, below every body's top.
_OVERLAY_Z = 0.004
#: Paper-style floor and wall colours (RGBA 0-1; the lights scale them).
_FLOOR_RGBA = (1.0, 1.0, 1.0, 1.0)
_WALL_RGBA = (0.08, 0.08, 0.08, 1.0)
#: Dashes per communication ring.
_DASHES = 36
def link_slots(n_agents: int) -> int:
    """Scene slots kept for communication links: every pair up to 256 agents, else 32 per
    agent (swarm tasks list at most ``comm_k`` = 16 neighbours per cat; a full ``n^2``
    budget is a million geoms at 1,024 cats)."""
    n = int(n_agents)
    return n * (n - 1) // 2 if n <= 256 else 32 * n


class ArenaRenderer:
    """Offscreen MuJoCo renderer of one continuous task at ``size`` x ``size`` pixels.

    Holds a GL context (see :mod:`swarm_bench.rendering.gl`); reuse one instance for many
    frames and call :meth:`close` (or let it be collected) when done.
    """

    def __init__(self, env, size: int):
        inner = getattr(env, "unwrapped", env)
        self.env = inner
        self.size = int(size)
        self.map = ArenaMap(float(inner.world_size), self.size)
        m = copy.copy(inner.mj_model)  # private: camera, buffer size and colours change below
        m.vis.global_.offwidth = max(m.vis.global_.offwidth, self.size)
        m.vis.global_.offheight = max(m.vis.global_.offheight, self.size)
        cam = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_CAMERA, "top")
        if cam < 0:
            raise ValueError(f"{inner.task_id}: the scene has no camera named 'top' to render from")
        m.cam_projection[cam] = mujoco.mjtProjection.mjPROJ_ORTHOGRAPHIC
        m.cam_fovy[cam] = self.map.extent  # orthographic: the view's height in metres
        m.cam_pos[cam][:2] = self.map.world / 2
        m.vis.headlight.diffuse[:] = 0.5
        m.vis.headlight.ambient[:] = 0.3
        m.vis.headlight.specular[:] = 0.0  # no highlights: flat colours read as in a figure
        m.light_specular[:] = 0.0
        # Headlight (0.3 ambient + 0.5 diffuse) plus 0.2 from the scene's lights: an upward
        # face gets light 1.0, so overlays and bodies show their own colours, not washed out.
        m.light_diffuse[:] = 0.2
        for g in range(m.ngeom):  # paper style: plain floor, walls as solid dark edges
            name = mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_GEOM, g) or ""
            if name == "floor" or name.startswith("wall"):
                m.geom_matid[g] = -1
                m.geom_rgba[g] = _FLOOR_RGBA if name == "floor" else _WALL_RGBA
        self.model = m
        self.data = mujoco.MjData(m)
        self._mouse_geoms = np.array([mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, f"mouse{k}/body")
                                      for k in range(getattr(inner, "n_mice", 0))], np.int64)
        self._mouse_rgba = m.geom_rgba[self._mouse_geoms[self._mouse_geoms >= 0]].copy()
        self._ctx = gl.context(self.size, self.size)
        n = inner.num_agents
        self.swarm = swarm_style(n)
        self.scene = mujoco.MjvScene(m, maxgeom=m.ngeom + 2 * n + link_slots(n) + 16)  # + disc, label, links
        self.scene.flags[mujoco.mjtRndFlag.mjRND_SHADOW] = 0      # flat top view: shadows only blur
        self.scene.flags[mujoco.mjtRndFlag.mjRND_REFLECTION] = 0
        self.option = mujoco.MjvOption()
        self.camera = mujoco.MjvCamera()
        self.camera.type = mujoco.mjtCamera.mjCAMERA_FIXED
        self.camera.fixedcamid = cam
        self.pert = mujoco.MjvPerturb()
        self.con = mujoco.MjrContext(m, mujoco.mjtFontScale.mjFONTSCALE_150)
        mujoco.mjr_setBuffer(mujoco.mjtFramebuffer.mjFB_OFFSCREEN, self.con)
        self.viewport = mujoco.MjrRect(0, 0, self.size, self.size)
        self._rgb = np.zeros((self.size, self.size, 3), np.uint8)

    def close(self) -> None:
        """Free the GL resources."""
        if self._ctx is not None:
            # The MuJoCo context must be freed with its own GL context current (another
            # renderer's may be current when the garbage collector gets here).
            self._ctx.make_current()
            self.con.free()
            self._ctx.free()
            self._ctx = None

    def __del__(self):
        try:
            self.close()
        except Exception:  # interpreter shutdown: the GL library may be gone already
            pass

    def frame(self, qpos: np.ndarray, agent_pos: np.ndarray, target_active: np.ndarray,
              comm: np.ndarray, components: np.ndarray, mocap_pos: np.ndarray | None = None,
              target_pos: np.ndarray | None = None, trails=None) -> np.ndarray:
        """``[size, size, 3]`` uint8 image of one state.

        Args:
            qpos: ``[nq]`` joint positions of the scene (the task state's ``qpos``).
            agent_pos: ``[n, 2]`` cat positions (m), for the overlays.
            target_active: ``[n_mice]`` bool; inactive (caught) mice are drawn grey.
            comm: ``[n, n]`` bool communication adjacency.
            components: ``[n]`` int component labels.
            mocap_pos: ``[nmocap, 3]`` positions of the scene's mocap bodies (m), from the
                env's optional ``mocap_pos(state)``; None leaves the model's defaults.
            target_pos: ``[n_mice, 2]`` mouse positions (m): caught ones get a cross.
            trails: ``(cat_paths [L, n, 2], mouse_paths [L, m', 2])`` recent positions (m),
                oldest first (:func:`~swarm_bench.rendering.frames.trails`), drawn as fading
                lines up to each body; None or ``L < 2`` draws none; the swarm style never.
        """
        m, d = self.model, self.data
        self._ctx.make_current()
        d.qpos[:] = qpos
        if mocap_pos is not None:
            d.mocap_pos[:] = mocap_pos
        mujoco.mj_kinematics(m, d)
        mujoco.mj_camlight(m, d)
        ok = self._mouse_geoms >= 0
        grey = np.r_[np.asarray(CAUGHT) / 255.0, 1.0]
        m.geom_rgba[self._mouse_geoms[ok]] = np.where(np.asarray(target_active, bool)[ok, None],
                                                      self._mouse_rgba, grey)
        mujoco.mjv_updateScene(m, d, self.option, self.pert, self.camera, mujoco.mjtCatBit.mjCAT_ALL,
                               self.scene)
        self._overlays(np.asarray(agent_pos, np.float64), np.asarray(comm, bool), np.asarray(components))
        mujoco.mjr_render(self.viewport, self.scene, self.con)
        mujoco.mjr_readPixels(self._rgb, None, self.viewport, self.con)
        caught = None
        if target_pos is not None:
            caught = np.asarray(target_pos, np.float64)[~np.asarray(target_active, bool)]
        rgb = self._rgb[::-1]
        if self.swarm:
            return self._dots(rgb, np.asarray(agent_pos, np.float64), target_pos, target_active)
        return self._rings(rgb, np.asarray(agent_pos, np.float64), np.asarray(components), caught, trails)

    def _dots(self, rgb: np.ndarray, pos: np.ndarray, target_pos, target_active) -> np.ndarray:
        """Swarm style: every cat (and mouse, when positions are given) drawn as a dot of at
        least :data:`MIN_DOT_PX` pixels over MuJoCo's bodies, caught mice grey."""
        image = need("PIL.Image", "drawing frames")
        draw = need("PIL.ImageDraw", "drawing frames")
        im = image.fromarray(np.ascontiguousarray(rgb))
        d = draw.Draw(im)
        cfg = self.env.cfg
        groups = []
        if target_pos is not None:
            on = np.asarray(target_active, bool)
            tpos = np.asarray(target_pos, np.float64)
            r_m = max(MIN_DOT_PX, self.map.metres(float(getattr(cfg, "mouse_radius", 0.08))))
            groups += [(tpos[~on], r_m, CAUGHT), (tpos[on], r_m, MOUSE)]
        groups.append((pos, max(MIN_DOT_PX, self.map.metres(float(getattr(cfg, "cat_radius", 0.1)))), AGENT))
        for xy, r, colour in groups:
            for cx, cy in self.map.to_pixel(xy):  # host-side drawing, one dot per body
                d.ellipse((cx - r, cy - r, cx + r, cy + r), fill=colour)
        return np.asarray(im)

    def _rings(self, rgb: np.ndarray, pos: np.ndarray, components: np.ndarray,
               caught: np.ndarray | None = None, trails=None) -> np.ndarray:
        """The image (OpenGL rows already flipped) with the trails, each observation disc's
        outline, each communication range as a dashed ring and a cross on each caught mouse."""
        image = need("PIL.Image", "drawing frames")
        draw = need("PIL.ImageDraw", "drawing frames")
        im = image.fromarray(np.ascontiguousarray(rgb))
        d = draw.Draw(im)
        width = max(1, round(self.size / 240))
        if trails is not None:
            cfg = self.env.cfg
            for paths, colour, body in ((trails[0], AGENT, getattr(cfg, "cat_radius", 0.1)),
                                        (trails[1], MOUSE, getattr(cfg, "mouse_radius", 0.08))):
                draw_trails(d, self.map.to_pixel(paths), colour, width + 1, self.map.metres(float(body)))
        r = self.map.metres(float(self.env.obs_radius))
        rc = self.map.metres(float(self.env.comm_radius))
        step = 360.0 / _DASHES
        for (cx, cy), c in zip(self.map.to_pixel(pos), component_colours(components), strict=True):
            colour = tuple(int(v) for v in c)
            if r > 0:
                d.ellipse((cx - r, cy - r, cx + r, cy + r), outline=colour, width=width)
            if rc > 0:
                for k in range(_DASHES):  # dashed, darker: stands out also on the disc's outline
                    d.arc((cx - rc, cy - rc, cx + rc, cy + rc), k * step, k * step + 0.55 * step,
                          fill=dash_shade(colour), width=width + 1)
        if caught is not None and len(caught):
            s = self.map.metres(float(getattr(self.env.cfg, "mouse_radius", 0.08))) * 1.1 + 1
            for cx, cy in self.map.to_pixel(caught):
                d.line((cx - s, cy - s, cx + s, cy + s), fill=(0, 0, 0), width=max(2, width))
                d.line((cx - s, cy + s, cx + s, cy - s), fill=(0, 0, 0), width=max(2, width))
        return np.asarray(im)

    # ------------------------------------------------------------------ overlays
    def _add(self, kind, size, pos, rgba, mat=None):
        scn = self.scene
        if scn.ngeom >= scn.maxgeom:
            return None
        g = scn.geoms[scn.ngeom]
        mujoco.mjv_initGeom(g, kind, np.asarray(size, np.float64), np.asarray(pos, np.float64),
                            np.eye(3).ravel() if mat is None else mat, np.asarray(rgba, np.float32))
        g.label = ""  # scene slots are reused between frames and mjv_initGeom keeps old labels
        scn.ngeom += 1
        return g

    def _line(self, a, b, width, rgba):
        # mjv_connector sets only the shape; initialise the slot first (a fresh scene's
        # slots hold garbage material/texture ids that crash mjr_render).
        g = self._add(mujoco.mjtGeom.mjGEOM_CAPSULE, [width, 0, 0], np.r_[a, _OVERLAY_Z * 2], rgba)
        if g is not None:
            mujoco.mjv_connector(g, mujoco.mjtGeom.mjGEOM_CAPSULE, width, np.r_[a, _OVERLAY_Z * 2],
                                 np.r_[b, _OVERLAY_Z * 2])

    def _overlays(self, pos: np.ndarray, comm: np.ndarray, components: np.ndarray) -> None:
        """Observation discs (not in the swarm style), communication links, id labels (up to
        :data:`LABELS_UP_TO` agents); host loops over agents and links (rendering is host-side)."""
        env = self.env
        colours = component_colours(components) / 255.0
        r = 0.0 if self.swarm else float(env.obs_radius)
        px = 0.6 if self.swarm else 2.5  # capsule radius in pixels: links ~5 px wide, 1-2 in a swarm
        width = self.map.extent / self.size * px
        if r > 0:
            for p, c in zip(pos, colours, strict=True):
                self._add(mujoco.mjtGeom.mjGEOM_CYLINDER, [r, 0.0005, 0], np.r_[p, _OVERLAY_Z],
                          np.r_[c, 0.13])
        for i, j in zip(*np.nonzero(np.triu(comm, 1)), strict=True):  # the links, never all n^2 pairs
            self._line(pos[i], pos[j], width, np.r_[colours[i], 1.0])
        if len(pos) <= LABELS_UP_TO:
            body = float(getattr(env.cfg, "cat_radius", 0.1))
            z = 2 * body + 0.05
            # Beside the body (up and to the right), not on it: touching cats keep visible bodies.
            off = np.array([1.2 * body, 1.2 * body])
            for i, p in enumerate(pos):
                label = self._add(mujoco.mjtGeom.mjGEOM_SPHERE, [1e-4, 0, 0], np.r_[p + off, z], [0, 0, 0, 0])
                if label is not None:
                    label.label = str(i)
