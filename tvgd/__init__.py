"""tvgd: tactile-aware robotic grasping."""

__version__ = "0.1.0"


def __getattr__(name):
    # imported on first use: dataset-building workers import tvgd without needing torch
    if name == "GraspPlanner":
        from .planning import GraspPlanner
        return GraspPlanner
    raise AttributeError(f"module 'tvgd' has no attribute {name!r}")
