# @package _global_
# Contact-rich online grasp learning: instance-based pose correction from e-skin maps.
#   python train.py +experiment=contact_learner                   (both variants, both rules, the baselines)
#   python train.py +experiment=contact_learner variant=vision runs=5 attempts=200 policy=paper
defaults:
  - override /data: null
  - override /model: null
  - override /trainer: null
  - override /callbacks: null
  - override /logger: null

task_name: contact_learning
pipeline: contact_learning
variant: both            # the learner's features: contact (touch first) | vision (depth moments) | both
policy: recover          # the learner's rule: recover (after a failure, what worked for similar touches and was
                         # not yet tried on this pose) | paper (a random correction after every failure, exactly)
paper_rule_beside: true  # also run each variant with the paper's rule on the same poses (methods <variant>_paper)
baselines: [random, uncorrected, td3]   # run on the same task and figure ([] for none); uncorrected: the plain grasp
runs: 3                  # independent runs per method (in parallel processes)
attempts: 300            # attempts per run; rates are reported over 1-100 (early) and 101 on (stationary)
window: 10               # the success rate is taken over this many recent attempts
k: 4                     # nearest stored observations a decision looks at
resume_from: null        # an earlier run directory: each learner run continues its saved memory
workers: null            # processes; null = all cores
progress: true           # progress bars

td3:
  long_attempts: 1000    # one more TD3 run with this budget, to see where it overtakes (0: none)
  learning_starts: 20    # random actions before TD3 starts learning
  noise: 0.3             # exploration noise (std, in units of the normalised action)

task:
  block_size: [0.07, 0.02, 0.02]    # half-extents (m): 14 cm long, the gripper opens 12 cm
  workspace: 0.05                   # the block lands within +- this of the table centre (m)
  pad_grid: [9, 16]                 # e-skin taxels per finger
  touch_force: 2.0                  # N
  grasp_force: 15.0                 # N
  correction_limits: [0.05, 0.05, 0.0125, 1.5707963]   # |dx|, |dy|, |dz| (m), |dyaw| (rad)
  lifted_aperture: 0.05             # lifted: aperture after the lift above this fraction of full opening
  skin_noise: 300.0                 # Pa
  depth_noise: 0.0008               # m
