// Front end: PCL's GICP with its per-point work on two threads (see parallel_gicp.hpp).
#include "parallel_gicp.hpp"

#include "parallel.hpp"

#include <pcl/common/transforms.h>
#include <pcl/registration/bfgs.h>

#include <algorithm>
#include <cmath>
#include <vector>

namespace barymap::frontend::detail {

void forHalves(bool two, std::size_t n, const std::function<void(std::size_t begin, std::size_t end)>& part) {
  // Below a few hundred points handing half to the helper costs more than it saves.
  constexpr std::size_t kMinShared = 256;
  detail::runHalves(two && n >= kMinShared, [&](int half) { half == 0 ? part(0, n / 2) : part(n / 2, n); });
}

// The GICP cost (Segal et al., eq. 2), the mean of d^T M d over the correspondences with M the
// inverse of R C_source R^T + C_target, and its gradient in PCL's parameters (translation, then
// Z-Y-X Euler angles on top of the base transformation). Each point's d^T M d and M d are
// computed on two threads into their slots; the sums run in point order, in PCL's expressions.
struct ParallelGicp::Cost : BFGSDummyFunctor<double, 6> {
  const ParallelGicp& gicp;
  const PointCloudSource& source;
  const pcl::Indices& source_indices;
  const PointCloudTarget& target;
  const pcl::Indices& target_indices;
  std::vector<double> squared;          // d^T M d of each correspondence
  std::vector<Eigen::Vector3d> Md;      // M d of each
  std::vector<Eigen::Vector3d> p_base;  // each source point moved by the base transformation
  // The state the terms are of: PCL's line search asks for the cost, then the gradient, at the
  // same state, and the next direction starts where the last one ended.
  Vector6d terms_of;
  bool have_terms = false;

  Cost(const ParallelGicp& g, const PointCloudSource& s, const pcl::Indices& si, const PointCloudTarget& t,
       const pcl::Indices& ti)
      : gicp(g), source(s), source_indices(si), target(t), target_indices(ti), squared(si.size()), Md(si.size()) {
    const Matrix4 base = gicp.base_transformation_;
    p_base.reserve(si.size());
    for (const int i : si) {
      const Eigen::Vector4f p(base * source[static_cast<std::size_t>(i)].getVector4fMap());
      p_base.emplace_back(p[0], p[1], p[2]);
    }
  }

  void terms(const Vector6d& x) {
    if (have_terms && x == terms_of) return;
    terms_of = x;
    have_terms = true;
    Matrix4 T = gicp.base_transformation_;
    gicp.applyState(T, x);
    const std::size_t m = source_indices.size();
    forHalves(gicp.two_threads_, m, [&](std::size_t begin, std::size_t end) {
      for (std::size_t i = begin; i < end; ++i) {
        const auto p_source = source[static_cast<std::size_t>(source_indices[i])].getVector4fMap();
        const auto p_target = target[static_cast<std::size_t>(target_indices[i])].getVector4fMap();
        const Eigen::Vector4f moved(T * p_source);
        const Eigen::Vector3d d(moved[0] - p_target[0], moved[1] - p_target[1], moved[2] - p_target[2]);
        Md[i] = gicp.mahalanobis(static_cast<std::size_t>(source_indices[i])) * d;
        squared[i] = double(d.transpose() * Md[i]);
      }
    });
  }

  double mean() const {
    double f = 0;
    for (double s : squared) f += s;
    return f / static_cast<double>(squared.size());
  }

  void gradient(const Vector6d& x, Vector6d& g) const {
    g.setZero();
    Eigen::Matrix3d dCost_dR_T = Eigen::Matrix3d::Zero();
    const std::size_t m = source_indices.size();
    for (std::size_t i = 0; i < m; ++i) {
      g.head<3>() += Md[i];
      dCost_dR_T += p_base[i] * Md[i].transpose();
    }
    const int n = static_cast<int>(m);
    g.head<3>() *= double(2.0 / n);
    dCost_dR_T *= 2.0 / n;
    gicp.computeRDerivative(x, dCost_dR_T, g);
  }

