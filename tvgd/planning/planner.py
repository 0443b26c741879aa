"""GraspPlanner: raw RGB-D from a camera in, grasps with force out (pixels, or the robot frame).

    planner = GraspPlanner.from_checkpoint("outputs/train/.../checkpoints/last.ckpt")
    grasps = planner.plan(rgb, depth)                      # list of Grasp, force in newtons
    xyz_phi_w_f = planner.to_robot(grasps, depth, K, T_robot_camera)

Inputs are checked at the door: shapes and dtypes, non-finite depth, depth that looks like
millimetres (pass ``depth_scale=0.001``), a crop centre that is not a point of the image.
"""

from __future__ import annotations

import contextlib

import numpy as np
import torch

from ..grasp import Grasp, GraspRectangles, detect_grasps
from ..grasp.transforms import clamped_center, crop_matrix, warp_rgbd
from ..io.images import depth_unit_problem
from ..models.checkpoints import load_checkpoint, load_safetensors, network_from_checkpoint
from ..inputs import DEPTH_INPUTS, depth_input_image, normalise_inputs, recorded_depth_input
from ..models.precision import resolve
from ..models.registry import network_name
from ..models.rotations import check_test_time_rotations, rotation_averaged
from ..tactile import FSRModel
from ..errors import SettingsError


def _planner_settings(meta: dict) -> dict:
    """Constructor arguments from a checkpoint's hyper-parameters (or the exported .json)."""
    data = meta.get("data_settings") or {}
    return dict(output_size=data.get("output_size", 336), crop_size=data.get("crop_size"),
                width_scale=meta.get("width_scale", 150.0), fsr=FSRModel(**(meta.get("fsr") or {})),
                depth_input=recorded_depth_input(data))


