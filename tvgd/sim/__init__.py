"""The simulated tactile grasping bench on MuJoCo.

- ``objects``: the object library and material presets;
- ``bench``: scene model, gripper with tactile pads, sensor read-outs, camera geometry;
- ``episodes``: grasp-lift-shake, force-controlled grasp, height sweep, minimal holding force;
- ``scenes``: random scenes of 1-4 objects; ``render``: headless RGB-D of the top camera;
- ``grasp_dataset``: the simulated tactile-augmented Cornell-format dataset.

``MUJOCO_GL`` must be chosen before MuJoCo is first imported. The bench renders headless with EGL
unless the user set something else (``osmesa``, or ``disable`` for the ray-cast fallback). A
library that is missing would break MuJoCo's own import (it imports PyOpenGL for the chosen
platform at once), so that case is turned into the ray-cast fallback here, with a warning.
"""

import ctypes.util
import logging
import os

_GL_LIBRARY = {"egl": "EGL", "osmesa": "OSMesa"}


def _choose_gl() -> None:
    backend = os.environ.setdefault("MUJOCO_GL", "egl").lower()
    library = _GL_LIBRARY.get(backend)
    if library and ctypes.util.find_library(library) is None:
        logging.getLogger(__name__).warning(
            "MUJOCO_GL=%s but lib%s is not installed: rendering falls back to ray casting", backend, library)
        os.environ["MUJOCO_GL"] = "disable"
        if backend == "osmesa":
            os.environ.pop("PYOPENGL_PLATFORM", None)


_choose_gl()

import mujoco  # noqa: E402

__all__ = ["mujoco"]
