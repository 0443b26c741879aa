# The patch VAE's training data: patches of scenes of objects the height study never uses, from a
# seed stream of their own (the regressor study refuses a VAE trained on its objects or seeds).
defaults:
  - height_bench
  - _self_

objects: [toy, metal_part, long_block, tennis_ball, standing_bottle, card, clear_cup, lidded_box]
n_scenes: 600
candidates_per_scene: 4
sweep: false             # patches only: no grasp is tried
seed: 2000
