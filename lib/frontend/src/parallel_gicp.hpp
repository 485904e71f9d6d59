// Front end: PCL's generalized ICP (Segal, Haehnel and Thrun, 2009) with its per-point work on
// two threads.
#pragma once

#include <barymap/frontend/scan_source.hpp>

#include <pcl/registration/gicp.h>

#include <cstddef>
#include <functional>

namespace barymap::frontend::detail {

// Runs part(begin, end) over the first and the second half of [0, n), the second on the helper
// thread when `two` and n is large enough to be worth the hand-over (detail::runHalves).
void forHalves(bool two, std::size_t n, const std::function<void(std::size_t begin, std::size_t end)>& part);

// pcl::GeneralizedIterativeClosestPoint, the same iterations and BFGS in the same arithmetic, but
// the per-point work, each iteration's nearest-neighbour search and each cost and gradient the
// BFGS evaluates, is shared with the helper thread when two threads are allowed. Each point's
// share is written to its own slot and summed in point order, as PCL sums, so the result is
// PCL's to the bit on any number of threads.
class ParallelGicp : public pcl::GeneralizedIterativeClosestPoint<PointT, PointT> {
 public:
  void setTwoThreads(bool two) { two_threads_ = two; }

 protected:
  void computeTransformation(PointCloudSource& output, const Matrix4& guess) override;

 private:
  struct Cost;
  // PCL's estimateRigidTransformationBFGS with the shared cost: one BFGS solve over the
  // correspondences, from and into T.
  void estimate(const PointCloudSource& source, const pcl::Indices& source_indices, const PointCloudTarget& target,
                const pcl::Indices& target_indices, Matrix4& T);

  bool two_threads_ = false;
};

}  // namespace barymap::frontend::detail
