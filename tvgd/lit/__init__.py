"""LightningModules."""

from .grasp_module import GraspDetectionModule

__all__ = ["GraspDetectionModule"]
