# @package _global_
# Like the Jacquard dataset's renders: 1024x1024, straight down from 1.5 m, 26 degree field of
# view (objects of 10-15 cm span 150-250 pixels), an ideal depth camera.
camera:
  height: 1.5
  fovy: 26.0
  image_size: [1024, 1024]
  tilt: 0.0
  azimuth: 0.0
  roll: 0.0
  target: [0.0, 0.0]
  depth_output: z
  depth: noise           # noise: the rendered depth with depth_noise's errors; stereo: measured by the simulated
                         # structured-light stereo camera (stereo: in build_sim_grasp_dataset.yaml)
depth_noise:
  sigma: 0.0005
  sigma_quadratic: 0.0
  baseline: 0.0
  disparity_step: 0.0
  edge_dropout: 0.0
  edge_jump: 0.01
  dark_dropout: 0.0
  transparent_dropout: 0.0
  inpaint: false
