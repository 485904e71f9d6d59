// Back end: pose graph construction and validation.
#include <barymap/backend/pose_graph.hpp>

#include <cstdio>

#include <Eigen/Cholesky>
#include <Eigen/Eigenvalues>

#include <cmath>
#include <sstream>
#include <stdexcept>

namespace barymap::backend {

const char* toString(EdgeKind kind) {
  switch (kind) {
    case EdgeKind::Odometry: return "odometry";
    case EdgeKind::Loop: return "loop";
    case EdgeKind::Imu: return "imu";
    case EdgeKind::Wheel: return "wheel";
    case EdgeKind::Other: return "other";
  }
  return "other";
}

double Edge::scalarVariance() const { return 6.0 / information.trace(); }

Matrix6d isotropicInformation(double sigma2) {
  if (!(sigma2 > 0.0) || !std::isfinite(sigma2))
    throw std::invalid_argument("isotropicInformation: variance must be positive and finite");
  return Matrix6d::Identity() / sigma2;
}

namespace {
bool finite(const Eigen::Isometry3d& T) { return T.matrix().allFinite(); }
// Translations beyond a million kilometres are input errors; they would also overflow the
// solvers' squared terms (|t|^2 times an information of 1e12 stays far inside double range).
constexpr double kMaxTranslation = 1e9;
std::string tooFar(double metres) {
  char text[96];
  std::snprintf(text, sizeof text, "a translation of %.3g m (at most %.0e m)", metres, kMaxTranslation);
  return text;
}
}  // namespace

void PoseGraph::reserve(size_t nodes, size_t edges) {
  nodes_.reserve(nodes);
  edges_.reserve(edges);
  index_.reserve(nodes);
}

int PoseGraph::addNode(std::int64_t id, const Eigen::Isometry3d& T_world_node) {
  if (index_.count(id)) throw std::invalid_argument("duplicate vertex id " + std::to_string(id));
  if (!finite(T_world_node)) throw std::invalid_argument("vertex " + std::to_string(id) + " has a non-finite pose");
  if (T_world_node.translation().norm() > kMaxTranslation)
    throw std::invalid_argument("vertex " + std::to_string(id) + " has " +
                                tooFar(T_world_node.translation().stableNorm()));
  const int index = static_cast<int>(nodes_.size());
  index_.emplace(id, index);
  nodes_.push_back({id, T_world_node});
  return index;
}

int PoseGraph::indexOf(std::int64_t id) const {
  const auto it = index_.find(id);
  if (it == index_.end()) throw std::out_of_range("unknown vertex id " + std::to_string(id));
  return it->second;
}

int PoseGraph::addEdge(std::int64_t from_id, std::int64_t to_id, const Eigen::Isometry3d& T_from_to,
                       const Matrix6d& information, EdgeKind kind) {
  const auto from = index_.find(from_id), to = index_.find(to_id);
  if (from == index_.end()) throw std::invalid_argument("edge refers to unknown vertex id " + std::to_string(from_id));
  if (to == index_.end()) throw std::invalid_argument("edge refers to unknown vertex id " + std::to_string(to_id));
  if (from_id == to_id) throw std::invalid_argument("self-loop edge on vertex " + std::to_string(from_id));
  if (!finite(T_from_to) || !information.allFinite())
    throw std::invalid_argument("edge " + std::to_string(from_id) + "-" + std::to_string(to_id) +
                                " has non-finite values");
  if (T_from_to.translation().norm() > kMaxTranslation)
    throw std::invalid_argument("edge " + std::to_string(from_id) + "-" + std::to_string(to_id) + " has " +
                                tooFar(T_from_to.translation().stableNorm()));
  if ((information - information.transpose()).cwiseAbs().maxCoeff() > 1e-9 * information.cwiseAbs().maxCoeff() ||
      information.llt().info() != Eigen::Success)
    throw std::invalid_argument("edge " + std::to_string(from_id) + "-" + std::to_string(to_id) +
                                " has an information matrix that is not symmetric positive definite");
  const int index = static_cast<int>(edges_.size());
  edges_.push_back({from->second, to->second, T_from_to, information, kind});
  return index;
}

std::vector<Eigen::Isometry3d> PoseGraph::poses() const {
  std::vector<Eigen::Isometry3d> out;
  out.reserve(nodes_.size());
  for (const Node& n : nodes_) out.push_back(n.T_world_node);
  return out;
}

void PoseGraph::setPoses(const std::vector<Eigen::Isometry3d>& T_world_nodes) {
  if (T_world_nodes.size() != nodes_.size()) throw std::invalid_argument("setPoses: one pose per node expected");
  for (size_t i = 0; i < nodes_.size(); ++i) nodes_[i].T_world_node = T_world_nodes[i];
}

GraphCheck checkGraph(const PoseGraph& graph, int anchor_index) {
  GraphCheck check;
  if (graph.numNodes() == 0) {
    check.ok = false;
    check.message = "the graph is empty (no vertices)";
    return check;
  }
  if (graph.numEdges() == 0 && graph.numNodes() > 1) {
    check.ok = false;
    check.message =
        "the graph has no edges: " + std::to_string(graph.numNodes()) + " vertices and nothing that relates them";
    for (int i = 0; i < graph.numNodes(); ++i)
      if (i != anchor_index) check.unreachable_ids.push_back(graph.nodes()[i].id);
    return check;
  }
  // Breadth-first search from the anchor over the adjacency in compressed rows.
  const int n = graph.numNodes();
  std::vector<int> start(n + 1, 0), neighbours(2 * graph.edges().size());
  for (const Edge& e : graph.edges()) ++start[e.from + 1], ++start[e.to + 1];
  for (int i = 0; i < n; ++i) start[i + 1] += start[i];
  std::vector<int> fill(start.begin(), start.end() - 1);
  for (const Edge& e : graph.edges()) neighbours[fill[e.from]++] = e.to, neighbours[fill[e.to]++] = e.from;
  std::vector<char> seen(n, 0);
  std::vector<int> queue;
  queue.reserve(n);
  queue.push_back(anchor_index);
  seen[anchor_index] = 1;
  for (size_t head = 0; head < queue.size(); ++head) {
    const int i = queue[head];
    for (int k = start[i]; k < start[i + 1]; ++k)
      if (!seen[neighbours[k]]) seen[neighbours[k]] = 1, queue.push_back(neighbours[k]);
  }
  for (int i = 0; i < graph.numNodes(); ++i)
    if (!seen[i]) check.unreachable_ids.push_back(graph.nodes()[i].id);
  if (!check.unreachable_ids.empty()) {
    check.ok = false;
    std::ostringstream msg;
    msg << "the graph is not connected: " << check.unreachable_ids.size()
        << " vertices are unreachable from the anchor (id " << graph.nodes()[anchor_index].id << "), e.g. ids";
    for (size_t k = 0; k < std::min<size_t>(10, check.unreachable_ids.size()); ++k)
      msg << ' ' << check.unreachable_ids[k];
    if (check.unreachable_ids.size() > 10) msg << " ...";
    check.message = msg.str();
  }
  return check;
}

bool repairInformation(Matrix6d& information, double min_relative_eigenvalue) {
  if (!information.allFinite()) throw std::invalid_argument("information matrix is not finite");
  const Matrix6d sym = 0.5 * (information + information.transpose());
  bool changed = (sym - information).cwiseAbs().maxCoeff() > 0.0;
  // The common case without the eigen decomposition (a sixth of a large graph's parse): if
  // sym - floor' I is positive definite for floor' = min_relative_eigenvalue tr(sym) >= the floor
  // below (lambda_max <= tr then), no eigenvalue is clamped and the result is sym.
  if (sym.trace() > 0.0 &&
      Eigen::LLT<Matrix6d>(sym - min_relative_eigenvalue * sym.trace() * Matrix6d::Identity()).info() ==
          Eigen::Success) {
    information = sym;
    return changed;
  }
  Eigen::SelfAdjointEigenSolver<Matrix6d> eig(sym);
  Vector6d lambda = eig.eigenvalues();
  const double max_eigen = lambda.maxCoeff();
  if (!(max_eigen > 0.0)) throw std::invalid_argument("information matrix has no positive eigenvalue");
  const double floor = min_relative_eigenvalue * max_eigen;
  if (lambda.minCoeff() < floor) {
    lambda = lambda.cwiseMax(floor);
    information = eig.eigenvectors() * lambda.asDiagonal() * eig.eigenvectors().transpose();
    information = 0.5 * (information + information.transpose());
    return true;
  }
  information = sym;
  return changed;
}

}  // namespace barymap::backend
