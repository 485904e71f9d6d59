// MRPT interop (optional component barymap::mrpt, MRPT 2.5): poses and pose graphs between barymap
// and mrpt::poses / mrpt::graphs, so an MRPT application can hand its graph to the linear back end.
#pragma once

#include <barymap/backend/pose_graph.hpp>

#include <mrpt/graphs/CNetworkOfPoses.h>
#include <mrpt/poses/CPose3D.h>

namespace barymap::mrpt {

::mrpt::poses::CPose3D toMrpt(const Eigen::Isometry3d& T);
Eigen::Isometry3d fromMrpt(const ::mrpt::poses::CPose3D& pose);

// Information on barymap's residual Log(Z^-1 P) ([translation; rotation vector], pose_graph.hpp)
// as MRPT's, on the relative pose's [x y z yaw pitch roll], and back: the congruence with the
// Jacobian of MRPT's coordinates at the measurement Z (exact to first order, as both are used).
backend::Matrix6d informationToMrpt(const backend::Matrix6d& information, const Eigen::Isometry3d& Z);
backend::Matrix6d informationFromMrpt(const backend::Matrix6d& mrpt_information, const Eigen::Isometry3d& Z);

// Node ids are kept (MRPT's TNodeID), edges with their information; the root is the first node.
::mrpt::graphs::CNetworkOfPoses3DInf toMrpt(const backend::PoseGraph& graph);
backend::PoseGraph fromMrpt(const ::mrpt::graphs::CNetworkOfPoses3DInf& graph);
// A graph without information: every edge gets the identity (say so to whoever relies on it).
backend::PoseGraph fromMrpt(const ::mrpt::graphs::CNetworkOfPoses3D& graph);

}  // namespace barymap::mrpt
