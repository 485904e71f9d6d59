// Front end: every parameter of `barymap map`, with its default. config/default.yaml mirrors this
// struct and is parsed in one place (config.cpp).
#pragma once

#include <barymap/backend/solve_options.hpp>

#include <string>
#include <vector>

namespace barymap::frontend {

// The registration method (registration.method): PCL's GICP, point-to-point ICP, point-to-plane
// ICP or NDT.
enum class RegistrationMethod { Gicp, Icp, Plane, Ndt };
const char* toString(RegistrationMethod method);
// Parses "gicp", "icp", "plane" or "ndt"; throws std::invalid_argument otherwise.
RegistrationMethod parseRegistrationMethod(const std::string& text);

struct InputConfig {
  double min_range = 1.0;    // points closer than this (metres) are dropped (the vehicle)
  double max_range = 100.0;  // and farther than this
  int bin_fields = 4;        // floats per point in .bin scans: 4 (KITTI x y z intensity) or
                             // 5 (nuScenes x y z intensity ring)
};

struct PreprocessConfig {
  double voxel_size = 0.2;       // voxel grid for registration, metres
  bool outlier_removal = false;  // statistical outlier removal after the voxel grid
  int outlier_neighbors = 20;
  double outlier_stddev = 2.0;
  int min_points = 20;  // a scan with fewer points after preprocessing is skipped
  bool deskew = true;   // scans with per-point time (a field t, time, timestamp or
                        // offset_time; s, us or ns) are deskewed with the odometry's
                        // velocity to the time of their earliest point
};

struct RegistrationConfig {
  RegistrationMethod method = RegistrationMethod::Gicp;
  double max_correspondence_coarse = 1.5;  // metres, first stage
  double max_correspondence_fine = 0.5;    // metres, second stage
  int max_iterations = 50;                 // per stage
  double transformation_epsilon = 1e-6;
  int max_source_points = 700;           // the source is subsampled to at most this many points
  int refine_source_points = 0;          // a clean step is refined at the fine distance with this
                                         // many points of the scan (0: off)
  int submap_keyframes = 10;             // odometry registers against the last N keyframes
  double max_correspondence_wide = 5.0;  // metres: the widest first stage, when the motion prior
                                         // is uncertain by more than max_correspondence_coarse
  double step_gate = 0.7;                // metres: a result farther than this (or than the prior's
                                         // uncertainty) from the motion guess is not trusted as it is
  double retry_agreement = 0.5;          // fraction of step_gate: a retry and the first result that
                                         // agree this closely are trusted (the motion changed)
  double min_inlier_ratio = 0.2;         // a result matching fewer of the scan's points (within
                                         // max_correspondence_fine) is never trusted as it is...
  double min_inlier_share = 0.55;        // ...nor one matching fewer than this share of the median
                                         // ratio of the last registered scans (the sensor's own
                                         // density and overlap set what a good match is)
  double min_constraint = 0.05;          // a registration whose weakest direction is fixed by a
                                         // smaller share of its matches is degenerate: the motion
                                         // prior decides that direction
  double max_degraded_share = 0.1;       // more degraded registrations than this fraction of the
                                         // scans (degenerate ones included) make the run's status
                                         // "degraded" (exit code 3)
  int lost_window = 20;                  // scans: so do most of this many consecutive scans
                                         // unregistered, ambiguous or jumping in speed, however
                                         // long the run (a lost stretch is not diluted by the rest)
  int covariance_neighbors = 20;         // GICP
  double ndt_resolution = 1.0;           // NDT cell, metres
  double ndt_step_size = 0.1;            // NDT line search step, metres
};

// What the sensor's carrier can do: bounds the motion prior and judges a registration's result.
struct MotionConfig {
  double max_speed = 40.0;              // m/s: a faster step is not accepted from registration
  double max_acceleration = 6.0;        // m/s^2: how far the truth may be from the constant-velocity
                                        // guess after dt seconds (max_acceleration * dt^2 / 2)
  double max_angular_rate_deg = 180.0;  // deg/s: a faster turn is not accepted
  double prior_horizon = 2.0;           // seconds: the velocity is extrapolated over at most this
                                        // long a gap; beyond it the prior widens instead
};

struct KeyframeConfig {
  double min_distance = 0.25;     // metres travelled since the last keyframe
  double min_rotation_deg = 5.0;  // or degrees turned
};

struct LoopClosureConfig {
  bool enabled = true;
  double search_radius = 5.0;          // metres, around the current estimate...
  double radius_per_travel = 0.02;     // ...plus this times the travel since the last accepted
                                       // loop (drift grows with it); candidates beyond
                                       // search_radius get the wide first stage
  double min_travel_gap = 20.0;        // metres travelled between the two keyframes
  int max_candidates = 1;              // per keyframe, nearest first
  int submap_half_window = 3;          // target: the candidate and this many keyframes each side
  double max_fitness = 0.05;           // mean squared correspondence distance (m^2) to accept
  double min_inlier_ratio = 0.3;       // fraction of source points matched, to accept
  double max_offset = 1.2;             // metres: a registered loop longer than this is rejected
  int max_source_points = 1400;        // the query keyframe is subsampled to at most this many
  int min_target_points = 50;          // a candidate submap with fewer points is not tried
  int every_keyframes = 3;             // search from every Nth keyframe only
  bool recheck_after_optimise = true;  // search again with the optimised poses
  int recheck_passes = 2;              // at most this many searches after optimising
  double recheck_margin = 0.5;         // metres: once optimised, candidates within max_offset + this
  // Chunked runs and merges: this many queries are verified together from one estimate (tasks
  // for as many workers or nodes), their accepted loops then solved once; 1: query by query,
  // each accepted loop solved before the next query, as the single pass does.
  int batch_queries = 16;
  bool reject_outliers = true;  // back-end path-consistency check of the loop edges
};

struct VarianceConfig {
  // Edge information from registration: translation variance = fitness * translation_scale /
  // matched points (floored at min_translation_variance), rotation variance = translation
  // variance * rotation_per_translation (rad^2 per m^2).
  double translation_scale = 10.0;
  double min_translation_variance = 1e-4;
  double rotation_per_translation = 0.04;
  double loop_variance_factor = 2.0;  // loops count this much less than odometry
  double degraded_fitness = 0.5;      // m^2: the fitness given to a degraded scan's edge (weak: one match)
};

struct BackendConfig {
  backend::Mode mode = backend::Mode::Linear;                                 // linear | paper
  backend::LinearSolverType linear_solver = backend::LinearSolverType::Auto;  // auto | block | cholmod
  int refine_iterations = 0;   // Gauss-Newton polish after the linear solve
  int frame_prior_rounds = 1;  // linear mode: stage 2 solves, prior re-centred (solve_options.hpp)
};

struct GnssConfig {
  double max_gap = 0.1;  // seconds: a fix farther in time from every keyframe is unmatched
  double lever_x = 0.0, lever_y = 0.0, lever_z = 0.0;  // antenna in the scanner frame, metres
};

// The map files written (map.format, one or more of pcd, ply, las, comma-separated).
struct MapFormats {
  bool pcd = true;   // map.pcd: float32 x y z intensity, the map's frame
  bool ply = false;  // map.ply: binary, the same points (PCL's writer)
  bool las = false;  // map.las: LAS 1.4, mm integers; UTM with its CRS when georeferenced
  bool operator==(const MapFormats& o) const { return pcd == o.pcd && ply == o.ply && las == o.las; }
};
// Parses "pcd", "las,pcd", "pcd, ply, las" (order and spaces free, at least one, no repeats).
MapFormats parseMapFormats(const std::string& text);
std::string toString(const MapFormats& formats);

struct MapConfig {
  double voxel_size = 0.1;      // voxel grid of the merged map, metres
  double tile_size = 200;       // metres: the map is assembled in square tiles of this side, one or
                                // two at a time (scale.workers), so memory follows the tile; 0: the
                                // whole map in one grid
  double tile_memory_mb = 256;  // the most a tile's grid holds; a tile that needs more is
                                // assembled again in quarters (with tile_size > 0)
  int preview_size = 1024;      // preview.png width and height, pixels
  bool report_html = true;      // also report.html: the report for a person, self-contained
  MapFormats format;
};

// Chunked mapping: the sequence cut into chunks of consecutive scans whose odometry runs
// independently, on several threads, before one loop search and solve over the whole.
struct ScaleConfig {
  int chunk_scans = 0;                    // scans per chunk; 0: one pass over the whole sequence
  int chunk_overlap = 10;                 // scans before a chunk that its odometry runs over first
                                          // (velocity and submap), not kept
  int workers = 0;                        // threads: chunks tracked at once, loop registrations,
                                          // GICP's halves, the back end's helper; 0: the available
                                          // cores; 1: all on the tracking thread (the same result;
                                          // scans are still read ahead)
  bool spill_map_clouds = true;           // keyframe map clouds wait in a temporary file, not in memory
  bool spill_registration_clouds = true;  // so do the registration clouds of keyframes behind the
                                          // odometry's submap (read back for loop closure)
};

struct MappingConfig {
  InputConfig input;
  PreprocessConfig preprocess;
  RegistrationConfig registration;
  MotionConfig motion;
  KeyframeConfig keyframes;
  LoopClosureConfig loop_closure;
  VarianceConfig variance;
  BackendConfig backend;
  GnssConfig gnss;
  MapConfig map;
  ScaleConfig scale;
};

// Reads a YAML file over the defaults. Unknown keys and values of the wrong type are errors that
// name the key (std::invalid_argument); a file that cannot be read names the file.
MappingConfig loadMappingConfig(const std::string& path, MappingConfig base = {});
// Applies one "section.key=value" override (the --set option), with the same checks.
void applyOverride(MappingConfig& config, const std::string& assignment);
// Checks ranges; throws std::invalid_argument naming the key.
void validate(const MappingConfig& config);
// What a carrier can do, as overrides of the defaults (which fit any carrier up to 40 m/s):
// "vehicle" (road vehicles: turns of at most 60 deg/s, a keyframe every metre) or "handheld"
// (walking or jogging: at most 3 m/s). presetOverrides() lists them as "key=value".
std::vector<std::string> presetNames();
std::vector<std::string> presetOverrides(const std::string& name);
void applyPreset(MappingConfig& config, const std::string& name);
// The configuration as YAML (written next to the outputs, and the source of config/default.yaml).
std::string toYaml(const MappingConfig& config);
// The back end's options from the backend section.
backend::SolveOptions solveOptions(const BackendConfig& backend);

}  // namespace barymap::frontend
