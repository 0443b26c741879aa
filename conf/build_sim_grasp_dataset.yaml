# python data_tools/build_sim_grasp_dataset.py n_scenes=N out=DIR [camera=cornell|jacquard] [appearance.enabled=true]
# Simulates grasps on the MuJoCo bench and writes a tactile-augmented Cornell-format dataset.
defaults:
  - camera: bench        # the camera and its depth noise: bench, cornell or jacquard (conf/camera/)
  - _self_

out: ???                 # output folder (Cornell layout: 01/pcd0100r.png ..., tactile/, meta/)
n_scenes: 32             # scenes to simulate
seed: 0                  # the simulation's seed: the same seed, the same dataset
views_per_set: 2         # scenes per object set (same objects, new arrangement) for object-wise splits
objects_per_scene: [1, 4] # [min, max] objects on the table per scene
candidates_per_object: 6 # executed grasps per object and scene (every one that holds is a positive)
test_force: 20.0         # N, force limit of each candidate's first try
label:
  rule: force            # force: every candidate executed and its minimal holding force searched (force labels);
                         # antipodal: the ray-cast antipodal rule (tvgd.sim.antipodal), a share executed on the
                         # bench instead (grasp-only labels, no forces: ~10x cheaper; for grasp networks)
  verify_share: 0.1      # with rule=antipodal: share of the candidates executed on the bench; their physics outcome is their label
  safety_factor: 1.5     # label = voltages measured at (minimal holding force) x this (people grip at 1.2-2x the slip force)
  jaw: null              # m, the rectangles' size across the opening; null = the pads' width (Cornell's labels: ~0.055)
  positives: held        # held: every grasp that held is a positive; narrow_side: as Cornell's labellers draw them,
                         # one way per object: only the holds across its narrow side (within 30 deg)
force_tolerance: 0.02    # relative precision of the minimal holding force (also in meta/)
grasp_depth: 0.015       # m, grasp point at most this far below an object's top
opening_beyond_object: [0.02, 0.06]  # m, how much wider than the object the gripper opens (Cornell's labels: ~2x the width)
voltage_noise: 0.01      # V, std of the FSR read-out noise
appearance:              # randomised looks (visual only: grasp outcomes do not change)
  enabled: false         # false: flat colours, one light, the plain table
  textured_objects: 0.5  # share of objects with a procedural texture
  extra_lights: [0, 2]   # lights besides the key light
  distractors: [0, 3]    # flat visual-only things on the table (paper, tape)
  tilt_jitter: 3.0       # camera pose jitter: +- degrees of tilt
  azimuth_jitter: 8.0    # +- degrees of azimuth
  roll_jitter: 5.0       # +- degrees of roll
  height_jitter: 0.05    # +- share of the camera height
  target_jitter: 0.02    # +- m of the aimed-at point
  exposure: [0.75, 1.25] # gain range (and 0.9-1.1 white balance per channel)
  rgb_noise: 0.015       # std of pixel noise, share of full scale
  procedural_textures: 0.0 # share of tables, floors and walls of procedural wood, paper, cloth or cardboard (tvgd.sim.textures)
  border_distractors: [0, 0] # [min, max] raised visual-only clutter (2-8 cm boxes and cylinders) near the view's edge
  border_ring: [0.2, 0.35]   # m from the table centre where that clutter stands (the edge of a 300 px Cornell crop)
pad_grid: [8, 8]         # taxels per pad (rows along the finger, cols across)
fsr:                     # fingertip FSR model U = k F + b (TVGD paper's calibration)
  k: -0.126              # V per N
  b: 5.084               # V at 0 N
exclude_families: []     # material families never drawn (tvgd.sim.families); the force-control test objects' are
                         # [abs_plastic, bubble_rubber, carton, felt, metal, printed_plastic, rubber, thin_plastic]
stream: train            # seed stream: train, or force_test (the force-control test's objects; never train on it)
mesh_library: null       # a mesh library from data_tools/convert_mesh_assets.py
mesh_objects: 0.0        # share of objects drawn from mesh_library (with a material family's look and physics)
long_objects: 0.0        # share of objects made long and low (10-19 cm long, 1.4-4 cm tall), as most of Cornell's are
procedural_objects: 0.0  # share of the other objects made procedurally (extrusions, tori, bent, hollow, composed shapes)
stereo:                  # the structured-light stereo camera of camera.depth=stereo (tvgd.sim.stereo; Kinect v1-like)
  baseline: 0.075        # m, projector-camera baseline along the image rows
  depth_range: [0.5, 4.0] # m, nearest and farthest depth the matcher searches
  disparity_step: 0.125  # px, steps the disparity is reported in (depth steps grow with z^2)
  dot_density: 0.2       # share of the projector's pixels carrying a dot of its pattern
  block_size: 9          # px, the block matcher's window (odd)
  ambient: 0.15          # ambient infrared light, share of the pattern's brightness at 1 m
  ir_noise: 0.03         # std of the infrared image's noise, share of full scale
  uniqueness: 10         # %, how much a match must beat the second best (else a hole)
  speckle_window: 150    # px, islands smaller than this become holes
  smoothing: 6.0         # px, the device's edge-preserving post-filter of the disparity (0 = none)
  pattern_seed: 0        # the projector's dot pattern
  inpaint: true          # fill the holes, as Cornell's preprocessing did (else 0)
workers: null            # processes; null = all cores
executor: null           # a Dask scheduler (tcp://host:8786) or local:N to run the work on a cluster; null = local processes
shard: null              # "i/n": simulate only the i-th of n contiguous parts of the scenes
preview: 4               # images drawn to preview.png in the run directory (0 = none)
progress: true           # progress bars

hydra:
  run:
    dir: outputs/build_sim_grasp_dataset/${now:%Y-%m-%d_%H-%M-%S}
  job:
    chdir: false
