# @package _global_
# The force-control experiment on the bench: each trial's grasp without force control (fixed95, limit) and
# with the fingertip force loop to the predicted force, the training median (a constant) and the oracle, each
# scaled by alpha; each policy's alpha calibrated on its own split, then FRR against the constant, the paired
# drops and the trade-off on the test split, every grasp a row of trials.csv.
#   python evaluate.py +experiment=force_control ckpt_path=CKPT
#   python evaluate.py +experiment=force_control ckpt_path=CKPT_TRAINED_WITHOUT_THE_TEST_FAMILIES test.novel_materials=true
task_name: force_control
pipeline: force_control
workers: null            # processes; null = all cores
progress: true           # progress bars
force_control:
  objects: [tennis_ball, brain_toy, banana_toy, plastic_bottle, tetra_pak, metal_t_part, printed_part, lego_brick] # the test objects (the TVGD paper's eight, tvgd.sim.families), new instances from the force test's seed stream
  trials_per_object: 38  # test trials per object (8 objects: 304, where 5% drops is 15 trials)
  calibration_trials_per_object: 19   # calibration trials per object (8 objects: 152), which choose each policy's alpha
  grasp_depth: 0.015     # m, the grasp point below the surface the planner sees (at most half-way down)
  opening_beyond_prediction: 0.01   # m added to the predicted opening
  force_tolerance: 0.05  # relative precision of each trial's minimal holding set-point (searched with the force loop)
  alphas: [0.5, 0.7, 1.0, 1.4, 2.0, 2.8, 4.0]   # the force-loop set-points (predicted, median, oracle) are run
                         # scaled by each; calibration picks, per policy, the smallest with at most 5% drops
  figure_object: tennis_ball   # whose force sequences force_sequences_<object>.png shows
  seed: 0                # the test split's seed in the force test's own stream (never a training scene)
  calibration_seed: 1    # the calibration split's: the same objects, new poses and instances
test:
  novel_materials: false # true: the test objects' families were left out of the checkpoint's training (a second
                         # table, reported without targets); the experiment refuses a checkpoint that saw them
