// Back end: the pose graph, a value type of nodes and relative-pose edges.
//
// Conventions used throughout barymap:
//  * A node's pose is T_world_node (node frame -> world frame).
//  * An edge from node i to node j measures T_i_j = T_world_i^-1 * T_world_j.
//  * Information matrices are 6x6 in g2o order: translation block first, then rotation.
//    The residual they weigh is r = Log(T_i_j^-1 * T_world_i^-1 * T_world_j) written as
//    [u; omega] (the SE(3) logarithm, translation part first), so 0.5 * r^T * info * r is the
//    GTSAM convention of the objective (Logmap rotation residual).
#pragma once

#include <barymap/backend/old_names.hpp>

#include <Eigen/Core>
#include <Eigen/Geometry>

#include <cstdint>
#include <string>
#include <unordered_map>
#include <vector>

namespace barymap::backend {

using Matrix6d = Eigen::Matrix<double, 6, 6>;
using Vector6d = Eigen::Matrix<double, 6, 1>;

enum class EdgeKind { Odometry, Loop, Imu, Wheel, Other };

const char* toString(EdgeKind kind);

struct Node {
  std::int64_t id = 0;  // the caller's id (need not be contiguous)
  Eigen::Isometry3d T_world_node = Eigen::Isometry3d::Identity();
};

struct Edge {
  int from = 0;  // node index (not id)
  int to = 0;    // node index (not id)
  Eigen::Isometry3d T_from_to = Eigen::Isometry3d::Identity();
  Matrix6d information = Matrix6d::Identity();
  EdgeKind kind = EdgeKind::Odometry;

  // One variance for the whole transform (paper, section 3.3): 6 / trace(information), which is
  // sigma^2 exactly when the information is isotropic, I / sigma^2.
  double scalarVariance() const;
};

// A GNSS fix of one node's antenna, already in a local ENU frame (io/gnss_io converts geodetic
// fixes). The back end fuses them as unary constraints (gnss.hpp).
struct GnssFix {
  int node = 0;                                   // node index
  Eigen::Vector3d enu = Eigen::Vector3d::Zero();  // metres in the local ENU frame
  double sigma_h = 1.0, sigma_v = 1.0;            // metres
  bool has_altitude = true;
};

// Information matrix of an edge with one variance sigma^2 for every component.
Matrix6d isotropicInformation(double sigma2);

class PoseGraph {
 public:
  // Adds a node; throws std::invalid_argument on a duplicate id or a non-finite pose.
  int addNode(std::int64_t id, const Eigen::Isometry3d& T_world_node);
  // Adds an edge between existing ids; throws std::invalid_argument on an unknown id, a
  // self-loop, a non-finite transform or an information matrix that is not symmetric positive
  // definite (repair it first, see repairInformation()).
  int addEdge(std::int64_t from_id, std::int64_t to_id, const Eigen::Isometry3d& T_from_to, const Matrix6d& information,
              EdgeKind kind = EdgeKind::Odometry);

  // Room for this many nodes and edges, so that adding them copies nothing.
  void reserve(size_t nodes, size_t edges);

  const std::vector<Node>& nodes() const { return nodes_; }
  const std::vector<Edge>& edges() const { return edges_; }
  std::vector<Node>& mutableNodes() { return nodes_; }
  int numNodes() const { return static_cast<int>(nodes_.size()); }
  int numEdges() const { return static_cast<int>(edges_.size()); }
  bool hasId(std::int64_t id) const { return index_.count(id) != 0; }
  // Throws std::out_of_range naming the id when it is unknown.
  int indexOf(std::int64_t id) const;

  // Poses of all nodes, by index.
  std::vector<Eigen::Isometry3d> poses() const;
  void setPoses(const std::vector<Eigen::Isometry3d>& T_world_nodes);

 private:
  std::vector<Node> nodes_;
  std::vector<Edge> edges_;
  std::unordered_map<std::int64_t, int> index_;
};

// Result of checking that a graph can be solved from a given anchor.
struct GraphCheck {
  bool ok = true;
  std::string message;                        // empty when ok
  std::vector<std::int64_t> unreachable_ids;  // nodes not connected to the anchor
};

// Checks the graph is non-empty and connected to the anchor (by index).
GraphCheck checkGraph(const PoseGraph& graph, int anchor_index);

// Makes an information matrix usable: symmetrises it, and where it is not positive definite
// (or is badly conditioned) replaces it by the nearest symmetric positive-definite matrix, with
// eigenvalues clamped to at least `min_relative_eigenvalue` times the largest one. Returns true
// when anything was changed. Throws std::invalid_argument when the matrix is unusable (non-finite
// or without any positive eigenvalue).
bool repairInformation(Matrix6d& information, double min_relative_eigenvalue = 1e-12);

}  // namespace barymap::backend

// The old names (old_names.hpp).
namespace barymap {
using Edge BARYMAP_OLD_NAME(Edge) = backend::Edge;
using EdgeKind BARYMAP_OLD_NAME(EdgeKind) = backend::EdgeKind;
using GnssFix BARYMAP_OLD_NAME(GnssFix) = backend::GnssFix;
using GraphCheck BARYMAP_OLD_NAME(GraphCheck) = backend::GraphCheck;
using Matrix6d BARYMAP_OLD_NAME(Matrix6d) = backend::Matrix6d;
using Node BARYMAP_OLD_NAME(Node) = backend::Node;
using PoseGraph BARYMAP_OLD_NAME(PoseGraph) = backend::PoseGraph;
using Vector6d BARYMAP_OLD_NAME(Vector6d) = backend::Vector6d;
using backend::checkGraph;
using backend::isotropicInformation;
using backend::repairInformation;
using backend::toString;
}  // namespace barymap
