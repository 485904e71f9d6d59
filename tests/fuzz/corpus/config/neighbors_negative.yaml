preprocess:
  outlier_neighbors: -5