  double operator()(const Vector6d& x) override {
    terms(x);
    return mean();
  }
  void df(const Vector6d& x, Vector6d& g) override {
    terms(x);
    gradient(x, g);
  }
  void fdf(const Vector6d& x, double& f, Vector6d& g) override {
    terms(x);
    f = mean();
    gradient(x, g);
  }
  BFGSSpace::Status checkGradient(const Vector6d& g) override {
    if (g.head<3>().norm() < gicp.translation_gradient_tolerance_ &&
        g.tail<3>().norm() < gicp.rotation_gradient_tolerance_)
      return BFGSSpace::Success;
    return BFGSSpace::Running;
  }
};

void ParallelGicp::estimate(const PointCloudSource& source, const pcl::Indices& source_indices,
                            const PointCloudTarget& target, const pcl::Indices& target_indices, Matrix4& T) {
  if (source_indices.size() < min_number_correspondences_)
    PCL_THROW_EXCEPTION(pcl::NotEnoughPointsException, "GICP needs at least " << min_number_correspondences_
                                                                              << " correspondences, has "
                                                                              << source_indices.size());
  // PCL's start: translation, then Z-Y-X Euler angles (the pitch's arcsine in double, as PCL's
  // unqualified asin computes it).
  Vector6d x;
  x << T(0, 3), T(1, 3), T(2, 3), std::atan2(T(2, 1), T(2, 2)), std::asin(-static_cast<double>(T(2, 0))),
      std::atan2(T(1, 0), T(0, 0));
  Cost cost(*this, source, source_indices, target, target_indices);
  BFGS<Cost> bfgs(cost);
  bfgs.parameters.sigma = 0.01;
  bfgs.parameters.rho = 0.01;
  bfgs.parameters.tau1 = 9;
  bfgs.parameters.tau2 = 0.05;
  bfgs.parameters.tau3 = 0.5;
  bfgs.parameters.order = 3;
  bfgs.minimizeInit(x);
  int inner = 0;
  BFGSSpace::Status status = BFGSSpace::Running;
  do {
    ++inner;
    status = bfgs.minimizeOneStep(x);
    if (status) break;
    status = bfgs.testGradient();
  } while (status == BFGSSpace::Running && inner < max_inner_iterations_);
  if (status != BFGSSpace::NoProgress && status != BFGSSpace::Success && inner != max_inner_iterations_)
    PCL_THROW_EXCEPTION(pcl::SolverDidntConvergeException, "GICP's BFGS did not converge");
  T.setIdentity();
  applyState(T, x);
}

// PCL 1.13's GeneralizedIterativeClosestPoint::computeTransformation with the loop over the source
// points split in two.
void ParallelGicp::computeTransformation(PointCloudSource& output, const Matrix4& guess) {
  initComputeReciprocal();
  const std::size_t n = indices_->size();
  mahalanobis_.resize(n, Eigen::Matrix3d::Identity());
  if (!target_covariances_ || target_covariances_->empty()) {
    target_covariances_.reset(new MatricesVector);
    computeCovariances<PointT>(target_, tree_, *target_covariances_);
  }
  if (!input_covariances_ || input_covariances_->empty()) {
    input_covariances_.reset(new MatricesVector);
    computeCovariances<PointT>(input_, tree_reciprocal_, *input_covariances_);
  }
  base_transformation_ = Matrix4::Identity();
  nr_iterations_ = 0;
  converged_ = false;
  const double max_d2 = corr_dist_threshold_ * corr_dist_threshold_;
  pcl::transformPointCloud(output, output, guess);
  std::vector<int> match(n);
  pcl::Indices source_indices, target_indices;
  while (!converged_) {
    // R of the current estimate, summed in PCL's order.
    Eigen::Matrix4d current = Eigen::Matrix4d::Zero();
    for (int r = 0; r < 4; ++r)
      for (int c = 0; c < 4; ++c)
        for (int k = 0; k < 4; ++k) current(r, c) += double(transformation_(r, k)) * double(guess(k, c));
    const Eigen::Matrix3d R = current.topLeftCorner<3, 3>();
    const Matrix4 T = transformation_;
    // Each source point's nearest target point within the correspondence distance, and the
    // inverse of the combined covariance R C_source R^T + C_target (Segal et al., eq. 2).
    forHalves(two_threads_, n, [&](std::size_t begin, std::size_t end) {
      pcl::Indices nearest(1);
      std::vector<float> d2(1);
      for (std::size_t i = begin; i < end; ++i) {
        PointT query = output[i];
        query.getVector4fMap() = T * query.getVector4fMap();
        match[i] = -1;
        if (tree_->nearestKSearch(query, 1, nearest, d2) == 1 && d2[0] < max_d2) {
          Eigen::Matrix3d combined = R * (*input_covariances_)[i] * R.transpose();
          combined += (*target_covariances_)[static_cast<std::size_t>(nearest[0])];
          mahalanobis_[i] = combined.inverse();
          match[i] = nearest[0];
        }
      }
    });
    source_indices.clear();
    target_indices.clear();
    for (std::size_t i = 0; i < n; ++i)
      if (match[i] >= 0) {
        source_indices.push_back(static_cast<int>(i));
        target_indices.push_back(match[i]);
      }
    previous_transformation_ = transformation_;
    double delta = 0.0;
    try {
      estimate(output, source_indices, *target_, target_indices, transformation_);
      // PCL's convergence test: the largest change of an entry, in units of the rotation and
      // translation epsilons.
      for (int r = 0; r < 4; ++r)
        for (int c = 0; c < 4; ++c) {
          const double scale = r < 3 && c < 3 ? 1.0 / rotation_epsilon_ : 1.0 / transformation_epsilon_;
          delta = std::max(delta, scale * std::abs(previous_transformation_(r, c) - transformation_(r, c)));
        }
    } catch (const pcl::PCLException&) {
      break;  // too few correspondences, or the BFGS failed: the previous estimate stands
    }
    ++nr_iterations_;
    if (nr_iterations_ >= max_iterations_ || delta < 1) {
      converged_ = true;
      previous_transformation_ = transformation_;
    }
  }
  final_transformation_ = previous_transformation_ * guess;
}

}  // namespace barymap::frontend::detail
