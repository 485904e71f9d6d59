map:
  preview_size: 30000
