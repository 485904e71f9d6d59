// Front end: PCL's kd-tree searched without its per-query overhead (see flann_kdtree.hpp).
#include "flann_kdtree.hpp"

#include <flann/algorithms/dist.h>
#include <flann/algorithms/kdtree_single_index.h>
#include <flann/util/result_set.h>

#include <algorithm>
#include <cmath>
#include <numeric>

namespace barymap::frontend::detail {

struct FlannKdTree::Index : flann::KDTreeSingleIndex<flann::L2_Simple<float>> {
  using KDTreeSingleIndex::KDTreeSingleIndex;
};

FlannKdTree::FlannKdTree() = default;
FlannKdTree::~FlannKdTree() = default;

void FlannKdTree::setInputCloud(const PointCloudConstPtr& cloud, const pcl::IndicesConstPtr& indices) {
  input_ = cloud;
  indices_ = indices;
  xyz_.clear();
  cloud_index_.clear();
  index_.reset();
  const auto add = [&](int i) {
    const PointT& p = (*cloud)[static_cast<std::size_t>(i)];
    if (!std::isfinite(p.x) || !std::isfinite(p.y) || !std::isfinite(p.z)) return;  // as pcl skips them
    xyz_.insert(xyz_.end(), {p.x, p.y, p.z});
    cloud_index_.push_back(i);
  };
  if (indices)
    for (const int i : *indices) add(i);
  else
    for (std::size_t i = 0; i < cloud->size(); ++i) add(static_cast<int>(i));
  if (cloud_index_.empty()) return;
  // pcl::KdTreeFLANN's parameters: one tree, at most 15 points a leaf.
  index_ = std::make_unique<Index>(flann::Matrix<float>(xyz_.data(), cloud_index_.size(), 3),
                                   flann::KDTreeSingleIndexParams(15));
  index_->buildIndex();
}

int FlannKdTree::nearestKSearch(const PointT& point, int k, pcl::Indices& k_indices,
                                std::vector<float>& k_sqr_distances) const {
  k = std::min<int>(k, static_cast<int>(cloud_index_.size()));
  k_indices.resize(static_cast<std::size_t>(std::max(k, 0)));
  k_sqr_distances.resize(k_indices.size());
  if (k <= 0) return 0;
  const float query[3] = {point.x, point.y, point.z};
  const flann::SearchParams exact(-1, 0.0f);  // pcl's: every leaf that can hold a nearer point
  thread_local std::vector<size_t> found;
  found.resize(static_cast<std::size_t>(k));
  if (k <= KNN_HEAP_THRESHOLD) {
    // The result set FLANN's knnSearch uses up to that many neighbours, kept per thread and k.
    thread_local std::unique_ptr<flann::KNNSimpleResultSet<float>> result;
    thread_local int result_k = 0;
    if (!result || result_k != k) result = std::make_unique<flann::KNNSimpleResultSet<float>>(k), result_k = k;
    result->clear();
    index_->findNeighbors(*result, query, exact);
    result->copy(found.data(), k_sqr_distances.data(), static_cast<size_t>(k), true);
  } else {
    flann::KNNResultSet2<float> result(static_cast<size_t>(k));  // and beyond it
    index_->findNeighbors(result, query, exact);
    result.copy(found.data(), k_sqr_distances.data(), static_cast<size_t>(k), true);
  }
  for (int i = 0; i < k; ++i) k_indices[i] = cloud_index_[found[i]];
  return k;
}

int FlannKdTree::radiusSearch(const PointT& point, double radius, pcl::Indices& k_indices,
                              std::vector<float>& k_sqr_distances, unsigned int max_nn) const {
  k_indices.clear();
  k_sqr_distances.clear();
  if (!index_) return 0;
  float query[3] = {point.x, point.y, point.z};  // FLANN's batch search takes a mutable matrix
  flann::SearchParams params(-1, 0.0f, sorted_results_);
  if (max_nn > 0) params.max_neighbors = static_cast<int>(max_nn);
  std::vector<std::vector<size_t>> found;
  std::vector<std::vector<float>> distances;
  index_->radiusSearch(flann::Matrix<float>(query, 1, 3), found, distances, static_cast<float>(radius * radius),
                       params);
  for (std::size_t i = 0; i < found[0].size(); ++i) k_indices.push_back(cloud_index_[found[0][i]]);
  k_sqr_distances = std::move(distances[0]);
  return static_cast<int>(k_indices.size());
}

}  // namespace barymap::frontend::detail
