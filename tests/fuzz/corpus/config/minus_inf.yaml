gnss:
  max_gap: -.inf
