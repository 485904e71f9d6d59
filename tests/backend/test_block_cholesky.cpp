// The supernodal block Cholesky (internal) against a dense Cholesky and against CHOLMOD, on
// random block patterns: chains with random extra couplings, duplicate pairs, several
// components, every block size the solvers use, one to three right-hand sides.
#include "block_cholesky.hpp"
#include "block_system.hpp"

#include <gtest/gtest.h>

#include <Eigen/Cholesky>

#include <memory>
#include <random>
#include <set>

using barymap::detail::BlockCholesky;
using barymap::detail::BlockSymbolic;
using barymap::detail::BlockSystem;
using barymap::detail::SparseCholesky;

namespace {

// Pairs: a chain through each of `components` parts plus `extra` random couplings inside parts
// (some repeated, in either orientation).
std::vector<std::pair<int, int>> randomPattern(int n, int components, int extra, std::mt19937& rng) {
  std::vector<std::pair<int, int>> pairs;
  const int part = n / components;
  auto partOf = [&](int i) { return std::min(i / part, components - 1); };
  for (int i = 1; i < n; ++i)
    if (partOf(i) == partOf(i - 1)) pairs.emplace_back(i - 1, i);
  std::uniform_int_distribution<int> node(0, n - 1);
  for (int k = 0; k < extra; ++k) {
    const int a = node(rng);
    const int lo = partOf(a) * part, hi = partOf(a) == components - 1 ? n - 1 : lo + part - 1;
    const int b = std::uniform_int_distribution<int>(lo, hi)(rng);
    if (a == b) continue;
    pairs.emplace_back(a, b);
    if (k % 7 == 0) pairs.emplace_back(b, a);  // a duplicate, transposed
  }
  return pairs;
}

// Fills the system with a random symmetric positive definite matrix on its pattern (sums of
// J^T J over the pairs plus a diagonal shift) and random right-hand sides; returns it dense.
Eigen::MatrixXd fillRandom(BlockSystem& system, const std::vector<std::pair<int, int>>& pairs,
                           std::mt19937& rng) {
  const int B = system.blockSize(), n = system.numBlocks();
  std::normal_distribution<double> g;
  auto random = [&](int r, int c) {
    Eigen::MatrixXd M(r, c);
    for (int i = 0; i < r; ++i)
      for (int j = 0; j < c; ++j) M(i, j) = g(rng);
    return M;
  };
  Eigen::MatrixXd dense = Eigen::MatrixXd::Zero(n * B, n * B);
  for (size_t p = 0; p < pairs.size(); ++p) {
    const Eigen::MatrixXd J = random(2 * B, 2 * B);
    const Eigen::MatrixXd G = J.transpose() * J;
    const auto [a, b] = pairs[p];
    system.addDiagonal(a, G.topLeftCorner(B, B));
    system.addDiagonal(b, G.bottomRightCorner(B, B));
    system.addPair(static_cast<int>(p), G.topRightCorner(B, B));
    dense.block(a * B, a * B, B, B) += G.topLeftCorner(B, B);
    dense.block(b * B, b * B, B, B) += G.bottomRightCorner(B, B);
    dense.block(a * B, b * B, B, B) += G.topRightCorner(B, B);
    dense.block(b * B, a * B, B, B) += G.bottomLeftCorner(B, B);
  }
  for (int i = 0; i < n; ++i) {
    const Eigen::MatrixXd shift = 0.1 * Eigen::MatrixXd::Identity(B, B);
    system.addDiagonal(i, shift);
    dense.block(i * B, i * B, B, B) += shift;
  }
  for (int i = 0; i < n; ++i) system.rhs(i) = random(B, static_cast<int>(system.rhs().cols()));
  return dense;
}

}  // namespace

TEST(BlockCholesky, MatchesDenseCholeskyOnRandomPatterns) {
  std::mt19937 rng(7);
  for (int trial = 0; trial < 24; ++trial) {
    const int n = 5 + 13 * trial;
    const int B = 1 + trial % 6;
    const int cols = 1 + trial % 3;
    const int components = 1 + trial % 3;
    const auto pairs = randomPattern(n, components, n / 2 + trial, rng);
    BlockSystem system(B, n, pairs, cols);
    const Eigen::MatrixXd dense = fillRandom(system, pairs, rng);
    BlockCholesky chol(std::make_shared<const BlockSymbolic>(system));
    ASSERT_TRUE(chol.factorize(system)) << chol.error();
    const Eigen::MatrixXd x = chol.solve(system.rhs());
    const Eigen::MatrixXd expected = dense.llt().solve(system.rhs());
    EXPECT_LT((x - expected).norm(), 1e-9 * (1.0 + expected.norm()))
        << "n " << n << " B " << B << " cols " << cols << " components " << components;
    EXPECT_LT((dense * x - system.rhs()).norm(), 1e-9 * (1.0 + system.rhs().norm()));
  }
}

