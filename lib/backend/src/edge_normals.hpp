// Back end (internal): the normal-equation blocks of an edge's barycentric rows, shared by the
// linear mode's stages and the GNSS fusion (docs/design.md derives them).
#pragma once

#include <barymap/backend/pose_graph.hpp>

#include "anchored_layout.hpp"

#include <vector>

namespace barymap::backend::detail {

// The rotational barycentric rows of an edge: virtual nodes along the eigenvectors v_k of its
// rotation information Omega_R, with weights w_k = (sum lambda) / 2 - lambda_k (floored), so that
// sum_k w_k |(M_j - M_i R_ij) v_k|^2 = theta^T Omega_R theta to first order (docs/design.md, stage 1).
// The rows enter the normal equations only through their weight matrix
// W = sum_k w_k v_k v_k^T = tr(Omega_R) / 2 I - Omega_R when no floor binds (no eigenvalue
// decomposition then); the normal blocks of the pair (M_i, M_j) are [R W R^T, -R W; -W R^T, W].
struct RotationRows {
  Eigen::Matrix3d W;  // in the frame of node j
};
RotationRows rotationRows(const Matrix6d& information);

// The 6 x 6 normal block of an edge's rotation rows over (M_i, M_j), one coordinate row.
Eigen::Matrix<double, 6, 6> rotationEdgeNormal(const Eigen::Matrix3d& R_ij, const RotationRows& rot);

// The weight of an edge's translation rows: its mean translation information, tau = tr(Omega_t) / 3.
inline double translationWeight(const Edge& edge) { return edge.information.topLeftCorner<3, 3>().trace() / 3.0; }

// The joint system's rows of one edge over [p_i, m_ix, m_iy, m_iz, p_j, m_jx, m_jy, m_jz]:
// the translation row p_j - p_i - M_i t_ij (weight: mean translation information) and the three
// rotation rows. Returns the 8 x 8 normal block.
Eigen::Matrix<double, 8, 8> jointEdgeNormal(const Edge& edge, const RotationRows& rot);
// The same from the edge's rotation normal block (rotationEdgeNormal), when that is at hand.
Eigen::Matrix<double, 8, 8> jointEdgeNormal(const Edge& edge, const Eigen::Matrix<double, 6, 6>& rotation_normal);

// Per node, the pull its translation rows exert on its free frame: sum over its edges of
// tau |t_ij|^2 (tau the mean translation information). The frame priors are weighed relative to it.
std::vector<double> framePull(const PoseGraph& graph);

// The translation rows p_j - p_i = R_i t_ij with the frames R fixed, weighted R_i Omega_t R_i^T
// (the linear mode's stage 3 when Omega_t is anisotropic, and the GNSS fusion's positions), added
// to a system of 3 x 3 blocks with one right-hand side (an anchor, if any, at the origin).
void addRotatedPositionRows(const PoseGraph& graph, const AnchoredLayout& layout, const std::vector<Eigen::Matrix3d>& R,
                            BlockSystem& system);

}  // namespace barymap::backend::detail