class GraspPlanner:
    def __init__(self, net: torch.nn.Module, output_size: int, crop_size: float | None = None,
                 width_scale: float = 150.0, fsr: FSRModel = FSRModel(), n_grasps: int = 1,
                 device: str | None = None, precision: str = "auto", channels_last: bool = True,
                 depth_scale: float = 1.0, depth_input: str = "range", test_time_rotations: int = 1):
        # measured in benchmarks/README.md: channels_last always; bf16 only where the hardware has
        # bf16 units and bf16 was measured faster for this network ("auto": tvgd.models.precision)
        precision = str(precision)
        if precision not in ("auto", "32", "bf16"):
            raise SettingsError(f"precision must be 'auto', '32' or 'bf16', got {precision!r}")
        if not depth_scale > 0:
            raise SettingsError(f"depth_scale is metres per depth unit (0.001 for millimetres), got {depth_scale!r}")
        self.depth_scale = float(depth_scale)
        if depth_input not in DEPTH_INPUTS:
            raise SettingsError(f"depth_input must be one of {DEPTH_INPUTS}, got {depth_input!r}")
        self.depth_input = depth_input           # from the checkpoint: what the network was trained on
        self.device = torch.device(device or ("cuda" if torch.cuda.is_available() else "cpu"))
        precision = resolve(precision, self.device.type, "inference", network_name(net))
        self.memory_format = torch.channels_last if channels_last else torch.contiguous_format
        self.net = net.eval().to(self.device, memory_format=self.memory_format)
        self.output_size, self.crop_size = int(output_size), float(crop_size or output_size)
        self.width_scale, self.fsr, self.n_grasps, self.precision = float(width_scale), fsr, n_grasps, precision
        # 4: the maps averaged over the crop turned by quarter turns (tvgd.models.rotations), 4x the forward
        self.test_time_rotations = check_test_time_rotations(test_time_rotations)

    @classmethod
    def from_checkpoint(cls, path, **kwargs) -> "GraspPlanner":
        ckpt = load_checkpoint(path)
        return cls(network_from_checkpoint(ckpt, path), **{**_planner_settings(ckpt["hyper_parameters"]), **kwargs})

    @classmethod
    def from_safetensors(cls, path, **kwargs) -> "GraspPlanner":
        """Load weights exported by ``tvgd.planning.export_safetensors`` (config from the .json beside them)."""
        net, meta = load_safetensors(path)
        return cls(net, **{**_planner_settings(meta), **kwargs})

    def check_inputs(self, rgb: np.ndarray, depth: np.ndarray) -> np.ndarray:
        """Depth in metres (float32) after the checks; a ValueError says what is wrong."""
        if not isinstance(rgb, np.ndarray) or rgb.dtype != np.uint8 or rgb.ndim != 3 or rgb.shape[2] != 3:
            raise SettingsError(f"rgb must be an H x W x 3 uint8 array, got "
                                f"{getattr(rgb, 'shape', type(rgb))} {getattr(rgb, 'dtype', '')}")
        if not isinstance(depth, np.ndarray) or depth.ndim != 2 or not np.issubdtype(depth.dtype, np.floating):
            raise SettingsError(f"depth must be an H x W float array in metres, got "
                                f"{getattr(depth, 'shape', type(depth))} {getattr(depth, 'dtype', '')}")
        if rgb.shape[:2] != depth.shape:
            raise SettingsError(f"rgb is {rgb.shape[1]}x{rgb.shape[0]} but depth is {depth.shape[1]}x{depth.shape[0]}")
        bad = ~np.isfinite(depth)
        if bad.any():
            raise SettingsError(f"depth has {int(bad.sum())} NaN / inf pixels; inpaint them first "
                                "(tvgd.io.inpaint_depth(depth, ~np.isfinite(depth)))")
        metres = depth.astype(np.float32) * self.depth_scale
        problem = depth_unit_problem(metres)
        if problem:
            raise SettingsError(f"{problem}; pass depth_scale=0.001 to GraspPlanner for millimetres")
        return metres

    def _autocast(self):
        if self.precision == "bf16":
            return torch.autocast(self.device.type, dtype=torch.bfloat16)
        return contextlib.nullcontext()

    def prepare(self, rgb: np.ndarray, depth: np.ndarray, center=None):
        """The network's input crop around ``center`` (x, y pixels; default: the image centre) of
        a full image, as the dataset builder makes it: cropped and resized, then the checkpoint's
        depth input (the depth, or its height above the table fitted in the crop). Returns
        (rgb crop, depth crop, the crop's affine map)."""
        depth = self.check_inputs(rgb, depth)
        h, w = depth.shape
        if center is None:
            center = ((w - 1) / 2, (h - 1) / 2)
        c = np.asarray(center, dtype=np.float64)
        if c.shape != (2,) or not np.isfinite(c).all() or not (0 <= c[0] <= w - 1 and 0 <= c[1] <= h - 1):
            raise SettingsError(f"center must be an (x, y) pixel of the {w}x{h} image, got {center!r}")
        m = crop_matrix(clamped_center(c, depth.shape, self.crop_size), self.crop_size, self.output_size)
        rgb_c, depth_c = warp_rgbd(rgb, depth, m, self.output_size)
        depth_c, _ = depth_input_image(depth_c, self.depth_input)
        return rgb_c, depth_c, m

    def _forward(self, rgb: torch.Tensor, depth: torch.Tensor) -> dict:
        return self.net(rgb.contiguous(memory_format=self.memory_format), depth.contiguous(memory_format=self.memory_format))

    @torch.inference_mode()
    def crop_maps(self, rgb_crop: np.ndarray, depth_crop: np.ndarray) -> dict:
        """Network maps of a prepared input crop (``prepare``, or a dataset file's row, which holds
        the same): uint8 RGB (S, S, 3) and the depth input (S, S); averaged over the crop's
        ``test_time_rotations`` turns."""
        x_rgb, x_depth = normalise_inputs(torch.from_numpy(np.ascontiguousarray(rgb_crop)).permute(2, 0, 1)[None].to(self.device),
                                          torch.from_numpy(np.ascontiguousarray(depth_crop))[None, None].to(self.device))
        with self._autocast():
            out = rotation_averaged(self._forward, x_rgb, x_depth, self.test_time_rotations)
        maps = {k: v[0].float().cpu().numpy() for k, v in out.items()}
        return {k: (v[0] if k != "force" else v) for k, v in maps.items()}

    def predict_maps(self, rgb: np.ndarray, depth: np.ndarray, center=None):
        """Network maps for the crop around ``center`` (x, y pixels; default: the image centre) of a
        full image, and the crop's affine map."""
        rgb_c, depth_c, m = self.prepare(rgb, depth, center)
        return self.crop_maps(rgb_c, depth_c), m

    def plan(self, rgb: np.ndarray, depth: np.ndarray, n_grasps: int | None = None, center=None) -> list[Grasp]:
        """Top grasps in the input image's pixels; ``force`` is (left, right) in newtons."""
        maps, m = self.predict_maps(rgb, depth, center)
        grasps = detect_grasps(maps["q"], maps["cos2"], maps["sin2"], maps["width"], maps.get("force"),
                               width_scale=self.width_scale, fsr=self.fsr, n_grasps=n_grasps or self.n_grasps)
        if not grasps:
            return []
        inverse = np.linalg.inv(np.vstack([m, [0, 0, 1]]))[:2]
        rects = GraspRectangles.from_grasps(grasps).transformed(inverse)
        return [Grasp(r.center, r.angle, r.opening, r.jaw, quality=g.quality, force=g.force)
                for g, r in zip(grasps, rects.as_grasps())]

    @staticmethod
    def to_robot(grasps: list[Grasp], depth: np.ndarray, intrinsics, camera_to_robot, depth_scale: float = 1.0,
                 window: int = 7) -> np.ndarray:
        """(x, y, z, phi, w, f) per grasp in the robot frame (TVGD paper, Eq. 3).

        The grasp centre and both ends of its opening are back-projected through ``intrinsics``
        (3x3) with the depth at the centre and moved by ``camera_to_robot`` (4x4). The depth is the
        median of the valid (finite, positive) pixels in a ``window`` x ``window`` patch around the
        centre, so a hole or a speckle there does not throw the pose; a grasp with no valid depth
        around it is an error naming it. ``phi`` is the opening direction's angle in the robot's
        x-y plane, ``w`` the opening in metres, ``f`` the mean fingertip force in newtons (NaN when
        the model has no force head).
        """
        k = np.asarray(intrinsics, dtype=np.float64)
        t = np.asarray(camera_to_robot, dtype=np.float64)
        if k.shape != (3, 3) or t.shape != (4, 4):
            raise SettingsError(f"intrinsics must be 3x3 and camera_to_robot 4x4, got {k.shape} and {t.shape}")
        depth = np.asarray(depth, dtype=np.float64) * depth_scale
        problem = depth_unit_problem(depth)
        if problem:
            raise SettingsError(f"{problem}; pass depth_scale=0.001 for millimetres")
        k_inv = np.linalg.inv(k)
        out = []
        h, w = depth.shape
        r = window // 2
        for i, g in enumerate(grasps):
            u, v = g.center
            row, col = int(np.clip(round(v), 0, h - 1)), int(np.clip(round(u), 0, w - 1))
            patch = depth[max(row - r, 0):row + r + 1, max(col - r, 0):col + r + 1]
            valid = patch[np.isfinite(patch) & (patch > 0)]
            if valid.size == 0:
                raise SettingsError(f"grasp {i} at pixel ({u:.0f}, {v:.0f}) has no valid depth within "
                                    f"{window}x{window} pixels: cannot place it in the robot frame")
            z = float(np.median(valid))
            opening_dir = np.array([np.cos(g.angle), -np.sin(g.angle)]) * g.opening / 2
            pts = np.array([[u, v], [u, v] - opening_dir, [u, v] + opening_dir])
            cam = (k_inv @ np.c_[pts, np.ones(3)].T).T * z
            robot = (t[:3, :3] @ cam.T).T + t[:3, 3]
            d = robot[2] - robot[1]
            f = float(np.mean(g.force)) if g.force is not None else float("nan")
            out.append([*robot[0], float(np.arctan2(d[1], d[0])), float(np.linalg.norm(d)), f])
        return np.array(out).reshape(-1, 6)
