"""Tactile sensor models: the FSR fingertip read-out, a DIGIT-like optical tactile image, and the
contact-area ellipse of an optical tactile image."""

from .contact import ContactArea, Ellipse, NoContact, delta_p
from .fsr import FSRModel
from .optical import optical_tactile_image

__all__ = ["ContactArea", "Ellipse", "FSRModel", "NoContact", "delta_p", "optical_tactile_image"]
