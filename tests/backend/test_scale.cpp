// Back end: the cubic, the quartic and the map scale rho.
#include <barymap/backend/solve.hpp>
#include <barymap/sim/pose_graph_sim.hpp>
#include "paper/scale.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <random>

namespace barymap::backend {
namespace {

TEST(Scale, CubicRootsMatchKnownRoots) {
  // (x - 1)(x + 2)(x - 3.5) = x^3 - 2.5x^2 - 5.5x + 7
  auto roots = realCubicRoots(2.0, -5.0, -11.0, 14.0);
  std::sort(roots.begin(), roots.end());
  ASSERT_EQ(roots.size(), 3u);
  EXPECT_NEAR(roots[0], -2.0, 1e-12);
  EXPECT_NEAR(roots[1], 1.0, 1e-12);
  EXPECT_NEAR(roots[2], 3.5, 1e-12);
  // x^3 + x + 1: one real root, -0.6823278038280193
  roots = realCubicRoots(1.0, 0.0, 1.0, 1.0);
  ASSERT_EQ(roots.size(), 1u);
  EXPECT_NEAR(roots[0], -0.6823278038280193, 1e-13);
  // Degenerate leading coefficient: 2x^2 - 8 = 0
  roots = realCubicRoots(0.0, 2.0, 0.0, -8.0);
  std::sort(roots.begin(), roots.end());
  ASSERT_EQ(roots.size(), 2u);
  EXPECT_NEAR(roots[0], -2.0, 1e-12);
  EXPECT_NEAR(roots[1], 2.0, 1e-12);
}

TEST(Scale, QuarticOfSquaredLengthsIsExact) {
  std::mt19937 rng(5);
  std::normal_distribution<double> n(0.0, 1.0);
  Quartic J;
  std::vector<std::tuple<Eigen::Vector3d, Eigen::Vector3d, double>> terms;
  for (int k = 0; k < 20; ++k) {
    Eigen::Vector3d a(n(rng), n(rng), n(rng)), b(n(rng), n(rng), n(rng));
    const double L = std::abs(n(rng)) + 0.1;
    J.addSquaredLengthError(a, b, L);
    terms.emplace_back(a, b, L);
  }
  for (double rho : {-2.0, 0.0, 0.7, 3.1}) {
    double direct = 0.0;
    for (const auto& [a, b, L] : terms) {
      const double e = (rho * a + b).squaredNorm() - L * L;
      direct += e * e;
    }
    EXPECT_NEAR(J(rho), direct, 1e-9 * (1 + direct));
  }
}

TEST(Scale, DerivativesMatchFiniteDifferences) {
  Quartic J;
  J.c = {0.3, -1.2, 2.5, -0.7, 0.9};
  for (double x : {-1.3, 0.0, 0.4, 2.2}) {
    const double h = 1e-5;
    EXPECT_NEAR(J.derivative(x), (J(x + h) - J(x - h)) / (2 * h), 1e-6);
    EXPECT_NEAR(J.secondDerivative(x), (J.derivative(x + h) - J.derivative(x - h)) / (2 * h), 1e-6);
  }
}

TEST(Scale, RhoRecoversAKnownScale) {
  // Unit-scale directions alpha whose true lengths are 2.5 |alpha|: the minimum is rho = 2.5.
  std::mt19937 rng(9);
  std::normal_distribution<double> n(0.0, 1.0);
  Quartic J;
  for (int k = 0; k < 30; ++k) {
    const Eigen::Vector3d a(n(rng), n(rng), n(rng));
    J.addSquaredLengthError(a, Eigen::Vector3d::Zero(), 2.5 * a.norm());
  }
  const ScaleChoice choice = minimiseQuartic(J);
  ASSERT_TRUE(choice.ok);
  EXPECT_NEAR(choice.rho, 2.5, 1e-10);
}

TEST(Scale, PaperModeFindsUnitScaleOnANoiseFreeGraph) {
  sim::PoseGraphSimOptions o;
  o.num_poses = 200;
  const auto sim = sim::simulatePoseGraph(o);
  SolveOptions options;
  options.mode = Mode::Paper;
  const SolveResult r = solve(sim.graph, options);
  ASSERT_EQ(r.status, SolveStatus::Ok) << r.message;
  EXPECT_NEAR(r.rho, 1.0, 1e-8);
}

}  // namespace
}  // namespace barymap::backend
