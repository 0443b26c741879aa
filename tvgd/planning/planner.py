"""GraspPlanner: raw RGB-D from a camera in, grasps with force out (pixels, or the robot frame).

    planner = GraspPlanner.from_checkpoint("checkpoints/last.ckpt")
    grasps = planner.plan(rgb, depth)                      # list of Grasp, force in newtons
    xyz_phi_w_f = planner.to_robot(grasps, depth, K, T_robot_camera)
"""

from __future__ import annotations

import contextlib
from pathlib import Path

import numpy as np
import torch
from hydra.utils import instantiate

from ..grasp import Grasp, GraspRectangles, detect_grasps
from ..grasp.transforms import clamped_center, crop_matrix, normalise_depth, normalise_rgb, warp_rgbd
from ..io import FSRModel


def load_checkpoint(path) -> dict:
    """A training checkpoint, loaded without executing code (tensors and plain data only)."""
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"{path}: checkpoint not found")
    return torch.load(path, map_location="cpu", weights_only=True)


def network_from_checkpoint(ckpt: dict) -> torch.nn.Module:
    hp = ckpt["hyper_parameters"]
    net = instantiate(hp["net_config"])
    state = {k[len("net."):]: v for k, v in ckpt["state_dict"].items() if k.startswith("net.")}
    net.load_state_dict(state)
    return net.eval()


def export_safetensors(ckpt_path, out_path) -> tuple[Path, Path]:
    """Weights for sharing: ``OUT.safetensors`` (the network's tensors) and ``OUT.json`` beside it
    (the network config and pre-/post-processing constants). Neither file can run code."""
    import json

    from safetensors.torch import save_file

    from ..io import atomic_path, write_text_atomic

    ckpt = load_checkpoint(ckpt_path)
    hp = ckpt["hyper_parameters"]
    net = network_from_checkpoint(ckpt)
    out = Path(out_path).with_suffix(".safetensors")
    with atomic_path(out) as tmp:
        save_file({k: v.contiguous() for k, v in net.state_dict().items()}, str(tmp))
    meta = {k: hp.get(k) for k in ("net_config", "data_settings", "width_scale", "fsr")}
    config = out.with_suffix(".json")
    write_text_atomic(config, json.dumps(meta, indent=2) + "\n")
    return out, config


def _planner_settings(meta: dict) -> dict:
    """Constructor arguments from a checkpoint's hyper-parameters (or the exported .json)."""
    data = meta.get("data_settings") or {}
    return dict(output_size=data.get("output_size", 336), crop_size=data.get("crop_size"),
                width_scale=meta.get("width_scale", 150.0), fsr=FSRModel(**(meta.get("fsr") or {})))


