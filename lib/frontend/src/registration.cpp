// Front end: registration with PCL (GICP by default; ICP, point-to-plane ICP and NDT selectable).
// GICP is a subclass of pcl::IterativeClosestPoint, so the default is still PCL ICP (PCL's GICP
// with its per-point work shared by two threads: parallel_gicp.hpp).
#include <barymap/frontend/preprocess.hpp>
#include <barymap/frontend/registration.hpp>

#include "flann_kdtree.hpp"
#include "parallel_gicp.hpp"

#include <pcl/features/normal_3d.h>
#include <pcl/registration/gicp.h>
#include <pcl/registration/icp.h>
#include <pcl/registration/icp_nl.h>
#include <pcl/registration/ndt.h>
#include <pcl/search/kdtree.h>

#include <Eigen/Eigenvalues>

#include <algorithm>
#include <cmath>

#include <stdexcept>
#include <type_traits>

namespace barymap::frontend {

namespace {
using NormalPoint = pcl::PointXYZINormal;
using NormalCloud = pcl::PointCloud<NormalPoint>;

NormalCloud::Ptr withNormals(const Cloud& cloud, int neighbors) {
  pcl::NormalEstimation<PointT, pcl::Normal> ne;
  pcl::PointCloud<pcl::Normal> normals;
  ne.setInputCloud(cloud.makeShared());
  ne.setSearchMethod(pcl::search::KdTree<PointT>::Ptr(new pcl::search::KdTree<PointT>));
  ne.setKSearch(neighbors);
  ne.compute(normals);
  NormalCloud::Ptr out(new NormalCloud);
  pcl::concatenateFields(cloud, normals, *out);
  NormalCloud::Ptr finite(new NormalCloud);
  for (const auto& p : *out)
    if (std::isfinite(p.normal_x)) finite->push_back(p);
  return finite;
}
}  // namespace

RegistrationCloud prepareCloud(const Cloud::Ptr& points, int neighbors) {
  RegistrationCloud out;
  out.points = points;
  out.covariances->resize(points->size());
  if (points->empty()) return out;
  detail::FlannKdTree tree;
  tree.setInputCloud(points);
  const int k = std::min<int>(neighbors, static_cast<int>(points->size()));
  std::vector<int> index(static_cast<size_t>(k));
  std::vector<float> dist2(static_cast<size_t>(k));
  Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> eig;
  for (size_t i = 0; i < points->size(); ++i) {
    tree.nearestKSearch((*points)[i], k, index, dist2);
    Eigen::Vector3d mean = Eigen::Vector3d::Zero();
    Eigen::Matrix3d second = Eigen::Matrix3d::Zero();
    for (int j : index) {
      const Eigen::Vector3d p = (*points)[static_cast<size_t>(j)].getVector3fMap().cast<double>();
      mean += p;
      second.noalias() += p * p.transpose();
    }
    mean /= k;
    const Eigen::Matrix3d cov = second / k - mean * mean.transpose();
    eig.computeDirect(cov);
    const Eigen::Matrix3d U = eig.eigenvectors();  // ascending eigenvalues: column 0 is the normal
    (*out.covariances)[i] = U * Eigen::Vector3d(0.001, 1.0, 1.0).asDiagonal() * U.transpose();
  }
  return out;
}

RegistrationCloud transformedCloud(const RegistrationCloud& cloud, const Eigen::Isometry3d& T) {
  RegistrationCloud out;
  out.points = transformed(*cloud.points, T);
  const Eigen::Matrix3d R = T.linear();
  out.covariances->reserve(cloud.covariances->size());
  for (const Eigen::Matrix3d& C : *cloud.covariances) out.covariances->push_back(R * C * R.transpose());
  return out;
}

RegistrationCloud subsampleCloud(const RegistrationCloud& cloud, int max_points) {
  const size_t n = cloud.points->size();
  if (static_cast<int>(n) <= max_points) return cloud;
  // Normal-space sampling (Rusinkiewicz and Levoy, 2001): equal shares from bins of the surface
  // normal's direction, so the few points that fix a direction (poles, walls along a road) are not
  // outvoted by the ground, whose ring pattern pulls towards zero motion.
  constexpr int kAzimuthBins = 8, kBins = 2 * kAzimuthBins + 1;
  std::vector<std::vector<size_t>> bins(kBins);
  const bool have_normals = cloud.covariances && cloud.covariances->size() == n;
  for (size_t i = 0; i < n; ++i) {
    int bin = 0;
    if (have_normals) {
      // The covariance is I - 0.999 n n^T: n is the column of (I - C) with the largest diagonal.
      const Eigen::Matrix3d M = Eigen::Matrix3d::Identity() - (*cloud.covariances)[i];
      int axis = 0;
      M.diagonal().maxCoeff(&axis);
      Eigen::Vector3d normal = M.col(axis).normalized();
      if (normal.z() < 0) normal = -normal;
      if (normal.z() < 0.9) {
        const double azimuth = std::atan2(normal.y(), normal.x()) + M_PI;  // 0 .. 2 pi
        const int a = std::min(kAzimuthBins - 1, static_cast<int>(azimuth / (2 * M_PI) * kAzimuthBins));
        bin = 1 + a + (normal.z() < 0.4 ? 0 : kAzimuthBins);
      }
    }
    bins[bin].push_back(i);
  }
  // Each bin gets an equal share; a bin with fewer points gives the rest to the others.
  std::vector<size_t> take(kBins, 0);
  size_t left = static_cast<size_t>(max_points);
  for (int open = kBins; left > 0 && open > 0;) {
    const size_t share = std::max<size_t>(1, left / open);
    open = 0;
    for (int b = 0; b < kBins && left > 0; ++b) {
      const size_t more = std::min({share, bins[b].size() - take[b], left});
      take[b] += more;
      left -= more;
      if (take[b] < bins[b].size()) ++open;
    }
  }
  std::vector<size_t> chosen;
  chosen.reserve(static_cast<size_t>(max_points));
  for (int b = 0; b < kBins; ++b) {
    const double stride = take[b] ? static_cast<double>(bins[b].size()) / take[b] : 0.0;
    for (size_t k = 0; k < take[b]; ++k) chosen.push_back(bins[b][static_cast<size_t>(k * stride)]);
  }
  std::sort(chosen.begin(), chosen.end());
  RegistrationCloud out;
  out.points->reserve(chosen.size());
  out.covariances->reserve(chosen.size());
  for (size_t i : chosen) {
    out.points->push_back((*cloud.points)[i]);
    if (have_normals) out.covariances->push_back((*cloud.covariances)[i]);
  }
  return out;
}

void appendCloud(RegistrationCloud& into, const RegistrationCloud& more) {
  *into.points += *more.points;
  into.covariances->insert(into.covariances->end(), more.covariances->begin(), more.covariances->end());
}

struct Registration::Impl {
  RegistrationConfig config;
  std::vector<double> stages;  // of the current align()
  Cloud::ConstPtr target;
  std::shared_ptr<Covariances> target_covariances;   // for the normals of the constraint below
  Eigen::Vector3d origin = Eigen::Vector3d::Zero();  // of the target's frame, in the caller's
  // One kd-tree of the target, built once per target and shared by PCL's correspondence search
  // and the fitness below (PCL would otherwise build its own copy, a large share of a run's
  // time). The source's tree is not needed when its covariances are
  // given, so an unbuilt one is handed to PCL then.
  detail::FlannKdTree::Ptr target_tree{new detail::FlannKdTree};
  pcl::search::KdTree<PointT>::Ptr no_source_tree{new pcl::search::KdTree<PointT>};
  detail::ParallelGicp gicp;
  bool two_threads = false;
  pcl::IterativeClosestPoint<PointT, PointT> icp;
  pcl::IterativeClosestPointWithNormals<NormalPoint, NormalPoint> plane;
  pcl::NormalDistributionsTransform<PointT, PointT> ndt;
  NormalCloud::Ptr target_normals;

