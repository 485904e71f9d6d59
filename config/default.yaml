# barymap map: every parameter with its default. Pass a copy with --config FILE, or override
# single keys with --set section.key=value. Unknown keys and values of the wrong type are errors.
# The values here equal the built-in defaults (a test checks it).

input:
  min_range: 1          # metres; closer points are dropped (the vehicle itself)
  max_range: 100        # metres; farther points are dropped

preprocess:
  voxel_size: 0.2       # metres; voxel grid before registration (0.15 and 0.3 were worse on real data)
  outlier_removal: false  # statistical outlier removal after the voxel grid
  outlier_neighbors: 20
  outlier_stddev: 2

registration:
  method: gicp          # gicp | icp (point-to-point) | plane (point-to-plane ICP) | ndt
  max_correspondence_coarse: 1.5  # metres, first stage
  max_correspondence_fine: 0.5    # metres, second stage (one stage alone was measured worse)
  max_iterations: 50    # per stage; capping at 10-15 was measured to lose accuracy
  transformation_epsilon: 1e-06   # must be tiny: 5e-4 stopped GICP after ~6 iterations
  max_source_points: 700          # the source scan is subsampled to at most this many points
  submap_keyframes: 10  # odometry registers against the last N keyframes (8 and 12 were worse)
  step_gate: 0.7        # metres; a result farther than this from the constant-velocity guess
                        # is retried from the previous pose
  covariance_neighbors: 20        # neighbours for GICP covariances / normals
  ndt_resolution: 1     # metres, NDT cells

keyframes:
  min_distance: 0.25    # metres travelled since the last keyframe...
  min_rotation_deg: 5   # ...or degrees turned, makes a keyframe

loop_closure:
  enabled: true
  search_radius: 5      # metres around the current estimate (drift must stay inside it)
  min_travel_gap: 20    # metres travelled between the two keyframes
  max_candidates: 1     # per keyframe, nearest first
  submap_half_window: 3 # target: the candidate and this many keyframes each side
  max_fitness: 0.05     # m^2: mean squared distance of matched points, to accept
  max_offset: 1.2       # metres: a registered loop longer than this is rejected (scans that far
                        # apart were found registered correctly but are not the same place)
  every_keyframes: 3    # search from every Nth keyframe
  reject_outliers: true # drop loop edges that disagree with other paths (back-end outlier rejection)
  recheck_after_optimise: true    # search again with the optimised poses

variance:
  translation_scale: 1            # translation variance = fitness * this (m^2)...
  min_translation_variance: 0.0001  # ...but at least this
  rotation_per_translation: 0.04  # rotation variance = translation variance * this (rad^2/m^2)
  loop_variance_factor: 2         # loop edges count this much less than odometry

backend:
  mode: linear          # linear (accurate default) | paper (the published one-shot solve)
  refine_iterations: 0  # Gauss-Newton iterations on SE(3) after the linear solve
  frame_prior_rounds: 1 # linear mode: stage 2 solves, its frame prior re-centred each time

gnss:                   # used with barymap map --gnss FILE (time,lat,lon,alt,sigma_h,sigma_v)
  max_gap: 0.1          # seconds: a fix farther in time from every keyframe is counted unmatched
  lever_x: 0            # antenna position in the scanner frame, metres
  lever_y: 0
  lever_z: 0

map:
  voxel_size: 0.1       # metres; voxel grid of the merged map.pcd
  preview_size: 1024    # pixels; preview.png is square
