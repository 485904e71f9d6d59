// I/O: g2o and TORO 3D pose graphs.
#include <barymap/io/atomic_file.hpp>
#include <barymap/io/graph_io.hpp>

#include <barymap/backend/se3.hpp>

#include "text_parse.hpp"

#include <charconv>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <sstream>

namespace barymap::io {

using namespace barymap::backend;

using detail::Location;

Eigen::Matrix3d rotationFromRollPitchYaw(double roll, double pitch, double yaw) {
  return (Eigen::AngleAxisd(yaw, Eigen::Vector3d::UnitZ()) * Eigen::AngleAxisd(pitch, Eigen::Vector3d::UnitY()) *
          Eigen::AngleAxisd(roll, Eigen::Vector3d::UnitX()))
      .toRotationMatrix();
}

Eigen::Vector3d rollPitchYawFromRotation(const Eigen::Matrix3d& R) {
  const double pitch = std::atan2(-R(2, 0), std::hypot(R(0, 0), R(1, 0)));
  const double yaw = std::atan2(R(1, 0), R(0, 0));
  const double roll = std::atan2(R(2, 1), R(2, 2));
  return Eigen::Vector3d(roll, pitch, yaw);
}

GraphFormat formatForPath(const std::string& path) {
  auto ends = [&](const char* s) {
    const std::string suffix(s);
    return path.size() >= suffix.size() && path.compare(path.size() - suffix.size(), suffix.size(), suffix) == 0;
  };
  return ends(".graph") || ends(".toro") ? GraphFormat::Toro : GraphFormat::G2o;
}

namespace {

struct PendingEdge {
  int line = 0;  // of the file being read (a Location per edge would copy its path)
  std::int64_t from = 0, to = 0;
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  Matrix6d info = Matrix6d::Identity();
};

Matrix6d readInformation(const std::vector<std::string_view>& tok, size_t first, const Location& where) {
  Matrix6d info;
  size_t k = first;
  for (int r = 0; r < 6; ++r)
    for (int c = r; c < 6; ++c) {
      info(r, c) = info(c, r) = detail::toDouble(tok[k++], where, "an information entry");
    }
  return info;
}

// The records of a graph file as read that wait for the rest: edges that name a vertex not read
// yet (rare: most files give their vertices first).
struct GraphRecords {
  std::vector<PendingEdge> edges;
  bool saw_g2o = false, saw_toro = false;
  Location fix_where;
};

// A vertex into the graph, checked by it (a new id, a finite pose).
void addVertex(std::int64_t id, const Eigen::Isometry3d& T, const Location& where, LoadedGraph& out) {
  try {
    out.graph.addNode(id, T);
  } catch (const std::invalid_argument& err) {
    throw ParseError(where.prefix() + err.what());
  }
}

// An edge checked (known vertices, no self-loop, a usable information matrix) into the graph.
void addEdge(PendingEdge& e, const std::string& path, LoadedGraph& out) {
  const Location where{path, e.line};
  for (std::int64_t id : {e.from, e.to})
    if (!out.graph.hasId(id))
      throw ParseError(where.prefix() + "edge refers to unknown vertex id " + std::to_string(id));
  if (e.from == e.to) throw ParseError(where.prefix() + "self-loop on vertex " + std::to_string(e.from));
  try {
    if (repairInformation(e.info)) {
      ++out.repaired_information;
      out.warnings.push_back(where.prefix() +
                             "information matrix not symmetric positive definite; replaced by "
                             "the nearest positive-definite matrix");
    }
  } catch (const std::invalid_argument& err) {
    throw ParseError(where.prefix() + "unusable information matrix: " + err.what());
  }
  try {
    out.graph.addEdge(e.from, e.to, e.T, e.info, EdgeKind::Other);
  } catch (const std::invalid_argument& err) {
    throw ParseError(where.prefix() + err.what());
  }
}

void g2oVertex(const std::vector<std::string_view>& tok, const Location& where, GraphRecords& r, LoadedGraph& out) {
  detail::expectFields(tok, 8, where);
  r.saw_g2o = true;
  const std::int64_t id = detail::toInt(tok[1], where, "the vertex id");
  double v[7];
  for (int k = 0; k < 7; ++k) v[k] = detail::toDouble(tok[2 + k], where, "a pose value");
  const Eigen::Matrix3d R =
      detail::rotationFromQuaternion(v[3], v[4], v[5], v[6], where, out.warnings, &out.normalised_quaternions);
  addVertex(id, makeIsometry(R, Eigen::Vector3d(v[0], v[1], v[2])), where, out);
}

void toroVertex(const std::vector<std::string_view>& tok, const Location& where, GraphRecords& r, LoadedGraph& out) {
  detail::expectFields(tok, 7, where);
  r.saw_toro = true;
  const std::int64_t id = detail::toInt(tok[1], where, "the vertex id");
  double v[6];
  for (int k = 0; k < 6; ++k) v[k] = detail::toDouble(tok[2 + k], where, "a pose value");
  addVertex(id, makeIsometry(rotationFromRollPitchYaw(v[3], v[4], v[5]), Eigen::Vector3d(v[0], v[1], v[2])), where,
            out);
}

// An edge into the graph when its vertices are there, else kept for the end of the file.
void keepEdge(PendingEdge& e, const std::string& path, GraphRecords& r, LoadedGraph& out) {
  if (out.graph.hasId(e.from) && out.graph.hasId(e.to))
    addEdge(e, path, out);
  else
    r.edges.push_back(e);
}

PendingEdge edgeEnds(const std::vector<std::string_view>& tok, const Location& where) {
  PendingEdge e;
  e.line = where.line;
  e.from = detail::toInt(tok[1], where, "the first vertex id");
  e.to = detail::toInt(tok[2], where, "the second vertex id");
  return e;
}

void g2oEdge(const std::vector<std::string_view>& tok, const Location& where, GraphRecords& r, LoadedGraph& out) {
  detail::expectFields(tok, 2 + 7 + 21, where);
  r.saw_g2o = true;
  PendingEdge e = edgeEnds(tok, where);
  double v[7];
  for (int k = 0; k < 7; ++k) v[k] = detail::toDouble(tok[3 + k], where, "a transform value");
  e.T = makeIsometry(
      detail::rotationFromQuaternion(v[3], v[4], v[5], v[6], where, out.warnings, &out.normalised_quaternions),
      Eigen::Vector3d(v[0], v[1], v[2]));
  e.info = readInformation(tok, 10, where);
  keepEdge(e, where.file, r, out);
}

void toroEdge(const std::vector<std::string_view>& tok, const Location& where, GraphRecords& r, LoadedGraph& out) {
  if (tok.size() - 1 != 8 && tok.size() - 1 != 8 + 21) {
    throw ParseError(where.prefix() + "EDGE3 needs 8 fields (or 29 with information), found " +
                     std::to_string(tok.size() - 1));
  }
  r.saw_toro = true;
  PendingEdge e = edgeEnds(tok, where);
  double v[6];
  for (int k = 0; k < 6; ++k) v[k] = detail::toDouble(tok[3 + k], where, "a transform value");
  e.T = makeIsometry(rotationFromRollPitchYaw(v[3], v[4], v[5]), Eigen::Vector3d(v[0], v[1], v[2]));
  if (tok.size() - 1 == 29) e.info = readInformation(tok, 9, where);
  keepEdge(e, where.file, r, out);
}

// Lines that start with VERTEX and EDGE, counted in a first pass over the file (from the page
// cache), so that the graph is reserved once: growing, it would copy its edges and touch twice
// their memory. Leaves `in` at the start (a file, not a pipe).
struct RecordCount {
  size_t vertices = 0, edges = 0;
};
RecordCount countRecords(std::istream& in) {
  RecordCount count;
  std::vector<char> block(1 << 16);
  std::string start;  // the line's first characters, across blocks
  bool at_line_start = true;
  while (in) {
    in.read(block.data(), static_cast<std::streamsize>(block.size()));
    for (std::streamsize i = 0, n = in.gcount(); i < n; ++i) {
      const char c = block[static_cast<size_t>(i)];
      if (c == '\n') {
        at_line_start = true;
        start.clear();
        continue;
      }
      if (!at_line_start) continue;
      start.push_back(c);
      if (start.size() == 4) {
        if (start == "EDGE") ++count.edges;
        if (start == "VERT") ++count.vertices;
        at_line_start = false;
      }
    }
  }
  in.clear();
  in.seekg(0);
  return count;
}

GraphRecords readRecords(std::istream& in, const std::string& path, LoadedGraph& out) {
  GraphRecords r;
  std::string line;
  Location where{path, 0};
  while (std::getline(in, line)) {
    ++where.line;
    const auto tok = detail::tokenize(line);
    if (tok.empty() || tok[0][0] == '#') continue;
    const std::string_view tag = tok[0];
    if (tag == "VERTEX_SE3:QUAT") {
      g2oVertex(tok, where, r, out);
    } else if (tag == "VERTEX3") {
      toroVertex(tok, where, r, out);
    } else if (tag == "EDGE_SE3:QUAT") {
      g2oEdge(tok, where, r, out);
    } else if (tag == "EDGE3") {
      toroEdge(tok, where, r, out);
    } else if (tag == "FIX") {
      detail::expectFields(tok, 1, where, false);
      out.fixed_id = detail::toInt(tok[1], where, "the fixed vertex id");
      r.fix_where = where;
    } else {
      throw ParseError(where.prefix() + "unsupported record '" + std::string(tag) +
                       "' (barymap reads 3D graphs: VERTEX_SE3:QUAT, EDGE_SE3:QUAT, VERTEX3, "
                       "EDGE3, FIX)");
    }
  }
  if (in.bad()) throw std::runtime_error("error reading '" + path + "'");
  return r;
}

}  // namespace

LoadedGraph readGraph(const std::string& path) {
  std::ifstream in(path);
  if (!in) throw detail::cannotOpen("graph", path);
  LoadedGraph out;
  std::error_code error;
  if (std::filesystem::is_regular_file(path, error)) {  // a pipe is read once
    const RecordCount count = countRecords(in);
    out.graph.reserve(count.vertices, count.edges);
  }
  GraphRecords r = readRecords(in, path, out);
  if (out.graph.numNodes() == 0) throw ParseError(path + ": no vertices found (an empty graph cannot be optimised)");
  out.format = r.saw_toro && !r.saw_g2o ? GraphFormat::Toro : GraphFormat::G2o;
  if (out.fixed_id && !out.graph.hasId(*out.fixed_id))
    throw ParseError(r.fix_where.prefix() + "FIX names unknown vertex id " + std::to_string(*out.fixed_id));
  for (PendingEdge& e : r.edges) addEdge(e, path, out);
  return out;
}

void writeGraph(const std::string& path, const PoseGraph& graph, GraphFormat format) {
  writeFileAtomically(path, [&](std::ostream& os) {
    // The shortest text that reads back as the same double.
    char buf[64];
    auto num = [&](double v) {
      buf[0] = ' ';
      const auto end = std::to_chars(buf + 1, buf + sizeof buf, v).ptr;
      os.write(buf, end - buf);
    };
    for (const Node& n : graph.nodes()) {
      const Eigen::Vector3d t = n.T_world_node.translation();
      if (format == GraphFormat::G2o) {
        const Eigen::Quaterniond q(n.T_world_node.linear());
        os << "VERTEX_SE3:QUAT " << n.id;
        for (double v : {t.x(), t.y(), t.z(), q.x(), q.y(), q.z(), q.w()}) num(v);
      } else {
        const Eigen::Vector3d rpy = rollPitchYawFromRotation(n.T_world_node.linear());
        os << "VERTEX3 " << n.id;
        for (double v : {t.x(), t.y(), t.z(), rpy.x(), rpy.y(), rpy.z()}) num(v);
      }
      os << '\n';
    }
    for (const Edge& e : graph.edges()) {
      const Eigen::Vector3d t = e.T_from_to.translation();
      os << (format == GraphFormat::G2o ? "EDGE_SE3:QUAT " : "EDGE3 ") << graph.nodes()[e.from].id << ' '
         << graph.nodes()[e.to].id;
      if (format == GraphFormat::G2o) {
        const Eigen::Quaterniond q(e.T_from_to.linear());
        for (double v : {t.x(), t.y(), t.z(), q.x(), q.y(), q.z(), q.w()}) num(v);
      } else {
        const Eigen::Vector3d rpy = rollPitchYawFromRotation(e.T_from_to.linear());
        for (double v : {t.x(), t.y(), t.z(), rpy.x(), rpy.y(), rpy.z()}) num(v);
      }
      for (int r = 0; r < 6; ++r)
        for (int c = r; c < 6; ++c) num(e.information(r, c));
      os << '\n';
    }
  });
}

}  // namespace barymap::io
