// Front end: PCL's kd-tree searched without its per-query overhead.
#pragma once

#include <barymap/frontend/scan_source.hpp>

#include <pcl/search/kdtree.h>

#include <memory>
#include <vector>

namespace barymap::frontend::detail {

// The tree pcl::KdTreeFLANN builds (FLANN's single kd-tree of the finite points' x, y, z, 15 points
// a leaf), searched by FLANN's own search, so the neighbours are pcl's to the bit. pcl's
// nearestKSearch opens an OpenMP region and allocates four times for every query, more than a
// single-point search costs; this one does neither. Handed to PCL's registrations as their search.
class FlannKdTree : public pcl::search::KdTree<PointT> {
 public:
  using Ptr = std::shared_ptr<FlannKdTree>;

  FlannKdTree();
  ~FlannKdTree() override;

  void setInputCloud(const PointCloudConstPtr& cloud, const pcl::IndicesConstPtr& indices = {}) override;
  int nearestKSearch(const PointT& point, int k, pcl::Indices& k_indices,
                     std::vector<float>& k_sqr_distances) const override;
  int radiusSearch(const PointT& point, double radius, pcl::Indices& k_indices, std::vector<float>& k_sqr_distances,
                   unsigned int max_nn = 0) const override;

 private:
  struct Index;                   // FLANN's tree, kept out of this header
  std::vector<float> xyz_;        // the finite points, three floats each
  std::vector<int> cloud_index_;  // the cloud's index of each
  std::unique_ptr<Index> index_;
};

}  // namespace barymap::frontend::detail
