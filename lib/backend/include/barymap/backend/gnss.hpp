// Back end: GNSS fusion (paper, sections 3.2, 3.3 and 5.2) in a local ENU frame.
//
// The ENU frame is treated as one more node whose point and virtual axes are known: p_G = 0,
// M_G = I (rho = 1, the axes are metres). A fix g_i of node i (its antenna, at the lever arm l in
// the node's frame) is then the barycentric equation of the antenna point in the world node's
// tetrahedron, p_i + M_i l = p_G + M_G g_i, an affine combination like equations (1)-(8). Stacked
// with the edge equations (A p_acc = 0) it forms E p_acc = F, and no node is anchored: the fixes
// fix position, orientation and scale (Process 3, whose rho is 1 because M_G is metric).
// Horizontal and vertical fixes weigh 1 / sigma_h^2 and 1 / sigma_v^2, so the x, y system and the
// z system are factored separately. A lat/lon-only fix has no z row.
//
// The paper's alternative, similar triangles between fixes, constrains only the shape of the fix
// constellation and leaves orientation and scale to rho; the absolute barycentric form above is
// linear too, better conditioned (every fix is a direct row) and was measured better
// (docs/design.md, GNSS), so it is the one implemented.
//
// Solve: (1) the linear mode in the graph's own frame (anchored at node 0) for its shape and
// relative frames; (2) a rigid alignment of the antenna positions onto the fixes (yaw only when no
// fix has an altitude); (3) rounds of the joint system over (p_i, M_i) in ENU with the fixes and a
// prior tying each frame to the last projected rotation: the prior gives every axis a scale (with
// no anchored node the rotation rows are homogeneous and axes that no translation excites would
// shrink to nothing). Each round re-centres it on the last projection, a fixed-point iteration of
// linear solves with one factorisation (only the right-hand side changes): a strong prior,
// re-centred many times, moves the frames and positions towards the optimum without letting a
// drifted start hold them (docs/benchmarks.md, GNSS). (4) The joint solve's free frames take
// roll and pitch from translation rows, which odometry knows far less well than its tilt: the up
// axis seen from each node, g_i = R_i^T e_z, is solved from the rotation rows of that one
// direction (a virtual node on the ENU node's z axis) with a prior on the joint solve's, and each
// frame is turned onto it about a horizontal axis (its heading stays). (5) Positions with those
// frames fixed and the fixes (the linear mode's stage 3 plus the fix rows).
#pragma once

#include <barymap/backend/old_names.hpp>

#include <barymap/backend/solve.hpp>

#include <vector>

namespace barymap::backend {

struct GnssOptions {
  Eigen::Vector3d lever_arm = Eigen::Vector3d::Zero();  // antenna in the node (scanner) frame
  // The joint solves in ENU: first warm_rounds with a weak frame prior (they move the frames far
  // from a drifted start quickly), then `rounds` with a strong one (they converge), each weight
  // times the pull of each node's translation rows; one factorisation for each weight.
  double warm_prior_weight = 0.00045;
  int warm_rounds = 10;
  double frame_prior_weight = 0.05;
  int rounds = 100;
  // Then roll and pitch from the odometry (the up axis seen from each node) with a prior on the
  // joint solve's, this weight times the pull of each node's translation rows, and positions with
  // those frames and the fixes. 0: the joint solve's poses are the result.
  double tilt_prior_weight = 1.0;
  int min_fixes = 3;  // fewer usable fixes: no GNSS
};

// The rigid transform of antenna positions (antenna[k] of fixes[k]) onto their fixes: in 3D when a
// fix has an altitude, else yaw and horizontal offset only (the positions' vertical taken as up).
Eigen::Isometry3d alignToFixes(const std::vector<Eigen::Vector3d>& antenna, const std::vector<GnssFix>& fixes);

// Solves the graph in the ENU frame of the fixes (poses T_enu_node by index). Refinement
// (options.refine_iterations) adds the fixes as unary factors. Fails (status Failed) when fewer
// than min_fixes fixes are given.
SolveResult solveWithGnss(const PoseGraph& graph, const std::vector<GnssFix>& fixes, const SolveOptions& options = {},
                          const GnssOptions& gnss = {});

}  // namespace barymap::backend

// The old names (old_names.hpp).
namespace barymap {
using GnssOptions BARYMAP_OLD_NAME(GnssOptions) = backend::GnssOptions;
using backend::alignToFixes;
using backend::solveWithGnss;
}  // namespace barymap
