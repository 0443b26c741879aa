"""The simulated tactile grasping bench on MuJoCo.

- ``objects``: the object library and material presets; ``families``: material families (a look that
  shows what an object is made of, physics drawn from handbook ranges) and the force-control test objects;
- ``camera``: the RGB-D camera's pose, intrinsics and dataset presets;
- ``mjcf``: the gripper, pads, placed objects and scene, and the MJCF they are compiled from;
- ``bench``: the compiled scene: physics, gripper control, sensor read-outs;
- ``episodes``: grasp-lift-shake, force-controlled grasp, height sweep, minimal holding force;
- ``scenes``: random scenes of 1-4 objects; ``render``: headless RGB-D of the bench camera;
- ``depth_noise``: what a structured-light depth camera makes of a rendered depth image;
- ``appearance``: randomised looks (textures, lights, a room, distractors, camera jitter);
- ``assets``: mesh libraries converted into convex parts (pybullet's random_urdfs);
- ``grasp_dataset``: the simulated tactile-augmented Cornell-format dataset.

``MUJOCO_GL`` must be chosen before MuJoCo is first imported. The bench renders headless with EGL
unless the user set something else (``osmesa``, or ``disable`` for the ray-cast fallback). A
library that is missing would break MuJoCo's own import (it imports PyOpenGL for the chosen
platform at once), so a missing EGL falls back to OSMesa, and a missing OSMesa to ray casting,
with a warning. (An EGL library without a usable device fails later, when the first context is
made; ``render.SceneRenderer`` then falls back to ray casting.)
"""

import ctypes.util
import logging
import os

_GL_LIBRARY = {"egl": "EGL", "osmesa": "OSMesa"}


def _choose_gl() -> None:
    backend = os.environ.setdefault("MUJOCO_GL", "egl").lower()
    if backend not in _GL_LIBRARY or ctypes.util.find_library(_GL_LIBRARY[backend]):
        return
    fallback = "osmesa" if backend == "egl" and ctypes.util.find_library("OSMesa") else "disable"
    logging.getLogger(__name__).warning("MUJOCO_GL=%s but lib%s is not installed: rendering falls back to %s",
                                        backend, _GL_LIBRARY[backend],
                                        "OSMesa" if fallback == "osmesa" else "ray casting")
    os.environ["MUJOCO_GL"] = fallback
    if os.environ.get("PYOPENGL_PLATFORM", "").lower() == backend:
        os.environ.pop("PYOPENGL_PLATFORM")


_choose_gl()
# PyOpenGL announces at INFO that an optional speed-up module is missing; it is not needed here
logging.getLogger("OpenGL.acceleratesupport").setLevel(logging.WARNING)

import mujoco  # noqa: E402

__all__ = ["mujoco"]
