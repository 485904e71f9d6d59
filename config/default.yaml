# barymap map: every parameter with its default. Pass a copy with --config FILE, or override
# single keys with --set section.key=value. Unknown keys and values of the wrong type are errors.
# The values here equal the built-in defaults (a test checks it).

input:
  min_range: 1          # metres; closer points are dropped (the vehicle itself)
  max_range: 100        # metres; farther points are dropped
  bin_fields: 4         # floats per point in .bin scans: 4 (KITTI x y z intensity), 5 (nuScenes, + ring)

preprocess:
  voxel_size: 0.2       # metres; voxel grid before registration
  outlier_removal: false  # statistical outlier removal after the voxel grid
  outlier_neighbors: 20   # neighbours of each point for it
  outlier_stddev: 2       # points farther than this many standard deviations are removed
  min_points: 20        # a scan with fewer points after preprocessing is skipped (and counted)
  deskew: true          # scans with per-point time (field t, time, timestamp or offset_time; in s,
                        # us or ns) are deskewed with the odometry's velocity; a scan's time is
                        # that of its earliest point

registration:
  method: gicp          # gicp | icp (point-to-point) | plane (point-to-plane ICP) | ndt
  max_correspondence_coarse: 1.5  # metres, first stage
  max_correspondence_fine: 0.5    # metres, second stage
  max_iterations: 50    # per stage
  transformation_epsilon: 1e-06   # convergence; must be tiny, or GICP stops after a few iterations
  max_source_points: 700          # the source scan is subsampled to at most this many points
  refine_source_points: 0         # a clean step is refined at the fine distance with this many
                                  # points of the scan (0: off)
  submap_keyframes: 10  # odometry registers against the last N keyframes
  max_correspondence_wide: 5      # metres, the widest first stage, used when the motion prior
                                  # is uncertain by more than max_correspondence_coarse
  step_gate: 0.7        # metres; a result farther than this (or than the prior's uncertainty,
                        # see motion) from the constant-velocity guess is not trusted as it is:
                        # other starts are tried (zero motion only where zero motion is plausible)
  retry_agreement: 0.5  # fraction of step_gate: a retry that lands this close to the first result
                        # confirms it (the motion changed); otherwise the scan is degraded
  min_inlier_ratio: 0.2 # a result matching fewer of the scan's points (within
                        # max_correspondence_fine) is never trusted as it is: other starts are tried
  min_inlier_share: 0.55  # ...nor one matching fewer than this share of the median ratio of the
                        # last registered scans (the sensor's density and overlap set what is good)
  min_constraint: 0.05  # a registration whose weakest direction is fixed by a smaller share of
                        # its matches is degenerate (corridor, featureless road): the motion prior
                        # decides that direction and the edge is weak along it
  max_degraded_share: 0.1         # more degraded or degenerate scans than this share: the run's
                                  # status is "degraded" and `barymap map` exits with 3
  lost_window: 20                 # scans; so do most of this many consecutive ones unregistered,
                                  # matched two places alike or jumping in speed, however long the
                                  # run (a lost stretch); 0: off
  covariance_neighbors: 20        # neighbours for GICP covariances / normals
  ndt_resolution: 1     # metres, NDT cells
  ndt_step_size: 0.1    # metres, NDT line search step

motion:                 # what the carrier can do; bounds the motion prior and judges registration
  max_speed: 40         # m/s; a faster step is not taken from registration
  max_acceleration: 6   # m/s^2; after dt seconds the truth may be max_acceleration * dt^2 / 2 from
                        # the constant-velocity guess
  max_angular_rate_deg: 180       # deg/s; a faster turn is not taken from registration
  prior_horizon: 2      # seconds; the velocity is extrapolated over at most this long a gap,
                        # beyond it the prior widens (stopped or gone on) instead

keyframes:
  min_distance: 0.25    # metres travelled since the last keyframe...
  min_rotation_deg: 5   # ...or degrees turned, makes a keyframe

