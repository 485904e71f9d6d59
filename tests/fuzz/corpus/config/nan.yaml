preprocess:
  voxel_size: .nan
