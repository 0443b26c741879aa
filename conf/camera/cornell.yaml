# @package _global_
# Like the Cornell grasp dataset's Kinect: 640x480, focal length 580 px, 0.71 m above the table
# and leaning 50 degrees (fitted to the table plane of Cornell's depth images), depth as ranges;
# a structured-light depth camera (noise ~ z^2, 1/8-pixel disparity steps, projector shadows,
# lost pixels at edges and on dark or clear surfaces), inpainted as Cornell's depth images are.
camera:
  height: 0.71
  fovy: 45.0
  image_size: [480, 640]
  tilt: 50.0
  azimuth: 0.0
  roll: 0.0
  target: [0.0, 0.0]
  depth_output: range
  depth: noise           # noise: the rendered depth with depth_noise's errors; stereo: measured by the simulated
                         # structured-light stereo camera (stereo: in build_sim_grasp_dataset.yaml)
depth_noise:
  sigma: 0.0005
  sigma_quadratic: 0.0014
  baseline: 0.075
  disparity_step: 0.125
  edge_dropout: 0.5
  edge_jump: 0.01
  dark_dropout: 0.5
  transparent_dropout: 0.6
  inpaint: true
