"""Headless RGB-D rendering of the bench camera.

Transparent objects show in colour but not in depth: a structured-light or time-of-flight camera
sees the table through clear plastic and glass, so their pixels read the table behind them.

One OpenGL context per process (creating one costs 0.2-0.5 s); each compiled scene only needs a
new ``MjrContext`` (about 5 ms). Backends, in order: ``MUJOCO_GL`` as set (EGL by default), then
a ray-cast fallback with ``mj_multiRay`` when no OpenGL context can be made (exact depth, flat
shaded colours), so dataset building works on machines without EGL or OSMesa.
"""

from __future__ import annotations

import logging
import os

import numpy as np

from . import mujoco
from .bench import TRANSPARENT_GROUP, Bench
from ..errors import SettingsError

log = logging.getLogger(__name__)


class _GLBackend:
    def __init__(self, width: int, height: int):
        from mujoco.gl_context import GLContext  # raises when the chosen GL library is missing
        self.width, self.height = width, height
        self.gl = GLContext(width, height)
        self.gl.make_current()
        self.name = os.environ.get("MUJOCO_GL", "glfw")
        self._model = None
        self._context = None
        self.option = mujoco.MjvOption()
        self.camera = mujoco.MjvCamera()
        self.camera.type = mujoco.mjtCamera.mjCAMERA_FIXED
        self.viewport = mujoco.MjrRect(0, 0, width, height)
        self.rgb = np.empty((height, width, 3), dtype=np.uint8)
        self.zbuf = np.empty((height, width), dtype=np.float32)

    def _bind(self, model: mujoco.MjModel) -> None:
        if model is self._model:
            return
        if self._context is not None:
            self._context.free()
        self._model = model
        self.scene = mujoco.MjvScene(model, maxgeom=256)
        self._context = mujoco.MjrContext(model, mujoco.mjtFontScale.mjFONTSCALE_150)
        mujoco.mjr_setBuffer(mujoco.mjtFramebuffer.mjFB_OFFSCREEN, self._context)

    def render(self, model, data, camera_id: int, hidden_group: int | None = None) -> tuple[np.ndarray, np.ndarray]:
        self.gl.make_current()
        self._bind(model)
        self.camera.fixedcamid = camera_id
        self.option.geomgroup[:] = 1
        if hidden_group is not None:
            self.option.geomgroup[hidden_group] = 0
        mujoco.mjv_updateScene(model, data, self.option, None, self.camera, mujoco.mjtCatBit.mjCAT_ALL, self.scene)
        mujoco.mjr_render(self.viewport, self.scene, self._context)
        mujoco.mjr_readPixels(self.rgb, self.zbuf, self.viewport, self._context)
        # OpenGL rows start at the bottom; the z-buffer is non-linear in distance
        extent = model.stat.extent
        near, far = model.vis.map.znear * extent, model.vis.map.zfar * extent
        depth = near / (1 - self.zbuf[::-1] * (1 - near / far))
        return self.rgb[::-1].copy(), depth.astype(np.float32)

    def close(self) -> None:
        if self._context is not None:
            self._context.free()
            self._context = None
        self.gl.free()


class _RayCastBackend:
    """Depth by casting one ray per pixel; colour = the hit geom's colour, Lambert-shaded."""

    name = "raycast"

    def __init__(self, width: int, height: int):
        self.width, self.height = width, height

    def render(self, model, data, camera_id: int, hidden_group: int | None = None) -> tuple[np.ndarray, np.ndarray]:
        h, w = self.height, self.width
        fovy = np.deg2rad(model.cam_fovy[camera_id])
        f = (h / 2) / np.tan(fovy / 2)
        cols, rows = np.meshgrid(np.arange(w) - (w - 1) / 2, np.arange(h) - (h - 1) / 2)
        # camera frame: x right, y up, looking down -z (MuJoCo's convention)
        rays_cam = np.stack([cols / f, -rows / f, -np.ones_like(cols)], axis=-1).reshape(-1, 3)
        rot = data.cam_xmat[camera_id].reshape(3, 3)
        rays = rays_cam @ rot.T
        norms = np.linalg.norm(rays, axis=1, keepdims=True)
        n = len(rays)
        geom = np.empty(n, dtype=np.int32)
        dist = np.empty(n)
        normal = np.empty(3 * n)
        groups = np.ones(mujoco.mjNGROUP, dtype=np.uint8)
        if hidden_group is not None:
            groups[hidden_group] = 0
        mujoco.mj_multiRay(model, data, data.cam_xpos[camera_id].copy(), (rays / norms).ravel(), groups, True, -1,
                           geom, dist, normal, n, 100.0)
        hit = geom >= 0
        depth = np.where(hit, dist / norms[:, 0], 0.0)           # distance along the optical axis
        light = np.array([0.0, 0.0, 1.0])
        shade = np.clip(normal.reshape(-1, 3) @ light, 0.2, 1.0)
        colours = np.where(hit[:, None], model.geom_rgba[np.maximum(geom, 0), :3] * shade[:, None], 0.0)
        rgb = (np.clip(colours, 0, 1) * 255).astype(np.uint8).reshape(h, w, 3)
        return rgb, depth.reshape(h, w).astype(np.float32)

    def close(self) -> None:
        pass