loop_closure:
  enabled: true
  search_radius: 5      # metres around the current estimate...
  radius_per_travel: 0.02         # ...plus this times the travel since the last accepted loop
                                  # (drift grows with travel); candidates beyond search_radius are
                                  # registered with a first stage at max_correspondence_wide
  min_travel_gap: 20    # metres travelled between the two keyframes (at least twice the radius)
  max_candidates: 1     # per keyframe, nearest first
  submap_half_window: 3 # target: the candidate and this many keyframes each side
  max_fitness: 0.05     # m^2: mean squared distance of matched points, to accept
  min_inlier_ratio: 0.3 # fraction of the query's points with a match within
                        # registration.max_correspondence_fine, to accept
  max_offset: 1.2       # metres: a registered loop longer than this (or than 0.6 of the mean
                        # keyframe spacing) is rejected (scans that far apart can register well
                        # and still not be the same place)
  max_source_points: 1400         # the query keyframe is subsampled to at most this many points
  min_target_points: 50 # a candidate submap with fewer points is not tried
  every_keyframes: 3    # search from every Nth keyframe
  reject_outliers: true # drop loop edges that disagree with other paths (back-end outlier rejection)
  recheck_after_optimise: true    # search again with the optimised poses
  recheck_passes: 2     # at most this many such searches, each followed by a solve
  batch_queries: 16     # chunked runs and merges: queries verified together (tasks), then one solve;
                        # 1: query by query, each accepted loop solved before the next, as in one pass
  recheck_margin: 0.5   # metres: once optimised, candidates within max_offset + this are tried

variance:
  translation_scale: 10           # translation variance = fitness * this / matched points (m^2)...
  min_translation_variance: 0.0001  # ...but at least this
  rotation_per_translation: 0.04  # rotation variance = translation variance * this (rad^2/m^2)
  loop_variance_factor: 2         # loop edges count this much less than odometry
  degraded_fitness: 0.5           # m^2: the fitness given to a degraded scan's edge (a weak edge)

backend:
  mode: linear          # linear (accurate default) | paper (the published one-shot solve)
  linear_solver: auto   # auto | block | cholmod: the sparse Cholesky (auto: block, CHOLMOD in paper mode)
  refine_iterations: 0  # Gauss-Newton iterations on SE(3) after the linear solve
  frame_prior_rounds: 1 # linear mode: stage 2 solves, its frame prior re-centred each time

gnss:                   # used with barymap map --gnss FILE (time,lat,lon,alt,sigma_h,sigma_v)
  max_gap: 0.1          # seconds: a fix farther in time from every keyframe is counted unmatched
  lever_x: 0            # antenna position in the scanner frame, metres
  lever_y: 0
  lever_z: 0

map:
  voxel_size: 0.1       # metres; voxel grid of the merged map
  tile_size: 200        # metres; the map is assembled in square tiles of this side, so memory
                        # follows the tile, not the map (the same points); 0: in one piece
  tile_memory_mb: 256   # the most a tile's grid holds (one per worker); a tile that needs more,
                        # a place revisited many times, is assembled again in quarters
  preview_size: 1024    # pixels; preview.png is square
  report_html: true     # also report.html: status, trajectory, per-scan plots, loops, timings
  format: pcd           # map files: pcd, ply, las, or several comma-separated ("pcd,las"); map.las
                        # is LAS 1.4 at 1 mm, in UTM with its CRS when the run is georeferenced

scale:                  # chunked mapping: odometry of chunks of scans on several threads
  chunk_scans: 0        # scans per chunk; 0: one pass over the whole sequence
  chunk_overlap: 10     # scans before each chunk its odometry runs over first (not kept)
  workers: 0            # threads: chunks tracked at once, loop registrations, GICP's halves, the
                        # back end's helper; 0: the available cores; 1: all on the tracking
                        # thread (the same result; scans are still read ahead)
  spill_map_clouds: true  # keyframe map clouds wait in a temporary file ($TMPDIR, else /tmp; removed
                        # at exit) until the map is assembled, instead of in memory
  spill_registration_clouds: true  # so do the registration clouds of the keyframes behind the
                        # odometry's submap; the loop search reads them back
