"""Force-controlled grasping from a predicted fingertip force (after the TVGD paper's Table 3 and
Figure 8), on the bench.

- ``experiment``: one trial (plan from RGB-D, grasp with each policy: fixed95, limit, and the force
  loop to the prediction, the median constant and the oracle, scaled by alpha), the calibration and
  test splits, and the whole experiment;
- ``trials``: the trials file (one row per grasp) and every figure computed from it: calibration,
  FRR against the constant with cluster-bootstrap intervals, paired drops, the trade-off;
- ``figures``: the force sequences of one object's trials and the trade-off figure.
"""

from .experiment import ForceExperimentSettings, run_force_experiment, run_trial
from .trials import analyse, calibrate, read_trials_csv, tables, write_trials_csv

__all__ = ["ForceExperimentSettings", "run_force_experiment", "run_trial", "analyse", "calibrate",
           "read_trials_csv", "tables", "write_trials_csv"]
