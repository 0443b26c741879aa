"""The fingertip force sensor of the TVGD gripper: a force-sensing resistor read out as a voltage.

Every public quantity in the project is a force in newtons; volts exist in label files and
sensor read-outs, and network targets inside training. ``FSRModel`` is the one place that
converts between them.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from ..errors import SettingsError


@dataclass(frozen=True)
class FSRModel:
    """Force-sensing resistor read-out U = k * F + b, and the network target (U - offset) / scale.

    Defaults are the TVGD paper's calibration (k = -0.126 V/N, b = 5.084 V); pass your own
    sensor's constants through the config.
    """

    k: float = -0.126
    b: float = 5.084
    target_offset: float = 2.5
    target_scale: float = 2.5
    max_force: float = 50.0          # N, the largest force the sensor reads

    def __post_init__(self):
        # k = 0 (or a zero scale) would turn every voltage into an infinite force
        import math
        for name in ("k", "b", "target_offset", "target_scale", "max_force"):
            value = getattr(self, name)
            try:
                finite = math.isfinite(float(value))
            except (TypeError, ValueError):
                finite = False
            if not finite or isinstance(value, bool):
                raise SettingsError(f"fsr.{name} must be a finite number, got {value!r}")
        for name in ("k", "target_scale"):
            if getattr(self, name) == 0:
                raise SettingsError(f"fsr.{name} must be non-zero (it divides every conversion), got 0")
        if self.max_force <= 0:
            raise SettingsError(f"fsr.max_force must be a positive force in N, got {self.max_force!r}")

    def voltage_range(self, slack: float = 0.05) -> tuple[float, float]:
        """Read-outs (V) of 0 N to ``max_force``, widened by ``slack`` volts of read-out noise."""
        u = sorted(float(v) for v in self.newtons_to_volts([0.0, self.max_force]))
        return u[0] - slack, u[1] + slack

    def volts_to_newtons(self, u):
        return (np.asarray(u, dtype=np.float64) - self.b) / self.k

    def newtons_to_volts(self, f):
        return self.k * np.asarray(f, dtype=np.float64) + self.b

    def volts_to_target(self, u):
        return (np.asarray(u, dtype=np.float64) - self.target_offset) / self.target_scale

    def target_to_volts(self, t):
        return np.asarray(t, dtype=np.float64) * self.target_scale + self.target_offset

    def target_to_newtons(self, t):
        return self.volts_to_newtons(self.target_to_volts(t))
