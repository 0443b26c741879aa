# The grasp-stability dataset simulated on the MuJoCo bench (built once into paths.cache_dir
# unless path names a file; see data_tools/build_stability_dataset.py).
kind: bench
path: null
objects: [pear, nectarine, orange, plastic_bottle, egg, pop_top_can]
grasps_per_object: 300
force_spread: 2.5        # closing forces log-uniform within this factor of each grasp's minimal holding force
force_tolerance: 0.05    # relative precision of that minimal holding force
pressure_noise: 300.0    # Pa, taxel read-out noise
pad_grid: [8, 8]
seed: 0
