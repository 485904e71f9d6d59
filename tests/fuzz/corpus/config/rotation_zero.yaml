variance:
  rotation_per_translation: 0
