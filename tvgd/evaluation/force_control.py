"""The TVGD paper's force-control figures: Force Quality and Force Reduce Rate.

FQ = F_mean / F_predict: the mean force the fingertip sensors measured while the object was
held, over the force the model predicted. FRR = 1 - FQ_with / FQ_without: how much of the force
of an uncontrolled grasp (closing to the gripper's limit) force control at the prediction saves.
"""

from __future__ import annotations

import numpy as np
from ..errors import SettingsError


def force_quality(force_samples, predicted_force: float) -> float:
    """Mean of the recorded force (N; any shape: samples x fingers is averaged over everything)
    over the predicted force (N)."""
    samples = np.asarray(force_samples, dtype=np.float64)
    if samples.size == 0 or not np.isfinite(samples).all():
        raise SettingsError(f"force_samples must be a non-empty array of finite forces, got shape {samples.shape}")
    if not np.isfinite(predicted_force) or predicted_force <= 0:
        raise SettingsError(f"predicted_force must be a positive number of newtons, got {predicted_force!r}")
    return float(samples.mean() / predicted_force)


def force_reduce_rate(fq_with: float, fq_without: float) -> float:
    """1 - FQ_with / FQ_without."""
    if not (np.isfinite(fq_with) and np.isfinite(fq_without)) or fq_without <= 0:
        raise SettingsError(f"FQ values must be finite and FQ without control positive, got {fq_with!r}, "
                            f"{fq_without!r}")
    return float(1.0 - fq_with / fq_without)
