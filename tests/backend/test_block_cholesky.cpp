// The supernodal block Cholesky (internal) against a dense Cholesky and against CHOLMOD, on
// random block patterns: chains with random extra couplings, duplicate pairs, several
// components, every block size the solvers use, one to three right-hand sides.
#include "sparse/block_cholesky.hpp"
#include "sparse/block_system.hpp"
#include "sparse/cholmod_factorization.hpp"
#include "sparse/dense_kernels.hpp"
#include "sparse/factorization.hpp"

#include <gtest/gtest.h>

#include <Eigen/Cholesky>

#include <algorithm>
#include <memory>
#include <random>
#include <set>
#include <string>

using barymap::backend::detail::BlockCholesky;
using barymap::backend::detail::BlockSymbolic;
using barymap::backend::detail::BlockSystem;
using barymap::backend::detail::CholmodCholesky;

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
Eigen::MatrixXd fillRandom(BlockSystem& system, const std::vector<std::pair<int, int>>& pairs, std::mt19937& rng) {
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
    CholmodCholesky cholmod;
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

// A tube: three laps of a path, each pose coupled to the next and to the poses one and two laps
// on. Its elimination tree is a long chain of separators with small side subtrees (like the
// generated benchmark graphs), which cuts into many tasks.
std::vector<std::pair<int, int>> tubePattern(int n, int laps) {
  std::vector<std::pair<int, int>> pairs;
  const int lap = n / laps;
  for (int i = 0; i + 1 < n; ++i) pairs.emplace_back(i, i + 1);
  for (int i = 0; i + lap < n; ++i) pairs.emplace_back(i, i + lap);
  return pairs;
}

TEST(BlockCholesky, TasksCoverTheEliminationTreeOnce) {
  // The schedule's invariants on random patterns and a tube: every supernode in exactly one task;
  // a subtree task is a whole subtree, contiguous in postorder; each task's parent is the top
  // task of its root's parent supernode, with children counted; top tasks follow their
  // children; the solve's row slots point into the task's own list of top rows.
  std::mt19937 rng(5);
  std::vector<std::vector<std::pair<int, int>>> patterns = {tubePattern(3000, 3), tubePattern(600, 3)};
  for (int trial = 0; trial < 6; ++trial)
    patterns.push_back(randomPattern(50 + 97 * trial, 1 + trial % 3, 80 * trial, rng));
  for (const auto& pairs : patterns) {
    int n = 0;
    for (const auto& [a, b] : pairs) n = std::max(n, std::max(a, b) + 1);
    const BlockSymbolic sym(BlockSystem(1, n, pairs, 0));
    const auto& sns = sym.supernodes();
    const auto& tasks = sym.tasks();
    std::vector<int> task_of(sns.size(), -1);
    for (size_t t = 0; t < tasks.size(); ++t) {
      const auto& task = tasks[t];
      ASSERT_EQ(task.subtree, static_cast<int>(t) < sym.numSubtreeTasks());
      if (!task.subtree) {
        ASSERT_EQ(task.begin, task.root);
      }
      for (int s = task.begin; s <= task.root; ++s) {
        ASSERT_EQ(task_of[s], -1) << "supernode " << s << " in two tasks";
        task_of[s] = static_cast<int>(t);
        if (s != task.root) {
          ASSERT_TRUE(sns[s].parent > s && sns[s].parent <= task.root) << s;
        }
      }
    }
    std::vector<int> children(tasks.size(), 0);
    for (size_t t = 0; t < tasks.size(); ++t) {
      const int p = sns[tasks[t].root].parent;
      ASSERT_EQ(tasks[t].parent, p < 0 ? -1 : task_of[p]);
      if (p >= 0) {
        ASSERT_FALSE(tasks[task_of[p]].subtree);
        ASSERT_GT(task_of[p], static_cast<int>(t));
        ++children[task_of[p]];
      }
    }
    for (size_t t = 0; t < tasks.size(); ++t) {
      ASSERT_EQ(task_of[tasks[t].root], static_cast<int>(t));
      ASSERT_EQ(tasks[t].num_children, children[t]);
    }
    for (int s = 0; s < static_cast<int>(sns.size()); ++s)
      ASSERT_GE(task_of[s], 0) << "supernode " << s << " in no task";
    for (int t = 0; t < sym.numSubtreeTasks(); ++t) {
      const int first = sym.taskTopStart()[t], count = sym.taskTopStart()[t + 1] - first;
      std::set<int> listed(sym.taskTopRows().begin() + first, sym.taskTopRows().begin() + first + count);
      ASSERT_EQ(static_cast<int>(listed.size()), count);
      for (int s = tasks[t].begin; s <= tasks[t].root; ++s)
        for (int k = sns[s].rows_begin; k < sns[s].rows_end; ++k) {
          const int row = sym.rows()[k];
          int owner = -1;
          for (int q = 0; q < static_cast<int>(sns.size()); ++q)
            if (row >= sns[q].first && row < sns[q].last) owner = q;
          const bool top = !tasks[task_of[owner]].subtree;
          ASSERT_EQ(sym.rowSlot()[k] >= 0, top);
          if (top) {
            ASSERT_EQ(sym.taskTopRows()[first + sym.rowSlot()[k]], row);
          }
        }
    }
  }
}

TEST(BlockCholesky, MatchesCholmodOnATubeOfManyTasks) {
  // The tube cuts into many tasks, most of the updates kept for top tasks on either thread's
  // stack: against CHOLMOD, and bit-identical over repeated two-threaded runs.
  std::mt19937 rng(13);
  const int n = 3000;
  const auto pairs = tubePattern(n, 3);
  BlockSystem system(4, n, pairs, 3);
  fillRandom(system, pairs, rng);
  auto symbolic = std::make_shared<const BlockSymbolic>(system);
  ASSERT_GT(static_cast<int>(symbolic->tasks().size()) - symbolic->numSubtreeTasks(), 20);
  BlockCholesky chol(symbolic);
  ASSERT_TRUE(chol.factorize(system)) << chol.error();
  CholmodCholesky cholmod;
  ASSERT_TRUE(cholmod.factorize(system)) << cholmod.error();
  const Eigen::MatrixXd x = chol.solve(system.rhs());
  const Eigen::MatrixXd expected = cholmod.solve(system.rhs());
  EXPECT_LT((x - expected).norm(), 1e-8 * (1.0 + expected.norm()));
  for (int k = 0; k < 10; ++k) {
    ASSERT_TRUE(chol.factorize(system)) << chol.error();
    ASSERT_EQ((chol.solve(system.rhs()) - x).cwiseAbs().maxCoeff(), 0.0) << "repetition " << k;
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

// The Factorization interface, both implementations, against a dense Cholesky: one analysis for
// several block sizes, a second factorisation sharing it, and a matrix factored later.
TEST(Factorization, BothTypesMatchDenseCholeskyThroughTheInterface) {
  using barymap::backend::LinearSolverType;
  for (const LinearSolverType type : {LinearSolverType::BlockCholesky, LinearSolverType::Cholmod}) {
    std::mt19937 rng(11);
    const int n = 300;
    const auto pairs = randomPattern(n, 2, 200, rng);
    const std::unique_ptr<barymap::backend::detail::Factorization> f =
        barymap::backend::detail::makeFactorization(type);
    f->analyze(n, pairs, 4);
    for (const int B : {3, 4, 1, 6}) {
      BlockSystem system(B, n, pairs, 3);
      const Eigen::MatrixXd dense = fillRandom(system, pairs, rng);
      const Eigen::MatrixXd x = barymap::backend::detail::factorAndSolve(*f, system, "test");
      const Eigen::MatrixXd expected = dense.llt().solve(system.rhs());
      EXPECT_LT((x - expected).norm(), 1e-9 * (1.0 + expected.norm())) << toString(type) << " B " << B;
    }
    // Factored later, by a second factorisation sharing the analysis.
    BlockSystem reference(2, n, pairs, 2);
    const Eigen::MatrixXd dense = fillRandom(reference, pairs, rng);
    const std::unique_ptr<barymap::backend::detail::Factorization> later = f->sharingAnalysis();
    later->factorizeLater(
        2, [&](BlockSystem& s) { s.values() = reference.values(); }, "later");
    const Eigen::MatrixXd x = later->solve(reference.rhs());
    EXPECT_LT((x - dense.llt().solve(reference.rhs())).norm(), 1e-9 * (1.0 + x.norm())) << toString(type);
  }
}

TEST(Factorization, AFailedLaterFactorisationThrowsOnSolveWithItsName) {
  using barymap::backend::LinearSolverType;
  for (const LinearSolverType type : {LinearSolverType::BlockCholesky, LinearSolverType::Cholmod}) {
    std::vector<std::pair<int, int>> pairs = {{0, 1}, {1, 2}};
    const std::unique_ptr<barymap::backend::detail::Factorization> f =
        barymap::backend::detail::makeFactorization(type);
    f->analyze(4, pairs, 2);  // block 3 is never constrained
    try {
      f->factorizeLater(
          2,
          [](BlockSystem& s) {
            for (int i = 0; i < 3; ++i) s.addDiagonal(i, Eigen::Matrix2d::Identity());
          },
          "stage X");
      f->solve(Eigen::MatrixXd::Zero(8, 1));
      ADD_FAILURE() << toString(type) << ": no error";
    } catch (const std::runtime_error& e) {
      EXPECT_NE(std::string(e.what()).find("stage X: "), std::string::npos) << e.what();
    }
  }
}

namespace {

using barymap::backend::detail::DenseKernels;
using barymap::backend::detail::KernelLevel;

// The lower triangle of a column-major square matrix, zero above.
Eigen::MatrixXd lowerOf(const Eigen::MatrixXd& M) { return M.triangularView<Eigen::Lower>(); }
// The largest magnitude, 0 for an empty matrix (fronts with no rows below).
double maxAbs(const Eigen::MatrixXd& M) { return M.size() == 0 ? 0.0 : M.cwiseAbs().maxCoeff(); }

}  // namespace

// Every kernel set this CPU runs (AVX-512, AVX2, generic), on fronts whose sizes leave every
// remainder of the register tiles, against Eigen's Cholesky and triangular solves.
TEST(DenseKernels, EveryLevelMatchesADenseFactorisation) {
  std::mt19937 rng(29);
  std::normal_distribution<double> g;
  int levels_run = 0;
  for (KernelLevel level : {KernelLevel::kGeneric, KernelLevel::kAvx2, KernelLevel::kAvx512}) {
    if (!barymap::backend::detail::kernelsSupported(level)) continue;
    ++levels_run;
    const DenseKernels& k = barymap::backend::detail::denseKernels(level);
    for (int w : {1, 3, 4, 7, 12, 24})
      for (int r : {0, 1, 5, 8, 16, 17, 33}) {
        SCOPED_TRACE(std::string(k.name) + " w " + std::to_string(w) + " r " + std::to_string(r));
        const int m = w + r;
        const Eigen::MatrixXd J = Eigen::MatrixXd::NullaryExpr(m + 3, m, [&] { return g(rng); });
        const Eigen::MatrixXd A = J.transpose() * J + 0.1 * Eigen::MatrixXd::Identity(m, m);
        const Eigen::MatrixXd S = Eigen::MatrixXd::NullaryExpr(r, r, [&] { return g(rng); });
        const Eigen::MatrixXd U0 = S + S.transpose();
        Eigen::MatrixXd P = A.leftCols(w), U = U0;
        ASSERT_EQ(k.partialFactor(P.data(), m, w, U.data()), 0);

        const Eigen::MatrixXd L11 = A.topLeftCorner(w, w).llt().matrixL();
        // Eigen's triangular solves and products bind a reference to the first coefficient even of
        // an empty matrix: for fronts with no rows below (r = 0) only what exists is compared.
        const Eigen::MatrixXd L21 =
            r == 0 ? Eigen::MatrixXd(0, w)
                   : Eigen::MatrixXd(
                         L11.triangularView<Eigen::Lower>().solve(A.bottomLeftCorner(r, w).transpose()).transpose());
        const double scale = maxAbs(A);
        EXPECT_LT(maxAbs(lowerOf(P.topRows(w)) - L11), 1e-12 * scale);
        if (r > 0) {
          EXPECT_LT(maxAbs(P.bottomRows(r) - L21), 1e-12 * scale);
          EXPECT_LT(maxAbs(lowerOf(U) - lowerOf(U0 - L21 * L21.transpose())), 1e-11 * scale);
        }

        for (int cols : {1, 2, 3, 5}) {
          const Eigen::MatrixXd Y0 = Eigen::MatrixXd::NullaryExpr(w, cols, [&] { return g(rng); });
          Eigen::MatrixXd Y = Y0, T(r, cols);
          k.forwardPanel(P.data(), m, w, Y.data(), w, T.data(), cols);
          const Eigen::MatrixXd Ys = L11.triangularView<Eigen::Lower>().solve(Y0);
          EXPECT_LT(maxAbs(Y - Ys), 1e-9 * (1.0 + maxAbs(Ys)));
          if (r > 0) EXPECT_LT(maxAbs(T - L21 * Ys), 1e-9 * (1.0 + maxAbs(L21 * Ys)));

          const Eigen::MatrixXd Tb = Eigen::MatrixXd::NullaryExpr(r, cols, [&] { return g(rng); });
          Eigen::MatrixXd Yb = Y0;
          k.backwardPanel(P.data(), m, w, Yb.data(), w, Tb.data(), cols);
          const Eigen::MatrixXd below = r > 0 ? Eigen::MatrixXd(Y0 - L21.transpose() * Tb) : Y0;
          const Eigen::MatrixXd expect = L11.transpose().triangularView<Eigen::Upper>().solve(below);
          EXPECT_LT(maxAbs(Yb - expect), 1e-9 * (1.0 + maxAbs(expect)));
        }
      }
    // A pivot that is not positive is named by its column.
    Eigen::MatrixXd bad = Eigen::MatrixXd::Identity(6, 6);
    bad(3, 3) = -1.0;
    Eigen::MatrixXd U(2, 2);
    EXPECT_EQ(k.partialFactor(bad.data(), 6, 4, U.data()), 4);
  }
  EXPECT_GE(levels_run, 1);
  EXPECT_TRUE(barymap::backend::detail::kernelsSupported(barymap::backend::detail::denseKernels().level));
}
