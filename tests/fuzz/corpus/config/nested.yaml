map:
  voxel_size:
    deeper: 1