  template <class Reg, class SourcePtr>
  Eigen::Matrix4f twoStage(Reg& reg, const SourcePtr& source, const Eigen::Matrix4f& guess, bool& converged,
                           const std::shared_ptr<Covariances>& source_covariances = {}) {
    std::remove_const_t<typename SourcePtr::element_type> aligned;
    reg.setInputSource(source);
    if constexpr (std::is_same_v<Reg, detail::ParallelGicp>) {
      if (source_covariances && source_covariances->size() == source->size()) {
        reg.setSourceCovariances(source_covariances);
        reg.setSearchMethodSource(no_source_tree, true);
      } else {
        reg.setSearchMethodSource(pcl::search::KdTree<PointT>::Ptr(new pcl::search::KdTree<PointT>), false);
      }
    }
    reg.setMaximumIterations(config.max_iterations);
    reg.setTransformationEpsilon(config.transformation_epsilon);
    Eigen::Matrix4f T = guess;
    for (double d : stages) {
      reg.setMaxCorrespondenceDistance(d);
      reg.align(aligned, T);
      T = reg.getFinalTransformation();
    }
    converged = reg.hasConverged();
    return T;
  }
};

Registration::Registration(const RegistrationConfig& config, int threads) : impl_(new Impl) {
  impl_->config = config;
  impl_->two_threads = threads > 1;
  impl_->gicp.setTwoThreads(impl_->two_threads);
  impl_->gicp.setCorrespondenceRandomness(config.covariance_neighbors);
  impl_->ndt.setResolution(static_cast<float>(config.ndt_resolution));
  impl_->ndt.setStepSize(config.ndt_step_size);
}

Registration::~Registration() = default;

void Registration::setTarget(const RegistrationCloud& target_cloud) {
  if (!target_cloud.points || target_cloud.points->size() < 10)
    throw std::invalid_argument("registration target has too few points");
  // The target is registered in a frame at its centroid: PCL's GICP parameterises rotation about
  // the origin, and hundreds of metres from it its BFGS line search makes no progress from a guess
  // a metre off and stops there, reporting convergence.
  Eigen::Vector3d centroid = Eigen::Vector3d::Zero();
  for (const PointT& p : *target_cloud.points) centroid += p.getVector3fMap().cast<double>();
  centroid /= static_cast<double>(target_cloud.points->size());
  impl_->origin = centroid;
  Cloud::Ptr local(new Cloud(*target_cloud.points));
  for (PointT& p : *local) p.getVector3fMap() = (p.getVector3fMap().cast<double>() - centroid).cast<float>();
  const Cloud::ConstPtr target = local;
  impl_->target = target;
  impl_->target_tree->setInputCloud(target);
  impl_->target_covariances = target_cloud.covariances && target_cloud.covariances->size() == target->size()
                                  ? target_cloud.covariances
                                  : nullptr;
  const RegistrationMethod m = impl_->config.method;
  if (m == RegistrationMethod::Gicp) {
    impl_->gicp.setInputTarget(target);
    impl_->gicp.setSearchMethodTarget(impl_->target_tree, true);
    if (target_cloud.covariances && target_cloud.covariances->size() == target->size())
      impl_->gicp.setTargetCovariances(target_cloud.covariances);
  } else if (m == RegistrationMethod::Icp) {
    impl_->icp.setInputTarget(target);
    impl_->icp.setSearchMethodTarget(impl_->target_tree, true);
  } else if (m == RegistrationMethod::Ndt)
    impl_->ndt.setInputTarget(target);
  else {
    impl_->target_normals = withNormals(*target, impl_->config.covariance_neighbors);
    impl_->plane.setInputTarget(impl_->target_normals);
  }
}

RegistrationResult Registration::align(const RegistrationCloud& source_cloud, const Eigen::Isometry3d& guess) {
  return align(source_cloud, guess, {impl_->config.max_correspondence_coarse, impl_->config.max_correspondence_fine});
}

RegistrationResult Registration::align(const RegistrationCloud& source_cloud, const Eigen::Isometry3d& guess,
                                       const std::vector<double>& stages) {
  if (!impl_->target) throw std::logic_error("Registration::align before setTarget");
  if (stages.empty()) throw std::invalid_argument("Registration::align without a correspondence distance");
  impl_->stages = stages;
  const Cloud::ConstPtr source = source_cloud.points;
  const Eigen::Translation3d to_local(-impl_->origin);
  const Eigen::Matrix4f g = (to_local * guess).matrix().cast<float>();
  RegistrationResult result;
  Eigen::Matrix4f T;
  const RegistrationMethod m = impl_->config.method;
  if (m == RegistrationMethod::Gicp)
    T = impl_->twoStage(impl_->gicp, source, g, result.converged, source_cloud.covariances);
  else if (m == RegistrationMethod::Icp)
    T = impl_->twoStage(impl_->icp, source, g, result.converged);
  else if (m == RegistrationMethod::Ndt)
    T = impl_->twoStage(impl_->ndt, source, g, result.converged);
  else
    T = impl_->twoStage(impl_->plane, withNormals(*source, impl_->config.covariance_neighbors), g, result.converged);
  result.T_target_source.matrix() = T.cast<double>();
  // Re-orthonormalise (float accumulation).
  const Eigen::Quaterniond q(result.T_target_source.linear());
  result.T_target_source.linear() = q.normalized().toRotationMatrix();
  // Fitness over the fine correspondence distance, with the reused target tree.
  const double max_d2 = impl_->config.max_correspondence_fine * impl_->config.max_correspondence_fine;
  // Each source point's nearest target point, on two threads into its own slot; then the sums in
  // point order, so the figures do not depend on the threads.
  const Eigen::Isometry3f moved = result.T_target_source.cast<float>();
  const size_t n = source->size();
  std::vector<int> nearest(n);
  std::vector<float> nearest_d2(n);
  detail::forHalves(impl_->two_threads, n, [&](size_t begin, size_t end) {
    std::vector<int> index(1);
    std::vector<float> dist2(1);
    for (size_t i = begin; i < end; ++i) {
      PointT q = (*source)[i];
      q.getVector3fMap() = moved * q.getVector3fMap();
      const bool found = impl_->target_tree->nearestKSearch(q, 1, index, dist2) == 1 && dist2[0] <= max_d2;
      nearest[i] = found ? index[0] : -1;
      nearest_d2[i] = found ? dist2[0] : 0.0f;
    }
  });
  double sum = 0.0;
  int inliers = 0;
  // The translation block of the point-to-plane Hessian, sum of n n^T over the matches: its
  // smallest eigenvalue counts the matches that fix the weakest direction.
  Eigen::Matrix3d H = Eigen::Matrix3d::Zero();
  const Covariances* normals = impl_->target_covariances.get();
  for (size_t i = 0; i < n; ++i) {
    if (nearest[i] < 0) continue;
    sum += nearest_d2[i];
    ++inliers;
    if (normals) H += Eigen::Matrix3d::Identity() - (*normals)[static_cast<size_t>(nearest[i])];
  }
  result.inlier_ratio = source->empty() ? 0.0 : static_cast<double>(inliers) / source->size();
  result.matches = inliers;
  result.fitness = inliers ? sum / inliers : std::numeric_limits<double>::infinity();
  if (normals && inliers > 0) {
    Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> eig(H);  // I - C = 0.999 n n^T
    result.weakest_direction = eig.eigenvectors().col(0);
    result.weakest_constraint = eig.eigenvalues()(0) / 0.999 / inliers;
    result.support = H / 0.999 / static_cast<double>(n);
  }
  result.T_target_source = to_local.inverse() * result.T_target_source;
  return result;
}

}  // namespace barymap::frontend