TEST(BlockCholesky, MatchesCholmodOnLargeFrontsAndIsReusable) {
  // 1500 blocks with many long-range couplings: large fronts, the LAPACK/BLAS path. The same
  // symbolic factorisation and object then serve a second system of another block size.
  std::mt19937 rng(11);
  const int n = 1500;
  const auto pairs = randomPattern(n, 1, 2500, rng);
  BlockSystem probe(1, n, pairs, 1);
  auto symbolic = std::make_shared<const BlockSymbolic>(probe);
  BlockCholesky chol(symbolic);
  for (int B : {6, 3, 4}) {
    BlockSystem system(B, n, pairs, 2);
    fillRandom(system, pairs, rng);
    ASSERT_TRUE(chol.factorize(system)) << chol.error();
    SparseCholesky cholmod;
    ASSERT_TRUE(cholmod.factorize(system)) << cholmod.error();
    const Eigen::MatrixXd x = chol.solve(system.rhs());
    const Eigen::MatrixXd expected = cholmod.solve(system.rhs());
    EXPECT_LT((x - expected).norm(), 1e-8 * (1.0 + expected.norm())) << "B " << B;
  }
  // The same pattern made indefinite at one block deep in the tree (a worker's subtree when the
  // factorisation runs on two threads): reported, whichever thread meets it.
  for (int bad : {0, 700, n - 1}) {
    BlockSystem system(4, n, pairs, 1);
    fillRandom(system, pairs, rng);
    system.addDiagonal(bad, -1e6 * Eigen::Matrix4d::Identity());
    EXPECT_FALSE(chol.factorize(system)) << bad;
    EXPECT_NE(chol.error().find("not positive definite"), std::string::npos) << chol.error();
  }
}

TEST(BlockCholesky, RepeatedTwoThreadedFactorisationsAreIdentical) {
  // The workers share nothing but the factor's storage (disjoint panels) and the BLAS: 20
  // factorisations and solves of one system must agree to the last bit.
  std::mt19937 rng(3);
  const int n = 1200;
  const auto pairs = randomPattern(n, 1, 1800, rng);
  BlockSystem system(4, n, pairs, 3);
  fillRandom(system, pairs, rng);
  BlockCholesky chol(std::make_shared<const BlockSymbolic>(system));
  ASSERT_TRUE(chol.factorize(system)) << chol.error();
  const Eigen::MatrixXd first = chol.solve(system.rhs());
  for (int k = 0; k < 20; ++k) {
    ASSERT_TRUE(chol.factorize(system)) << "repetition " << k << ": " << chol.error();
    ASSERT_EQ((chol.solve(system.rhs()) - first).cwiseAbs().maxCoeff(), 0.0) << "repetition " << k;
  }
}

TEST(BlockCholesky, ReportsAMatrixThatIsNotPositiveDefinite) {
  // A chain of 30 blocks with one edge's coupling so strong that the matrix is indefinite.
  std::vector<std::pair<int, int>> pairs;
  for (int i = 1; i < 30; ++i) pairs.emplace_back(i - 1, i);
  BlockSystem system(3, 30, pairs, 1);
  for (int i = 0; i < 30; ++i) system.addDiagonal(i, Eigen::Matrix3d::Identity());
  for (int p = 0; p < 29; ++p) system.addPair(p, (p == 17 ? -5.0 : -0.1) * Eigen::Matrix3d::Identity());
  BlockCholesky chol(std::make_shared<const BlockSymbolic>(system));
  EXPECT_FALSE(chol.factorize(system));
  EXPECT_NE(chol.error().find("not positive definite"), std::string::npos) << chol.error();
  EXPECT_THROW(chol.solve(system.rhs()), std::logic_error);

  // A block with no information at all (a node that nothing constrains).
  BlockSystem empty(2, 4, {{0, 1}, {1, 2}}, 1);
  for (int i = 0; i < 3; ++i) empty.addDiagonal(i, 2.0 * Eigen::Matrix2d::Identity());
  BlockCholesky chol2(std::make_shared<const BlockSymbolic>(empty));
  EXPECT_FALSE(chol2.factorize(empty));
  EXPECT_NE(chol2.error().find("unknown block 3"), std::string::npos) << chol2.error();
}
