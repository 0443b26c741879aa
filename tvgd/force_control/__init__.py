"""Force-controlled grasping from a predicted fingertip force (after the TVGD paper's Table 3 and
Figure 8), on the bench.

- ``experiment``: one trial (plan from RGB-D, grasp without and with force control at the
  prediction), the per-object summary (FQ, FRR, drops), its table and the whole experiment;
- ``figures``: the force sequences of one object's trials.

The two formulas, FQ and FRR, are ``tvgd.evaluation.force_quality`` / ``force_reduce_rate``.
"""

from .experiment import ForceExperimentSettings, run_force_experiment, run_trial, summarise, table

__all__ = ["ForceExperimentSettings", "run_force_experiment", "run_trial", "summarise", "table"]
