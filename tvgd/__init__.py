"""tvgd: tactile-aware robotic grasping."""

__version__ = "0.1.0"
