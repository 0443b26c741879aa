"""How far the depth heuristic is from the best height, per object, and its calibration.

The heuristic is z_i = (highest point in the grasp's strip) - ``grasp_depth``, never below the
safety floor. A label t = z_c - z_i says how much lower (t < 0) or higher the grasp should have
been. On the ordinary objects the median label is the heuristic's bias for this gripper: the grasp
depth that removes it is ``grasp_depth - median(t)``, taken over the candidates whose z_i was not
held up by the floor (for those the depth is not what set z_i), and whose run of equally good
held heights ends inside the sweep. A run that reaches the highest or the lowest height swept
(the side of a standing can: every height along it grips as well) may go on past it, so its
mean, the label, is set by where the sweep stops rather than by the object: those labels are
censored, counted, and left out of the median. It also says how often z_i is itself one of the
held heights the label averages (within 10% of the best epsilon).

``corrections`` is the per-object view of a dataset: how often the heuristic's own height held
(the sweep's offset 0 is z_i itself), and the spread of the label, which tells whether one
constant could fix an object, and whether one constant could fix them all.
"""

from __future__ import annotations

import numpy as np

from ..errors import SettingsError
from ..sim.episodes import OUTCOMES, Outcome
from .dataset import HeightDataset, HeightDatasetSettings, best_run

HELD = OUTCOMES.index(Outcome.HELD)


def on_the_floor(data: HeightDataset) -> np.ndarray:
    """Candidates whose z_i is the heuristic's floor (the fingertips at the file's clearance)."""
    clearance = data.settings.get("clearance", HeightDatasetSettings.clearance)
    floor = HeightDatasetSettings(clearance=clearance).lowest()
    return np.asarray(data.z_initial) <= floor + 1e-6


def heuristic_calibration(data: HeightDataset, objects) -> dict:
    """The median label of ``objects``' candidates above the floor whose best run ends inside the
    sweep, and the grasp depth that would make it 0."""
    above = np.isin(data.object, list(objects)) & np.isfinite(data.target) & ~on_the_floor(data)
    if not above.any():
        raise SettingsError(f"no labelled candidate of {sorted(objects)} above the floor to calibrate the heuristic on")
    offsets = np.asarray(data.settings.get("offsets", []), dtype=np.float64)
    if offsets.size == 0:
        raise SettingsError("the height dataset records no swept heights (settings: offsets) to calibrate the heuristic on")
    found = {k: best_run(offsets, data.outcome[k], data.epsilon[k]) for k in np.nonzero(above)[0]}
    # with the argmax label a candidate can be labelled though no height held: no run to judge it by
    candidates = np.array([k for k, run in found.items() if run is not None], dtype=int)
    if not len(candidates):
        raise SettingsError(f"no candidate of {sorted(objects)} above the floor held at any height")
    runs = [offsets[found[k][1]] for k in candidates]
    censored = np.array([r.max() >= offsets.max() - 1e-9 or r.min() <= offsets.min() + 1e-9 for r in runs])
    if censored.all():
        raise SettingsError(f"every labelled candidate of {sorted(objects)} above the floor has a run of best heights "
                            f"that reaches the end of the sweep ({offsets.min():+g} … {offsets.max():+g} m): "
                            "sweep a wider range of heights to calibrate the heuristic")
    median = float(np.median(data.target[candidates[~censored]]))
    depth = float(data.settings.get("grasp_depth", np.nan))
    # how far z_i is from the heights the label averages (0 when z_i is one of them): where a pad
    # flat on a face gives about the same epsilon over several heights, z_i can be as good as the
    # best while the label, the run's weighted mean, lies a step or half a step away
    distance = [float(np.abs(r).min()) for r in runs]
    return {"objects": sorted(objects), "grasps": len(candidates), "censored": int(censored.sum()),
            "median_correction_m": median, "median_correction_with_censored_m": float(np.median(data.target[candidates])),
            "grasp_depth_m": depth, "calibrated_grasp_depth_m": depth - median,
            "z_initial_among_best_share": float(np.mean(np.asarray(distance) < 1e-9)),
            "median_distance_to_best_m": float(np.median(distance))}


def corrections(data: HeightDataset) -> dict:
    """Per object: candidates, how often z_i held, the label's median and quartiles (m), the
    candidates no height held, and the spread of the per-object medians."""
    offsets = np.asarray(data.settings.get("offsets", []), dtype=float)
    at_zi = int(np.argmin(np.abs(offsets))) if offsets.size and np.min(np.abs(offsets)) < 1e-9 else None
    out = {}
    for name in dict.fromkeys(data.object.tolist()):
        m = data.object == name
        t = data.target[m]
        t = t[np.isfinite(t)]
        row = {"grasps": int(m.sum()), "no_held_height": int(m.sum() - len(t)),
               "heuristic_held_rate": float((data.outcome[m, at_zi] == HELD).mean()) if at_zi is not None else None,
               "floor_rate": float(on_the_floor(data)[m].mean())}
        if len(t):
            q25, q50, q75 = np.percentile(t, [25, 50, 75])
            row.update(median_m=float(q50), q25_m=float(q25), q75_m=float(q75))
        out[name] = row
    medians = [o["median_m"] for o in out.values() if "median_m" in o]
    spread = float(max(medians) - min(medians)) if medians else None
    return {"objects": out, "spread_of_medians_m": spread, "label": data.settings.get("label", "argmax")}


def markdown(result: dict, difficult=()) -> str:
    rule = {"held": "the label of the heights that held", "argmax": "the largest epsilon's height"}.get(
        result.get("label"), "the file's label")
    lines = [f"Best-height correction z_c - z_i per object (cm; {rule}) and how often the heuristic's own height held",
             "",
             "| object | kind | grasps | z_i held (%) | z_i on the floor (%) | no height held | median | 25-75% |",
             "|---|---|---|---|---|---|---|---|"]
    for name, o in result["objects"].items():
        held = "–" if o["heuristic_held_rate"] is None else f"{100 * o['heuristic_held_rate']:.0f}"
        label = (f"{100 * o['median_m']:+.2f} | {100 * o['q25_m']:+.2f} … {100 * o['q75_m']:+.2f}"
                 if "median_m" in o else "– | –")
        lines.append(f"| {name} | {'difficult' if name in difficult else 'ordinary'} | {o['grasps']} | {held} | "
                     f"{100 * o['floor_rate']:.0f} | {o['no_held_height']} | {label} |")
    if result["spread_of_medians_m"] is not None:
        lines += ["", f"Spread of the per-object medians: {100 * result['spread_of_medians_m']:.2f} cm"]
    return "\n".join(lines) + "\n"
