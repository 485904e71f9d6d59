// I/O: pose graphs in g2o 3D (VERTEX_SE3:QUAT, EDGE_SE3:QUAT) and TORO 3D (VERTEX3, EDGE3).
#pragma once

#include <barymap/backend/pose_graph.hpp>

#include <optional>
#include <stdexcept>
#include <string>
#include <vector>

namespace barymap::io {

// A malformed input: the message names the file and line ("file:line: what").
class ParseError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

enum class GraphFormat { G2o, Toro };

struct LoadedGraph {
  backend::PoseGraph graph;
  GraphFormat format = GraphFormat::G2o;
  std::optional<std::int64_t> fixed_id;  // a g2o FIX record, if any
  std::vector<std::string> warnings;     // "file:line: ..." repairs that were made
  int repaired_information = 0;          // information matrices made positive definite
  int normalised_quaternions = 0;        // quaternions noticeably off unit length
};

// Reads a g2o or TORO 3D file (recognised by its records, not its name). Vertex ids need not be
// contiguous or start at 0; records may come in any order. Rules:
//  * a malformed or truncated line, NaN or inf, an unknown record type, a duplicate vertex id, an
//    edge to an unknown vertex or a self-loop: ParseError naming file and line;
//  * a quaternion whose norm is off by more than 1e-6 is normalised with a warning, by more than
//    0.1 (or zero) it is rejected;
//  * an information matrix that is not symmetric positive definite is replaced by the nearest one
//    with eigenvalues at least 1e-12 of the largest (repairInformation), with a warning; one with
//    no positive eigenvalue is rejected;
//  * a TORO EDGE3 without information gets the identity.
// Throws std::runtime_error when the file cannot be opened.
LoadedGraph readGraph(const std::string& path);

// Writes all vertices and edges with full double precision (17 significant digits), completely
// or not at all (temporary file, then rename).
void writeGraph(const std::string& path, const backend::PoseGraph& graph, GraphFormat format);

// g2o unless the name ends in .graph or .toro.
GraphFormat formatForPath(const std::string& path);

// Euler angles of TORO (R = Rz(yaw) Ry(pitch) Rx(roll)).
Eigen::Matrix3d rotationFromRollPitchYaw(double roll, double pitch, double yaw);
Eigen::Vector3d rollPitchYawFromRotation(const Eigen::Matrix3d& R);

}  // namespace barymap::io
