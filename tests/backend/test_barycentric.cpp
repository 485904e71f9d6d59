// Back end: signed volumes and barycentric coefficients against closed forms and invariances.
#include <barymap/backend/se3.hpp>
#include "paper/barycentric.hpp"

#include <gtest/gtest.h>

#include <random>

namespace barymap::backend {
namespace {

Eigen::Vector3d randomVector(std::mt19937& rng, double scale = 1.0) {
  std::uniform_real_distribution<double> u(-scale, scale);
  return Eigen::Vector3d(u(rng), u(rng), u(rng));
}

Eigen::Matrix3d randomRotation(std::mt19937& rng) {
  std::normal_distribution<double> n(0.0, 1.0);
  return Eigen::Quaterniond(n(rng), n(rng), n(rng), n(rng)).normalized().toRotationMatrix();
}

TEST(Barycentric, SignedVolumeOfUnitTetrahedronIsOneSixthAndFlipsWithHandedness) {
  const Eigen::Vector3d o(0, 0, 0), x(1, 0, 0), y(0, 1, 0), z(0, 0, 1);
  EXPECT_NEAR(signedVolume(o, x, y, z), 1.0 / 6.0, 1e-15);
  EXPECT_NEAR(signedVolume(o, y, x, z), -1.0 / 6.0, 1e-15);
}

TEST(Barycentric, GeneralRoutineMatchesClosedFormOnReferenceTetrahedron) {
  std::mt19937 rng(42);
  const Eigen::Vector3d o(0, 0, 0), x(1, 0, 0), y(0, 1, 0), z(0, 0, 1);
  for (int k = 0; k < 200; ++k) {
    const Eigen::Vector3d q = randomVector(rng, 50.0);
    const Eigen::Vector4d general = barycentricCoordinates(q, o, x, y, z);
    const Eigen::Vector4d closed = referenceBarycentric(q);
    EXPECT_LT((general - closed).cwiseAbs().maxCoeff(), 1e-12 * (1 + q.norm()));
  }
}

TEST(Barycentric, CoordinatesReproduceThePointOnRandomTetrahedra) {
  std::mt19937 rng(7);
  for (int k = 0; k < 200; ++k) {
    const Eigen::Vector3d v0 = randomVector(rng, 5), v1 = randomVector(rng, 5), v2 = randomVector(rng, 5),
                          v3 = randomVector(rng, 5);
    if (std::abs(signedVolume(v0, v1, v2, v3)) < 1e-2) continue;
    const Eigen::Vector3d q = randomVector(rng, 10);
    const Eigen::Vector4d w = barycentricCoordinates(q, v0, v1, v2, v3);
    EXPECT_NEAR(w.sum(), 1.0, 1e-10);
    EXPECT_LT((w[0] * v0 + w[1] * v1 + w[2] * v2 + w[3] * v3 - q).norm(), 1e-9);
  }
}

TEST(Barycentric, CoordinatesInvariantUnderRotationTranslationAndScaling) {
  std::mt19937 rng(11);
  for (int k = 0; k < 100; ++k) {
    Eigen::Vector3d v[4], q = randomVector(rng, 4);
    for (auto& p : v) p = randomVector(rng, 3);
    if (std::abs(signedVolume(v[0], v[1], v[2], v[3])) < 1e-2) continue;
    const Eigen::Vector4d w = barycentricCoordinates(q, v[0], v[1], v[2], v[3]);
    const Eigen::Matrix3d R = randomRotation(rng);
    const Eigen::Vector3d t = randomVector(rng, 100);
    const double s = std::exp(std::uniform_real_distribution<double>(-3, 3)(rng));
    auto f = [&](const Eigen::Vector3d& p) -> Eigen::Vector3d { return s * (R * p) + t; };
    const Eigen::Vector4d w2 = barycentricCoordinates(f(q), f(v[0]), f(v[1]), f(v[2]), f(v[3]));
    EXPECT_LT((w - w2).cwiseAbs().maxCoeff(), 1e-9);
  }
}

TEST(Barycentric, DegenerateTetrahedronIsRejected) {
  const Eigen::Vector3d o(0, 0, 0), x(1, 0, 0), y(0, 1, 0), xy(1, 1, 0);
  EXPECT_THROW(barycentricCoordinates(Eigen::Vector3d(0.3, 0.2, 0.1), o, x, y, xy), std::invalid_argument);
}

TEST(Barycentric, EightEdgeEquationsHoldForTrueFramesOfAnyScale) {
  std::mt19937 rng(3);
  for (int k = 0; k < 50; ++k) {
    const Eigen::Isometry3d Ti = makeIsometry(randomRotation(rng), randomVector(rng, 20));
    const Eigen::Isometry3d Tj = makeIsometry(randomRotation(rng), randomVector(rng, 20));
    const double scale = 0.5 + k * 0.1;  // the equations are similarity invariant
    auto points = [&](const Eigen::Isometry3d& T) {
      std::array<Eigen::Vector3d, 4> P;
      P[0] = scale * T.translation();
      for (int a = 0; a < 3; ++a) P[a + 1] = P[0] + scale * T.linear().col(a);
      return P;
    };
    const auto Pi = points(Ti), Pj = points(Tj);
    for (bool signed_volumes : {true, false}) {
      for (const BarycentricEquation& eq : edgeEquations(Ti.inverse() * Tj, signed_volumes)) {
        Eigen::Vector3d r = Eigen::Vector3d::Zero();
        for (int a = 0; a < 4; ++a) r += eq.on_i[a] * Pi[a] + eq.on_j[a] * Pj[a];
        EXPECT_LT(r.norm(), 1e-9 * scale * 40);
        EXPECT_NEAR(eq.on_i.sum() + eq.on_j.sum(), 0.0, 1e-9);  // affine combinations
      }
    }
  }
}

}  // namespace
}  // namespace barymap::backend
