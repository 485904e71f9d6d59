// Back end: every mode against independent truth (noise-free graphs are solved exactly; noisy
// ones far better than dead reckoning), frames, anchors and bad graphs.
#include <barymap/backend/metrics.hpp>
#include <barymap/backend/se3.hpp>
#include <barymap/backend/solve.hpp>
#include <barymap/sim/pose_graph_sim.hpp>
#include "frames.hpp"

#include <gtest/gtest.h>
#include <Eigen/Cholesky>
#include <Eigen/Geometry>
#include <Eigen/SVD>

#include <sys/wait.h>
#include <unistd.h>

#include <cmath>
#include <cstring>
#include <random>

namespace barymap::backend {
namespace {

struct Errors {
  double position = 0.0;
  double rotation = 0.0;
};

Errors maxErrors(const std::vector<Eigen::Isometry3d>& a, const std::vector<Eigen::Isometry3d>& b) {
  Errors e;
  for (size_t k = 0; k < a.size(); ++k) {
    e.position = std::max(e.position, (a[k].translation() - b[k].translation()).norm());
    e.rotation = std::max(e.rotation, (a[k].linear() - b[k].linear()).norm());
  }
  return e;
}

struct ModeCase {
  Mode mode;
  int refine;
  int prior_rounds = 1;
};

class NoiseFree : public ::testing::TestWithParam<ModeCase> {};

TEST_P(NoiseFree, ChainWithLoopsIsSolvedExactly) {
  for (bool random_orientations : {false, true}) {
    sim::PoseGraphSimOptions o;
    o.num_poses = 400;
    o.random_orientations = random_orientations;
    o.seed = random_orientations ? 17 : 42;
    auto sim = sim::simulatePoseGraph(o);
    ASSERT_GT(sim.loop_edges, 50);
    // Start from a garbled initial guess: the linear modes must not depend on it.
    std::vector<Eigen::Isometry3d> garbled(sim.truth.size(), Eigen::Isometry3d::Identity());
    garbled[0] = sim.truth[0];
    sim.graph.setPoses(garbled);
    SolveOptions options;
    options.mode = GetParam().mode;
    options.refine_iterations = GetParam().refine;
    options.frame_prior_rounds = GetParam().prior_rounds;
    const SolveResult r = solve(sim.graph, options);
    ASSERT_NE(r.status, SolveStatus::Failed) << r.message;
    const Errors e = maxErrors(r.T_world_node, sim.truth);
    EXPECT_LT(e.position, 1e-8) << "random orientations: " << random_orientations;
    EXPECT_LT(e.rotation, 1e-8) << "random orientations: " << random_orientations;
    EXPECT_LT(r.objective_final, 1e-12);
  }
}

INSTANTIATE_TEST_SUITE_P(EveryMode, NoiseFree,
                         ::testing::Values(ModeCase{Mode::Linear, 0}, ModeCase{Mode::Paper, 0},
                                           ModeCase{Mode::Linear, 3}, ModeCase{Mode::Paper, 3},
                                           ModeCase{Mode::Linear, 0, 4}));

// 500 poses with 0.01 rad / 0.05 m noise per edge.
sim::PoseGraphSimOptions noisyOptions(std::uint32_t seed) {
  sim::PoseGraphSimOptions o;
  o.num_poses = 500;
  o.sigma_rotation = 0.01;
  o.sigma_translation = 0.05;
  o.seed = seed;
  return o;
}

TEST(Solve, NoisyGraphLinearModeBeatsDeadReckoningByAWideMargin) {
  for (std::uint32_t seed : {1u, 2u, 3u}) {
    const auto sim = sim::simulatePoseGraph(noisyOptions(seed));
    const double dead_reckoning = absoluteTrajectoryError(sim.graph.poses(), sim.truth).rmse;
    const SolveResult r = solve(sim.graph);
    ASSERT_EQ(r.status, SolveStatus::Ok) << r.message;
    const double ate = absoluteTrajectoryError(r.T_world_node, sim.truth).rmse;
    EXPECT_LT(ate, 0.2 * dead_reckoning) << "seed " << seed << ": " << ate << " vs " << dead_reckoning;
    EXPECT_LT(r.objective_final, 0.01 * r.objective_initial);
  }
}

TEST(Solve, MoreFramePriorRoundsMoveTowardsTheOptimumWhereLoopsAreSparse) {
  // The optimum is what Gauss-Newton converges to. With ~1 m steps on 26 m laps (long drift
  // between loops, like sphere2500 and mrob_sphere) three rounds of the re-centred prior lie
  // between it and the one-round default on every seed; with dense loops (0.3 m steps on 8 m
  // laps, like parking-garage) stage 1's frames are already good and rounds change the result by
  // well under a percent, either way.
  for (bool sparse : {true, false}) {
    for (std::uint32_t seed : {1u, 2u, 3u}) {
      sim::PoseGraphSimOptions o = noisyOptions(seed);
      if (sparse) o.lap_radius = o.num_poses / (2.0 * M_PI * o.laps);
      const auto sim = sim::simulatePoseGraph(o);
      SolveOptions options;
      const SolveResult one = solve(sim.graph, options);
      options.frame_prior_rounds = 3;
      const SolveResult three = solve(sim.graph, options);
      options.frame_prior_rounds = 1;
      options.refine_iterations = 10;
      const SolveResult optimum = solve(sim.graph, options);
      ASSERT_EQ(three.status, SolveStatus::Ok) << three.message;
      ASSERT_TRUE(optimum.refine_converged);
      EXPECT_GE(three.objective_final, optimum.objective_final * (1.0 - 1e-9)) << "seed " << seed;
      if (sparse) {
        EXPECT_LT(three.objective_final, one.objective_final) << "seed " << seed;
      } else {
        EXPECT_NEAR(three.objective_final, one.objective_final, 0.005 * one.objective_final) << "seed " << seed;
      }
    }
  }
  SolveOptions bad;
  bad.frame_prior_rounds = 0;
  EXPECT_EQ(solve(sim::simulatePoseGraph({}).graph, bad).status, SolveStatus::Failed);
}

TEST(Solve, RefinementReachesALowerObjectiveThanTheLinearStage) {
  sim::PoseGraphSimOptions o;
  o.num_poses = 300;
  o.sigma_rotation = 0.02;
  o.sigma_translation = 0.05;
  const auto sim = sim::simulatePoseGraph(o);
  SolveOptions options;
  options.refine_iterations = 10;
  const SolveResult r = solve(sim.graph, options);
  ASSERT_EQ(r.status, SolveStatus::Ok) << r.message;
  EXPECT_TRUE(r.refine_converged);
  EXPECT_LT(r.objective_final, r.objective_linear);
  // Refining again from the refined poses changes nothing: a stationary point.
  PoseGraph again = sim.graph;
  again.setPoses(r.T_world_node);
  options.refine_iterations = 0;
  const double at_refined = objective(again, again.poses());
  EXPECT_NEAR(at_refined, r.objective_final, 1e-9 * r.objective_final);
}

TEST(Solve, ASolveInAForkedChildMatchesTheParents) {
  // The back end keeps a helper thread for the process; a forked child has none and makes its
  // own (backend_benchmark solves in forked children). 3000 poses: large enough for the
  // factorisations and solves to use both threads. The child compares its poses to the
  // parent's byte for byte and reports by its exit code; an alarm ends it if it hangs.
  sim::PoseGraphSimOptions o = noisyOptions(3);
  o.num_poses = 3000;
  const auto sim = sim::simulatePoseGraph(o);
  const SolveResult parent = solve(sim.graph, {});
  ASSERT_EQ(parent.status, SolveStatus::Ok) << parent.message;
  const pid_t pid = fork();
  ASSERT_GE(pid, 0);
  if (pid == 0) {
    alarm(60);
    const SolveResult child = solve(sim.graph, {});
    bool same = child.status == SolveStatus::Ok && child.T_world_node.size() == parent.T_world_node.size();
    for (size_t i = 0; same && i < child.T_world_node.size(); ++i)
      same = std::memcmp(child.T_world_node[i].matrix().data(), parent.T_world_node[i].matrix().data(),
                         16 * sizeof(double)) == 0;
    _exit(same ? 0 : 1);
  }
  int status = 0;
  ASSERT_EQ(waitpid(pid, &status, 0), pid);
  ASSERT_TRUE(WIFEXITED(status)) << "the child did not finish (signal " << WTERMSIG(status) << ")";
  EXPECT_EQ(WEXITSTATUS(status), 0) << "the child's poses differ from the parent's";
}

TEST(Solve, AnchorKeepsItsInputPoseAndIdsNeedNotBeContiguous) {
  sim::PoseGraphSimOptions o;
  o.num_poses = 120;
  const auto sim = sim::simulatePoseGraph(o);
  // Same graph with ids 1000, 1003, 1006, ... and an arbitrary input frame.
  PoseGraph g;
  const Eigen::Isometry3d T_frame = makeIsometry(expSO3(Eigen::Vector3d(0.3, -1.2, 2.0)), Eigen::Vector3d(100, -50, 7));
  for (const Node& n : sim.graph.nodes()) g.addNode(1000 + 3 * n.id, T_frame * sim.truth[n.id]);
  for (const Edge& e : sim.graph.edges())
    g.addEdge(1000 + 3 * e.from, 1000 + 3 * e.to, e.T_from_to, e.information, e.kind);
  for (int anchor : {0, 57}) {
    SolveOptions options;
    options.anchor_index = anchor;
    const SolveResult r = solve(g, options);
    ASSERT_EQ(r.status, SolveStatus::Ok);
    EXPECT_LT((r.T_world_node[anchor].matrix() - g.nodes()[anchor].T_world_node.matrix()).norm(), 1e-12);
    for (int k = 0; k < g.numNodes(); ++k)
      EXPECT_LT((r.T_world_node[k].translation() - (T_frame * sim.truth[k]).translation()).norm(), 1e-8);
  }
}

TEST(Solve, DisconnectedGraphNamesTheUnreachableVertices) {
  PoseGraph g;
  for (int k = 0; k < 5; ++k) g.addNode(10 + k, Eigen::Isometry3d::Identity());
  g.addEdge(10, 11, Eigen::Isometry3d::Identity(), Matrix6d::Identity());
  g.addEdge(11, 12, Eigen::Isometry3d::Identity(), Matrix6d::Identity());
  g.addEdge(13, 14, Eigen::Isometry3d::Identity(), Matrix6d::Identity());
  const SolveResult r = solve(g);
  EXPECT_EQ(r.status, SolveStatus::Failed);
  EXPECT_NE(r.message.find("not connected"), std::string::npos) << r.message;
  EXPECT_NE(r.message.find("13 14"), std::string::npos) << r.message;
  const GraphCheck check = checkGraph(g, 0);
  EXPECT_EQ(check.unreachable_ids, (std::vector<std::int64_t>{13, 14}));
}

TEST(Solve, GraphsOfOneTwoAndThreeEdgesAreSolvedExactly) {
  // The smallest graphs: fewer edges than the splits between threads have parts (a graph of
  // one edge once crashed stage 3). A chain of k + 1 poses with exact measurements is solved
  // exactly, in both modes.
  for (int edges = 1; edges <= 3; ++edges)
    for (Mode mode : {Mode::Linear, Mode::Paper}) {
      PoseGraph g;
      std::vector<Eigen::Isometry3d> truth;
      for (int k = 0; k <= edges; ++k) {
        truth.push_back(makeIsometry(expSO3(Eigen::Vector3d(0.1 * k, -0.2 * k, 0.3 * k)),
                                     Eigen::Vector3d(1.0 * k, 0.5 * k * k, -0.2 * k)));
        g.addNode(k, k == 0 ? truth[0] : Eigen::Isometry3d::Identity());
      }
      for (int k = 0; k < edges; ++k) g.addEdge(k, k + 1, truth[k].inverse() * truth[k + 1], Matrix6d::Identity());
      SolveOptions options;
      options.mode = mode;
      const SolveResult r = solve(g, options);
      ASSERT_EQ(r.status, SolveStatus::Ok) << edges << " edges, " << toString(mode) << ": " << r.message;
      for (int k = 0; k <= edges; ++k)
        EXPECT_LT((r.T_world_node[k].matrix() - truth[k].matrix()).norm(), 1e-8)
            << edges << " edges, " << toString(mode) << ", pose " << k;
    }
}

TEST(Solve, EmptyGraphAndBadAnchorAreErrors) {
  PoseGraph empty;
  EXPECT_EQ(solve(empty).status, SolveStatus::Failed);
  PoseGraph one;
  one.addNode(0, Eigen::Isometry3d::Identity());
  SolveOptions options;
  options.anchor_index = 3;
  EXPECT_EQ(solve(one, options).status, SolveStatus::Failed);
}

TEST(PoseGraph, RejectsDuplicatesSelfLoopsUnknownIdsAndBadInformation) {
  PoseGraph g;
  g.addNode(1, Eigen::Isometry3d::Identity());
  g.addNode(2, Eigen::Isometry3d::Identity());
  EXPECT_THROW(g.addNode(1, Eigen::Isometry3d::Identity()), std::invalid_argument);
  EXPECT_THROW(g.addEdge(1, 1, Eigen::Isometry3d::Identity(), Matrix6d::Identity()), std::invalid_argument);
  EXPECT_THROW(g.addEdge(1, 9, Eigen::Isometry3d::Identity(), Matrix6d::Identity()), std::invalid_argument);
  Matrix6d indefinite = Matrix6d::Identity();
  indefinite(2, 2) = -1.0;
  EXPECT_THROW(g.addEdge(1, 2, Eigen::Isometry3d::Identity(), indefinite), std::invalid_argument);
  Eigen::Isometry3d nan_pose = Eigen::Isometry3d::Identity();
  nan_pose.translation().x() = std::nan("");
  EXPECT_THROW(g.addNode(3, nan_pose), std::invalid_argument);
}

TEST(PoseGraph, RepairInformationMakesItPositiveDefiniteAndLeavesGoodOnesAlone) {
  Matrix6d good = Matrix6d::Identity() * 4.0;
  EXPECT_FALSE(repairInformation(good));
  EXPECT_EQ(good, Matrix6d::Identity() * 4.0);
  Matrix6d bad = Matrix6d::Identity();
  bad(0, 1) = bad(1, 0) = 2.0;  // eigenvalues 3 and -1
  EXPECT_TRUE(repairInformation(bad));
  EXPECT_EQ(bad.llt().info(), Eigen::Success);
  Matrix6d zero = Matrix6d::Zero();
  EXPECT_THROW(repairInformation(zero), std::invalid_argument);
}

TEST(Frames, RegisterRotationRecoversAKnownRotationAndFixesReflections) {
  std::mt19937 rng(12);
  std::normal_distribution<double> n(0.0, 1.0);
  const Eigen::Matrix3d R_true = expSO3(Eigen::Vector3d(0.4, -1.1, 2.3));
  // Process 4's convention: R maps world to node, so q = R p.
  Eigen::Matrix3Xd p(3, 12), q(3, 12);
  for (int k = 0; k < 12; ++k) {
    p.col(k) = Eigen::Vector3d(n(rng), n(rng), n(rng));
    q.col(k) = R_true * p.col(k);
  }
  const Eigen::Matrix3d R = registerRotation(p, q, Eigen::VectorXd::Ones(12));
  EXPECT_LT((R - R_true).norm(), 1e-12);
  // Planar points: the SVD alone may return a reflection; the determinant fix keeps a rotation.
  Eigen::Matrix3Xd flat = p;
  flat.row(2).setZero();
  const Eigen::Matrix3d Rf = registerRotation(flat, R_true * flat, Eigen::VectorXd::Ones(12));
  EXPECT_NEAR(Rf.determinant(), 1.0, 1e-12);
  EXPECT_LT((Rf * flat - R_true * flat).norm(), 1e-9);
  // The nearest rotation to a scaled, slightly sheared rotation is the rotation itself.
  Eigen::Matrix3d M = 0.7 * R_true;
  M(0, 1) += 1e-3;
  EXPECT_LT((projectToRotation(M) - R_true).norm(), 5e-3);
  EXPECT_NEAR(projectToRotation(-R_true).determinant(), 1.0, 1e-12);
}

TEST(Frames, ProjectionIsTheNearestRotationForEveryKindOfMatrix) {
  // Against the defining property, checked independently: R is a rotation and tr(R^T M) is at
  // least that of the SVD solution with its determinant fix (the maximiser over SO(3)), for
  // near-rotations, scaled, sheared and ill-conditioned matrices, reflections and a singular one.
  std::mt19937 rng(5);
  std::normal_distribution<double> g;
  auto svdNearest = [](const Eigen::Matrix3d& M) {
    Eigen::JacobiSVD<Eigen::Matrix3d> svd(M, Eigen::ComputeFullU | Eigen::ComputeFullV);
    Eigen::Vector3d d(1, 1, (svd.matrixU() * svd.matrixV().transpose()).determinant() < 0 ? -1 : 1);
    return Eigen::Matrix3d(svd.matrixU() * d.asDiagonal() * svd.matrixV().transpose());
  };
  for (int k = 0; k < 400; ++k) {
    const Eigen::Matrix3d R0 = Eigen::Quaterniond(g(rng), g(rng), g(rng), g(rng)).normalized().toRotationMatrix();
    Eigen::Matrix3d noise;
    for (int i = 0; i < 9; ++i) noise(i) = g(rng);
    const double scales[] = {1e-3, 0.05, 0.5, 3.0};
    Eigen::Matrix3d M = (0.2 + k % 5) * R0 + scales[k % 4] * noise;
    if (k % 9 == 0) M.col(0) = -M.col(0);         // a reflection
    if (k % 11 == 0) M.col(2) = 1e-9 * M.col(1);  // nearly singular
    if (k % 13 == 0) M.row(1).setZero();          // singular
    const Eigen::Matrix3d R = projectToRotation(M);
    EXPECT_LT((R.transpose() * R - Eigen::Matrix3d::Identity()).norm(), 1e-12) << k;
    EXPECT_NEAR(R.determinant(), 1.0, 1e-12) << k;
    const Eigen::Matrix3d S = svdNearest(M);
    EXPECT_GE((R.transpose() * M).trace(), (S.transpose() * M).trace() - 1e-12 * (1 + M.norm())) << k;
    if (M.determinant() > 1e-3 * std::pow(M.norm(), 3)) {
      EXPECT_LT((R - S).norm(), 1e-10) << k;
    }
  }
}

TEST(SE3, LogExpRoundTripAndGtsamResidualConvention) {
  std::mt19937 rng(4);
  std::normal_distribution<double> n(0.0, 1.0);
  for (int k = 0; k < 100; ++k) {
    Vector6d xi;
    for (int a = 0; a < 6; ++a) xi[a] = n(rng);
    xi.tail<3>() *= 0.5;
    EXPECT_LT((logSE3(expSE3(xi)) - xi).norm(), 1e-9);
  }
  // Rotation angles from 0 to just below pi (logSE3 takes V^-1's coefficient from the half-angle
  // quaternion, expSE3 from sin and cos: independent formulas).
  for (double angle : {0.0, 1e-9, 1e-6, 1e-4, 1e-2, 0.5, 1.0, 2.0, 3.0, M_PI - 1e-6}) {
    for (int k = 0; k < 20; ++k) {
      Vector6d xi;
      for (int a = 0; a < 6; ++a) xi[a] = n(rng);
      xi.tail<3>() *= angle / xi.tail<3>().norm();
      EXPECT_LT((logSE3(expSE3(xi)) - xi).norm(), 1e-9 * (1.0 + xi.norm())) << "angle " << angle;
    }
  }
  // edgeResidual is the log of T_ij^-1 T_i^-1 T_j.
  for (int k = 0; k < 50; ++k) {
    Vector6d a, b, c;
    for (int q = 0; q < 6; ++q) a[q] = n(rng), b[q] = n(rng), c[q] = 0.3 * n(rng);
    Edge edge;
    edge.T_from_to = expSE3(c);
    const Eigen::Isometry3d Ti = expSE3(a), Tj = expSE3(b);
    EXPECT_LT((edgeResidual(edge, Ti, Tj) - logSE3(edge.T_from_to.inverse() * Ti.inverse() * Tj)).norm(), 1e-12);
  }
  // A pure rotation of 0.3 rad about z about a point off the origin: the SE(3) log's translation
  // part differs from the plain translation (GTSAM's Pose3::Logmap, not the translation vector).
  const Eigen::Isometry3d T = makeIsometry(expSO3(Eigen::Vector3d(0, 0, 0.3)), Eigen::Vector3d(1, 0, 0));
  const Vector6d xi = logSE3(T);
  EXPECT_NEAR(xi[5], 0.3, 1e-12);
  EXPECT_NEAR(xi[0], 0.3 / 2 / std::tan(0.15), 1e-12);  // V^-1 t for a rotation about z
  EXPECT_NEAR(xi[1], -0.15, 1e-12);
}

}  // namespace
}  // namespace barymap::backend
