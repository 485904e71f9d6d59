// Back end (internal): barycentric coordinates from signed volumes and the paper's 8 equations per edge
// (sections 2 and 3, equations (1)-(8)).
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>

#include <array>

namespace barymap::backend {

// Signed volume of the tetrahedron (a, b, c, d): det([1 1 1 1; a b c d]) / 6. Positive when
// b - a, c - a, d - a form a right-handed frame.
double signedVolume(const Eigen::Vector3d& a, const Eigen::Vector3d& b, const Eigen::Vector3d& c,
                    const Eigen::Vector3d& d);

// Barycentric coordinates of q in the tetrahedron (v0, v1, v2, v3), each the signed volume of
// the tetrahedron with that vertex replaced by q over the volume of the whole. They sum to one and
// q = sum_k w_k v_k. Throws std::invalid_argument for a degenerate (zero-volume) tetrahedron.
Eigen::Vector4d barycentricCoordinates(const Eigen::Vector3d& q, const Eigen::Vector3d& v0, const Eigen::Vector3d& v1,
                                       const Eigen::Vector3d& v2, const Eigen::Vector3d& v3);

// The closed form for the reference tetrahedron {0, e_x, e_y, e_z} of a node's own frame:
// (1 - q_x - q_y - q_z, q_x, q_y, q_z).
Eigen::Vector4d referenceBarycentric(const Eigen::Vector3d& q);

// One linear equation of an edge over the 8 points (p_i, p_ix, p_iy, p_iz, p_j, p_jx, p_jy, p_jz),
// applied alike to the x, y and z coordinates: sum_k on_i[k] P_i[k] + sum_k on_j[k] P_j[k] = 0.
struct BarycentricEquation {
  Eigen::Vector4d on_i = Eigen::Vector4d::Zero();
  Eigen::Vector4d on_j = Eigen::Vector4d::Zero();
};

// The 8 equations of an edge with measurement T_i_j: (1)-(4) express j, j_x, j_y, j_z in node
// i's tetrahedron, (5)-(8) express i, i_x, i_y, i_z in node j's, all from the relative positions
// in one local frame, with virtual axes of unit length. `use_signed_volumes` computes the
// coefficients by the general signed-volume routine, as the paper does; otherwise by the closed
// form (same numbers, faster).
std::array<BarycentricEquation, 8> edgeEquations(const Eigen::Isometry3d& T_i_j, bool use_signed_volumes = true);

}  // namespace barymap::backend
