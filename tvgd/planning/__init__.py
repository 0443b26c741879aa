"""Robot-side use of a trained network: camera RGB-D in, grasps with fingertip forces out.

    from tvgd.planning import GraspPlanner
    planner = GraspPlanner.from_checkpoint("outputs/train/.../checkpoints/last.ckpt")
"""

from ..models.checkpoints import export_safetensors, load_checkpoint, network_from_checkpoint
from .planner import GraspPlanner

__all__ = ["GraspPlanner", "export_safetensors", "load_checkpoint", "network_from_checkpoint"]
