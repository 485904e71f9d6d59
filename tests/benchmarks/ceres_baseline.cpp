// Benchmark: the Ceres baseline (kept in its own translation unit: Ceres headers are heavy).
#include "ceres_baseline.hpp"

#include <ceres/ceres.h>

#include <barymap/backend/timing.hpp>

namespace barymap::bench {

using namespace barymap::backend;

namespace {
struct RelativePoseError {
  RelativePoseError(const Eigen::Isometry3d& T_ab, const Matrix6d& information)
      : t_ab(T_ab.translation()), q_ab(T_ab.linear()) {
    Eigen::LLT<Matrix6d> llt(information);
    sqrt_information = llt.matrixL().transpose();
  }
  template <typename T>
  bool operator()(const T* pa, const T* qa, const T* pb, const T* qb, T* residual) const {
    Eigen::Map<const Eigen::Matrix<T, 3, 1>> p_a(pa), p_b(pb);
    Eigen::Map<const Eigen::Quaternion<T>> q_a(qa), q_b(qb);
    const Eigen::Quaternion<T> q_a_inv = q_a.conjugate();
    const Eigen::Quaternion<T> q_ab_est = q_a_inv * q_b;
    const Eigen::Matrix<T, 3, 1> p_ab_est = q_a_inv * (p_b - p_a);
    const Eigen::Quaternion<T> dq = q_ab.template cast<T>() * q_ab_est.conjugate();
    Eigen::Map<Eigen::Matrix<T, 6, 1>> r(residual);
    r.template head<3>() = p_ab_est - t_ab.template cast<T>();
    r.template tail<3>() = T(2.0) * dq.vec();
    r.applyOnTheLeft(sqrt_information.template cast<T>());
    return true;
  }
  Eigen::Vector3d t_ab;
  Eigen::Quaterniond q_ab;
  Matrix6d sqrt_information;
};
}  // namespace

CeresOutcome solveWithCeres(const PoseGraph& graph, int anchor_index) {
  const barymap::backend::Stopwatch watch;
  const int n = graph.numNodes();
  std::vector<Eigen::Vector3d> p(n);
  std::vector<Eigen::Quaterniond> q(n);
  for (int i = 0; i < n; ++i) {
    p[i] = graph.nodes()[i].T_world_node.translation();
    q[i] = Eigen::Quaterniond(graph.nodes()[i].T_world_node.linear());
  }
  ceres::Problem problem;
  ceres::Manifold* quaternion_manifold = new ceres::EigenQuaternionManifold;
  for (const Edge& e : graph.edges()) {
    auto* cost = new ceres::AutoDiffCostFunction<RelativePoseError, 6, 3, 4, 3, 4>(
        new RelativePoseError(e.T_from_to, e.information));
    problem.AddResidualBlock(cost, nullptr, p[e.from].data(), q[e.from].coeffs().data(), p[e.to].data(),
                             q[e.to].coeffs().data());
    problem.SetManifold(q[e.from].coeffs().data(), quaternion_manifold);
    problem.SetManifold(q[e.to].coeffs().data(), quaternion_manifold);
  }
  problem.SetParameterBlockConstant(p[anchor_index].data());
  problem.SetParameterBlockConstant(q[anchor_index].coeffs().data());
  ceres::Solver::Options options;
  options.linear_solver_type = ceres::SPARSE_NORMAL_CHOLESKY;
  options.max_num_iterations = 200;
  options.num_threads = 2;
  ceres::Solver::Summary summary;
  ceres::Solve(options, &problem, &summary);
  CeresOutcome out;
  out.T_world_node.resize(n);
  for (int i = 0; i < n; ++i) {
    out.T_world_node[i] = Eigen::Isometry3d::Identity();
    out.T_world_node[i].linear() = q[i].normalized().toRotationMatrix();
    out.T_world_node[i].translation() = p[i];
  }
  out.iterations = static_cast<int>(summary.iterations.size());
  out.converged = summary.termination_type == ceres::CONVERGENCE;
  out.seconds = watch.elapsed();
  return out;
}

}  // namespace barymap::bench
