root: ???        # Cornell folder; searched recursively for pcdXXXX.txt
overwrite: false
height: 480
width: 640
workers: null    # null = all cores

hydra:
  run:
    dir: outputs/cornell_pcd_to_depth/${now:%Y-%m-%d_%H-%M-%S}
  job:
    chdir: false
