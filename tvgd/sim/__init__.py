"""The simulated tactile grasping bench on MuJoCo (see ``bench``, ``episodes``, ``render``).

``MUJOCO_GL`` must be chosen before MuJoCo is first imported; the bench renders headless with
EGL unless the user set something else (``osmesa``, or ``disable`` for the ray-cast fallback).
"""

import os

os.environ.setdefault("MUJOCO_GL", "egl")

import mujoco  # noqa: E402

__all__ = ["mujoco"]