def clear_mask(depth: np.ndarray, surface: np.ndarray) -> np.ndarray:
    """The pixels where a clear object is in front: its surface nearer than what is seen through it
    (``SceneRenderer.render_clear``'s two depths)."""
    return depth - surface > 1e-4


class SceneRenderer:
    """Renders a bench's camera as (RGB uint8 (H, W, 3), z-depth float32 metres (H, W)).

    ``backend``: ``"auto"`` (OpenGL as ``MUJOCO_GL`` says, else ray casting), ``"gl"`` or ``"raycast"``.
    """

    def __init__(self, image_size=(336, 336), backend: str = "auto"):
        rows, cols = image_size
        self.image_size = (rows, cols)
        if backend not in ("auto", "gl", "raycast"):
            raise SettingsError(f"render backend must be 'auto', 'gl' or 'raycast', got {backend!r}")
        self.backend = None
        if backend in ("auto", "gl") and os.environ.get("MUJOCO_GL", "").lower() not in ("disable", "disabled", "off"):
            try:
                self.backend = _GLBackend(cols, rows)
            except Exception as err:      # no EGL / OSMesa / display: say why, then fall back
                if backend == "gl":
                    raise RuntimeError(f"OpenGL rendering with MUJOCO_GL={os.environ.get('MUJOCO_GL')!r} "
                                       f"failed: {err}") from err
                log.warning("OpenGL rendering (MUJOCO_GL=%s) is not available (%s): rendering falls back to "
                            "ray casting (exact depth, flat colours)", os.environ.get("MUJOCO_GL"), err)
        if self.backend is None:
            self.backend = _RayCastBackend(cols, rows)

    @property
    def name(self) -> str:
        return self.backend.name

    def render(self, bench: Bench, transparent_mask: bool = False):
        """(RGB, z-depth); with ``transparent_mask``, also the (H, W) mask of the pixels where a
        clear object is in front of what the depth image shows."""
        rgb, depth, surface = self.render_clear(bench)
        if transparent_mask:
            return rgb, depth, clear_mask(depth, surface)
        return rgb, depth

    def render_clear(self, bench: Bench):
        """(RGB, z-depth through clear objects, z-depth of every surface, clear ones included): the
        two depths differ where a clear object is in front (``DepthNoise.transparent_seen`` mixes them)."""
        rows, cols = bench.config.camera.image_size
        if (rows, cols) != self.image_size:
            raise SettingsError(f"the bench's camera is {rows}x{cols}, this renderer {self.image_size}")
        mujoco.mj_forward(bench.model, bench.data)
        camera = bench.model.camera("top").id
        rgb, surface = self.backend.render(bench.model, bench.data, camera)
        depth = surface
        if any(p.obj.transparent for p in bench.scene.objects):
            # a depth camera sees through clear objects: depth from a pass without them
            _, depth = self.backend.render(bench.model, bench.data, camera, hidden_group=TRANSPARENT_GROUP)
            # OpenGL writes no depth for see-through colours: their surface comes from an opaque pass
            clear = bench.model.geom_group == TRANSPARENT_GROUP
            alpha = bench.model.geom_rgba[clear, 3].copy()
            bench.model.geom_rgba[clear, 3] = 1.0
            try:
                _, surface = self.backend.render(bench.model, bench.data, camera)
            finally:
                bench.model.geom_rgba[clear, 3] = alpha
        return rgb, depth, surface

    def close(self) -> None:
        self.backend.close()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


_PROCESS_RENDERER = None


def process_renderer(image_size) -> SceneRenderer:
    """This process's renderer for ``image_size``, made once (an OpenGL context costs 0.1-0.5 s);
    for workers that render many scenes."""
    global _PROCESS_RENDERER
    if _PROCESS_RENDERER is None or _PROCESS_RENDERER.image_size != tuple(image_size):
        _PROCESS_RENDERER = SceneRenderer(tuple(image_size))
    return _PROCESS_RENDERER
