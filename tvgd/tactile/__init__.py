"""Tactile sensor models: the FSR fingertip read-out and a DIGIT-like optical tactile image."""

from .fsr import FSRModel
from .optical import optical_tactile_image

__all__ = ["FSRModel", "optical_tactile_image"]
