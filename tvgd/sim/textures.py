"""Procedural surface textures made here (numpy and OpenCV, nothing downloaded): wood, paper,
cloth and cardboard, the tables and backgrounds real grasping images have (Cornell's tables are
wood, cloth and paper; Jacquard randomises cardboard, paper, wood and cloth-like backgrounds).

Every image is a function of its parameters and seed, so a dataset's meta file needs only those.
The images tile: the noise is made periodic by filtering white noise in the Fourier domain, and
every stripe or thread has a whole number of periods across the image, so a surface repeated with
``texrepeat`` shows no seams.
"""

from __future__ import annotations

import cv2
import numpy as np

from ..errors import SettingsError

PATTERNS = ("wood", "paper", "cloth", "cardboard")


def _noise(rng: np.random.Generator, size: int, sx: float, sy: float | None = None, angle: float = 0.0) -> np.ndarray:
    """Periodic smooth noise, zero mean and unit std: white noise through a Gaussian of ``sx`` by
    ``sy`` pixels (std, along and across ``angle`` radians): elongated kernels give streaks."""
    sy = sx if sy is None else sy
    fy, fx = np.fft.fftfreq(size)[:, None], np.fft.rfftfreq(size)[None, :]
    u = fx * np.cos(angle) + fy * np.sin(angle)
    v = -fx * np.sin(angle) + fy * np.cos(angle)
    kernel = np.exp(-2 * np.pi ** 2 * ((u * sx) ** 2 + (v * sy) ** 2))
    out = np.fft.irfft2(np.fft.rfft2(rng.standard_normal((size, size))) * kernel, s=(size, size))
    return (out - out.mean()) / (out.std() + 1e-12)


def _cycles(size: int, period_px: float) -> int:
    """A whole number of periods across the image (so it tiles), at least 1."""
    return max(1, int(round(size / period_px)))


def _wood(rng, size, scale):
    y = np.mgrid[0:size, 0:size][0] / size
    # growth rings seen on a plank: bands across y, bent by smooth noise (the tree's warp, knots),
    # in ring spacings and stretched along the grain (x)
    n = _cycles(size, 18 * scale)
    bend = 0.45 * _noise(rng, size, 60 * scale, 20 * scale) + 0.1 * _noise(rng, size, 12 * scale)
    phase = y * n + bend
    band = (phase - np.floor(phase)) ** 3              # early wood fades slowly into a sharp dark late-wood line
    grain = _noise(rng, size, 30 * scale, 0.7 * scale)  # fine grain: streaks along x, the fibre direction
    return np.clip(0.8 * band + 0.12 * grain, 0, 1), 1 + 0.08 * grain + 0.03 * rng.standard_normal((size, size))


def _paper(rng, size, scale):
    # fibres: short thin streaks in three directions, barely visible; blotches: faint large unevenness
    fibres = sum(_noise(rng, size, 6 * scale, 0.6 * scale, a) for a in rng.uniform(0, np.pi, 3)) / np.sqrt(3)
    blotch = _noise(rng, size, 30 * scale)
    return np.clip(0.25 + 0.2 * blotch, 0, 1), 1 + 0.02 * fibres + 0.01 * rng.standard_normal((size, size))


def _cloth(rng, size, scale):
    # plain weave: warp threads along y, weft along x, each passing over and under the other in turn
    n = _cycles(size, 8 * scale)
    pitch = size / n
    y, x = np.mgrid[0:size, 0:size] + 0.5
    col, row = (x // pitch).astype(int) % n, (y // pitch).astype(int) % n
    warp_on_top = (col + row) % 2 == 0
    # the thread on top is round, lit along its middle and dark in the gaps between threads, and
    # dips at the ends of its float where it passes under; each thread has its own dye
    u, v = np.sin(np.pi * (x % pitch) / pitch), np.sin(np.pi * (y % pitch) / pitch)
    warp_dye, weft_dye = rng.normal(0, 0.06, n)[col], rng.normal(0, 0.06, n)[row]
    shade = np.where(warp_on_top, np.sqrt(u) * (0.7 + 0.3 * v) + warp_dye, np.sqrt(v) * (0.7 + 0.3 * u) + weft_dye)
    shade = 0.3 + 0.75 * shade
    mix = np.where(warp_on_top, 0.0, 1.0)              # the warp shows rgb1, the weft rgb2
    return mix, shade + 0.04 * _noise(rng, size, 0.8)


def _cardboard(rng, size, scale):
    y = np.mgrid[0:size, 0:size][0] / size
    # corrugation: the flutes under the liner show as soft stripes across y
    flutes = np.sin(2 * np.pi * (y + 0.004 * _noise(rng, size, 30)) * _cycles(size, 14 * scale))
    blotch = _noise(rng, size, 25 * scale)
    fibres = _noise(rng, size, 4 * scale, 0.5, float(rng.uniform(0, np.pi)))
    # speckle: dark and light bits of recycled pulp
    speck = rng.random((size, size))
    dots = np.where(speck < 0.005, -1.0, np.where(speck > 0.998, 0.7, 0.0))
    # 2-3 px bits: a 3 x 3 tent blur that wraps round the edges
    speckle = sum((1 - 0.5 * abs(i)) * (1 - 0.5 * abs(j)) * np.roll(dots, (i, j), (0, 1))
                  for i in (-1, 0, 1) for j in (-1, 0, 1))
    mix = np.clip(0.35 + 0.3 * flutes + 0.15 * blotch, 0, 1)
    return mix, 1 + 0.025 * fibres + 0.6 * speckle + 0.03 * rng.standard_normal((size, size))


_MAKERS = {"wood": _wood, "paper": _paper, "cloth": _cloth, "cardboard": _cardboard}


def texture_image(pattern: str, seed: int, rgb1, rgb2, scale: float = 1.0, size: int = 256) -> np.ndarray:
    """A ``size`` x ``size`` RGB uint8 image of ``pattern``, the same for the same arguments.
    ``rgb1`` and ``rgb2`` (0-1) are the pattern's two colours (wood: light wood and the dark late
    wood; paper: the paper and its blotches; cloth: warp and weft; cardboard: light and dark
    board); ``scale`` multiplies every feature's size (rings, fibres, threads, flutes)."""
    if pattern not in PATTERNS:
        raise SettingsError(f"texture pattern must be one of {PATTERNS}, got {pattern!r}")
    if not scale > 0 or size < 8:
        raise SettingsError(f"texture scale must be positive and size at least 8, got {scale} and {size}")
    rng = np.random.default_rng(seed)
    mix, shade = _MAKERS[pattern](rng, size, scale)       # where between the two colours, and how bright
    a, b = np.asarray(rgb1, dtype=float), np.asarray(rgb2, dtype=float)
    rgb = (a + mix[..., None] * (b - a)) * shade[..., None]
    return np.clip(rgb * 255 + 0.5, 0, 255).astype(np.uint8)


def png_bytes(rgb: np.ndarray) -> bytes:
    """An RGB image as PNG file bytes (for MuJoCo's ``assets``)."""
    # light compression: the bytes only pass from here to MuJoCo in memory
    ok, buffer = cv2.imencode(".png", np.ascontiguousarray(rgb[..., ::-1]), [cv2.IMWRITE_PNG_COMPRESSION, 1])
    if not ok:
        raise RuntimeError("PNG encoding failed")
    return buffer.tobytes()
