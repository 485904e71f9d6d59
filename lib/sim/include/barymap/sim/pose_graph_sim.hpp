// Simulation: synthetic pose graphs with known ground truth, for tests and benchmarks.
#pragma once

#include <barymap/backend/pose_graph.hpp>

#include <cstdint>
#include <vector>

namespace barymap::sim {

struct PoseGraphSimOptions {
  int num_poses = 500;
  int laps = 3;                      // the path circles this many times
  double lap_radius = 8.0;           // metres; the path's circumference sets the step length
  double height_wobble = 0.5;        // metres of vertical sine along the path
  double loop_radius = 2.0;          // loop edges join poses closer than this...
  int loop_min_gap = 30;             // ...at least this many poses apart...
  int max_loops_per_pose = 2;        // ...at most this many per pose
  double sigma_translation = 0.0;    // metres, per axis, on every measured edge
  double sigma_rotation = 0.0;       // radians, per axis
  bool random_orientations = false;  // poses turned at random instead of along the path
  std::uint32_t seed = 42;
};

struct SimulatedPoseGraph {
  backend::PoseGraph graph;              // vertices at dead reckoning (odometry composed)
  std::vector<Eigen::Isometry3d> truth;  // T_world_node, by index
  int odometry_edges = 0;
  int loop_edges = 0;
};

// Poses along a multi-lap path, odometry edges between consecutive poses and loop edges between
// nearby poses of different laps (found with a spatial hash, linear in the number of poses), each
// measurement the true relative pose perturbed by Exp of Gaussian noise, with the matching
// diagonal information (1 / sigma^2; 1e6 when a sigma is 0). Ids are 0..n-1. Deterministic for a
// seed.
SimulatedPoseGraph simulatePoseGraph(const PoseGraphSimOptions& options);

}  // namespace barymap::sim

namespace barymap::sim {

// Replaces `fraction` of the loop edges (edges between non-consecutive nodes) by false loops:
// random node pairs at least `min_gap` apart carrying the transform and information of a real loop
// edge, so they look plausible. Returns the graph; `false_edges` gets their edge indices.
backend::PoseGraph injectFalseLoops(const backend::PoseGraph& graph, double fraction, std::uint32_t seed,
                                    std::vector<int>& false_edges, int min_gap = 50);

}  // namespace barymap::sim
