name: jacquard
crop_size: 1024      # the whole 1024x1024 image, resized to output_size
