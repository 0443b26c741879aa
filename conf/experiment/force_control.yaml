# @package _global_
# The force-control experiment on the bench: FQ without / with force control and FRR per object.
#   python evaluate.py +experiment=force_control ckpt_path=CKPT
task_name: force_control
pipeline: force_control
workers: null            # processes; null = all cores
progress: true
force_control:
  objects: [tennis_ball, brain_toy, banana_toy, plastic_bottle, tetra_pak, metal_t_part, printed_part, lego_brick]
  trials_per_object: 10  # random placements per object
  grasp_depth: 0.015     # m, the grasp point below the surface the planner sees (at most half-way down)
  opening_beyond_prediction: 0.01   # m added to the predicted opening
  force_tolerance: 0.05  # relative precision of each trial's minimal holding force
  figure_object: tennis_ball   # whose force sequences force_sequences_<object>.png shows
  seed: 0
