# @package _global_
# The bench's own camera: straight down from 0.75 m, 336x336, an ideal depth camera.
camera:
  height: 0.75           # m above the table top
  fovy: 30.0             # vertical field of view, degrees
  image_size: [336, 336] # rows, cols
  tilt: 0.0              # degrees from looking straight down (the far side of the table at the image's top)
  azimuth: 0.0           # degrees, the direction the camera looks across the table, from +y
  roll: 0.0              # degrees about the optical axis
  target: [0.0, 0.0]     # x, y (m) on the table where the optical axis meets it
  depth_output: z        # z: distance along the optical axis; range: distance from the camera centre
  depth: noise           # noise: the rendered depth with depth_noise's errors; stereo: measured by the simulated
                         # structured-light stereo camera (stereo: in build_sim_grasp_dataset.yaml)
depth_noise:
  sigma: 0.0008          # m, constant std of the depth noise
  sigma_quadratic: 0.0   # 1/m, std grows by this times z^2
  baseline: 0.0          # m, projector-camera baseline (0 = no projector shadows)
  disparity_step: 0.0    # pixels of disparity quantisation (0 = none)
  edge_dropout: 0.0      # chance a pixel at a depth edge is lost
  edge_jump: 0.01        # m, what counts as a depth edge
  dark_dropout: 0.0      # chance a pixel of a dark surface is lost
  transparent_dropout: 0.0  # share of a clear object's pixels lost
  inpaint: false         # fill the lost pixels (else they are 0)
