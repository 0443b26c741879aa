"""Robot-side use of a trained network: camera RGB-D in, grasps with fingertip forces out.

    from tvgd.planning import GraspPlanner
    planner = GraspPlanner.from_checkpoint("outputs/train/.../checkpoints/last.ckpt")
"""

from .planner import GraspPlanner, export_safetensors, load_checkpoint, network_from_checkpoint

__all__ = ["GraspPlanner", "export_safetensors", "load_checkpoint", "network_from_checkpoint"]
