// Back end: signed volumes, barycentric coordinates and the 8 equations of an edge.
//
// The paper's determinants (1.5)-(8.9) carry typos; what is implemented is the definition they
// stand for: the coordinate of a point q with respect to vertex k of a tetrahedron is the signed
// volume of the tetrahedron with vertex k replaced by q, over the tetrahedron's own volume.
#include "paper/barycentric.hpp"

#include <Eigen/LU>

#include <cmath>
#include <stdexcept>

namespace barymap::backend {

double signedVolume(const Eigen::Vector3d& a, const Eigen::Vector3d& b, const Eigen::Vector3d& c,
                    const Eigen::Vector3d& d) {
  // det([1 1 1 1; a b c d]) equals det([b - a, c - a, d - a]).
  Eigen::Matrix3d M;
  M << b - a, c - a, d - a;
  return M.determinant() / 6.0;
}

Eigen::Vector4d barycentricCoordinates(const Eigen::Vector3d& q, const Eigen::Vector3d& v0, const Eigen::Vector3d& v1,
                                       const Eigen::Vector3d& v2, const Eigen::Vector3d& v3) {
  const double volume = signedVolume(v0, v1, v2, v3);
  const double scale = std::max({(v1 - v0).norm(), (v2 - v0).norm(), (v3 - v0).norm()});
  if (!(std::abs(volume) > 1e-14 * scale * scale * scale)) {
    throw std::invalid_argument("barycentricCoordinates: degenerate tetrahedron (zero volume)");
  }
  return Eigen::Vector4d(signedVolume(q, v1, v2, v3), signedVolume(v0, q, v2, v3), signedVolume(v0, v1, q, v3),
                         signedVolume(v0, v1, v2, q)) /
         volume;
}

Eigen::Vector4d referenceBarycentric(const Eigen::Vector3d& q) {
  return Eigen::Vector4d(1.0 - q.x() - q.y() - q.z(), q.x(), q.y(), q.z());
}

namespace {
// Coordinates of the 4 points of the other node (origin, then its unit axes) in the tetrahedron
// {0, e_x, e_y, e_z} of this node, given the other node's pose in this node's frame.
std::array<Eigen::Vector4d, 4> coordinatesInReference(const Eigen::Isometry3d& T_this_other, bool use_signed_volumes) {
  const Eigen::Vector3d o = Eigen::Vector3d::Zero();
  const Eigen::Vector3d ex = Eigen::Vector3d::UnitX(), ey = Eigen::Vector3d::UnitY(), ez = Eigen::Vector3d::UnitZ();
  std::array<Eigen::Vector4d, 4> coords;
  for (int k = 0; k < 4; ++k) {
    Eigen::Vector3d q = T_this_other.translation();
    if (k > 0) q += T_this_other.linear().col(k - 1);
    coords[k] = use_signed_volumes ? barycentricCoordinates(q, o, ex, ey, ez) : referenceBarycentric(q);
  }
  return coords;
}
}  // namespace

std::array<BarycentricEquation, 8> edgeEquations(const Eigen::Isometry3d& T_i_j, bool use_signed_volumes) {
  std::array<BarycentricEquation, 8> eqs;
  // (1)-(4): P_j[k] = sum_m a_km P_i[m], coordinates computed in frame i.
  const auto in_i = coordinatesInReference(T_i_j, use_signed_volumes);
  // (5)-(8): P_i[k] = sum_m b_km P_j[m], coordinates computed in frame j.
  const auto in_j = coordinatesInReference(T_i_j.inverse(), use_signed_volumes);
  for (int k = 0; k < 4; ++k) {
    eqs[k].on_j[k] = 1.0;
    eqs[k].on_i = -in_i[k];
    eqs[4 + k].on_i[k] = 1.0;
    eqs[4 + k].on_j = -in_j[k];
  }
  return eqs;
}

}  // namespace barymap::backend
