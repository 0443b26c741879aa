"""Pure grasp geometry: rectangles, angle conventions, target maps, post-processing, the Cornell metric.

No I/O and no torch here.
"""

from .maps import detect_grasps, render_grasp_maps, smooth_maps
from .metric import grasp_match, match_grasps, rectangle_iou, rectangle_iou_rasterised
from .rectangles import (Grasp, GraspRectangle, GraspRectangles, angle_difference,
                         corners_from_params, wrap_angle)

__all__ = [
    "Grasp", "GraspRectangle", "GraspRectangles", "angle_difference", "corners_from_params",
    "wrap_angle", "render_grasp_maps", "smooth_maps", "detect_grasps", "rectangle_iou",
    "rectangle_iou_rasterised", "grasp_match", "match_grasps",
]