class GraspPlanner:
    def __init__(self, net: torch.nn.Module, output_size: int, crop_size: float | None = None,
                 width_scale: float = 150.0, fsr: FSRModel = FSRModel(), n_grasps: int = 1,
                 device: str | None = None, precision: str = "32", channels_last: bool = True):
        # defaults measured in benchmarks/README.md: channels_last fp32 is the fastest correct
        # setting on CPUs without AMX (bf16 autocast there is many times slower)
        if precision not in ("32", "bf16"):
            raise ValueError(f"precision must be '32' or 'bf16', got {precision!r}")
        self.device = torch.device(device or ("cuda" if torch.cuda.is_available() else "cpu"))
        self.memory_format = torch.channels_last if channels_last else torch.contiguous_format
        self.net = net.eval().to(self.device, memory_format=self.memory_format)
        self.output_size, self.crop_size = int(output_size), float(crop_size or output_size)
        self.width_scale, self.fsr, self.n_grasps, self.precision = float(width_scale), fsr, n_grasps, precision

    @classmethod
    def from_checkpoint(cls, path, **kwargs) -> "GraspPlanner":
        ckpt = load_checkpoint(path)
        return cls(network_from_checkpoint(ckpt), **{**_planner_settings(ckpt["hyper_parameters"]), **kwargs})

    @classmethod
    def from_safetensors(cls, path, **kwargs) -> "GraspPlanner":
        """Load weights exported by ``export_safetensors`` (config read from the .json beside them)."""
        import json

        from safetensors.torch import load_file

        path = Path(path)
        config = path.with_suffix(".json")
        for p in (path, config):
            if not p.is_file():
                raise FileNotFoundError(f"{p}: not found (export_safetensors writes both files)")
        meta = json.loads(config.read_text())
        net = instantiate(meta["net_config"])
        net.load_state_dict(load_file(str(path)))
        return cls(net.eval(), **{**_planner_settings(meta), **kwargs})

    @staticmethod
    def check_inputs(rgb: np.ndarray, depth: np.ndarray) -> None:
        if not isinstance(rgb, np.ndarray) or rgb.dtype != np.uint8 or rgb.ndim != 3 or rgb.shape[2] != 3:
            raise ValueError(f"rgb must be an H x W x 3 uint8 array, got "
                             f"{getattr(rgb, 'shape', type(rgb))} {getattr(rgb, 'dtype', '')}")
        if not isinstance(depth, np.ndarray) or depth.ndim != 2 or not np.issubdtype(depth.dtype, np.floating):
            raise ValueError(f"depth must be an H x W float array in metres, got "
                             f"{getattr(depth, 'shape', type(depth))} {getattr(depth, 'dtype', '')}")
        if rgb.shape[:2] != depth.shape:
            raise ValueError(f"rgb is {rgb.shape[1]}x{rgb.shape[0]} but depth is {depth.shape[1]}x{depth.shape[0]}")
        bad = ~np.isfinite(depth)
        if bad.any():
            raise ValueError(f"depth has {int(bad.sum())} NaN / inf pixels; inpaint them first "
                             "(tvgd.io.inpaint_depth(depth, ~np.isfinite(depth)))")

    def _autocast(self):
        if self.precision == "bf16":
            return torch.autocast(self.device.type, dtype=torch.bfloat16)
        return contextlib.nullcontext()

    @torch.inference_mode()
    def predict_maps(self, rgb: np.ndarray, depth: np.ndarray, center=None):
        """Network maps for the crop around ``center`` (default: image centre) and the crop's affine map."""
        self.check_inputs(rgb, depth)
        h, w = depth.shape
        c = clamped_center(np.array(center if center is not None else ((w - 1) / 2, (h - 1) / 2)),
                           depth.shape, self.crop_size)
        m = crop_matrix(c, self.crop_size, self.output_size)
        rgb_c, depth_c = warp_rgbd(rgb, depth.astype(np.float32), m, self.output_size)
        x_rgb = torch.from_numpy(normalise_rgb(rgb_c))[None].to(self.device, memory_format=self.memory_format)
        x_depth = torch.from_numpy(normalise_depth(depth_c))[None].to(self.device, memory_format=self.memory_format)
        with self._autocast():
            out = self.net(x_rgb, x_depth)
        maps = {k: v[0].float().cpu().numpy() for k, v in out.items()}
        return {k: (v[0] if k != "force" else v) for k, v in maps.items()}, m

    def plan(self, rgb: np.ndarray, depth: np.ndarray, n_grasps: int | None = None, center=None) -> list[Grasp]:
        """Top grasps in the input image's pixels; ``force`` is (left, right) in newtons."""
        maps, m = self.predict_maps(rgb, depth, center)
        grasps = detect_grasps(maps["q"], maps["cos2"], maps["sin2"], maps["width"], maps.get("force"),
                               width_scale=self.width_scale, n_grasps=n_grasps or self.n_grasps)
        if not grasps:
            return []
        inverse = np.linalg.inv(np.vstack([m, [0, 0, 1]]))[:2]
        rects = GraspRectangles.from_grasps(grasps).transformed(inverse)
        out = []
        for g, r in zip(grasps, rects.as_grasps()):
            force = None if g.force is None else tuple(float(f) for f in self.fsr.target_to_newtons(np.asarray(g.force)))
            out.append(Grasp(r.center, r.angle, r.opening, r.jaw, quality=g.quality, force=force))
        return out

    @staticmethod
    def to_robot(grasps: list[Grasp], depth: np.ndarray, intrinsics, camera_to_robot) -> np.ndarray:
        """(x, y, z, phi, w, f) per grasp in the robot frame (TVGD paper, Eq. 3).

        The grasp centre and both ends of its opening are back-projected with the depth at the
        centre through ``intrinsics`` (3x3) and moved by ``camera_to_robot`` (4x4). ``phi`` is the
        opening direction's angle in the robot's x-y plane, ``w`` the opening in metres, ``f`` the
        mean fingertip force in newtons (NaN when the model has no force head).
        """
        k = np.asarray(intrinsics, dtype=np.float64)
        t = np.asarray(camera_to_robot, dtype=np.float64)
        if k.shape != (3, 3) or t.shape != (4, 4):
            raise ValueError(f"intrinsics must be 3x3 and camera_to_robot 4x4, got {k.shape} and {t.shape}")
        k_inv = np.linalg.inv(k)
        out = []
        h, w = depth.shape
        for g in grasps:
            u, v = g.center
            z = float(depth[int(np.clip(round(v), 0, h - 1)), int(np.clip(round(u), 0, w - 1))])
            opening_dir = np.array([np.cos(g.angle), -np.sin(g.angle)]) * g.opening / 2
            pts = np.array([[u, v], [u, v] - opening_dir, [u, v] + opening_dir])
            cam = (k_inv @ np.c_[pts, np.ones(3)].T).T * z
            robot = (t[:3, :3] @ cam.T).T + t[:3, 3]
            d = robot[2] - robot[1]
            f = float(np.mean(g.force)) if g.force is not None else float("nan")
            out.append([*robot[0], float(np.arctan2(d[1], d[0])), float(np.linalg.norm(d)), f])
        return np.array(out).reshape(-1, 6)
