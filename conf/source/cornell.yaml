name: cornell
crop_size: null      # source pixels cropped around the grasps; null = output_size (no rescale)
