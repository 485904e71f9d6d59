// I/O: g2o/TORO round trips, every malformed input, atomic writes.
#include <barymap/io/atomic_file.hpp>
#include <barymap/io/graph_io.hpp>
#include <barymap/sim/pose_graph_sim.hpp>

#include <gtest/gtest.h>
#include <Eigen/Cholesky>

#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <random>

#include "../support/scratch.hpp"

namespace barymap::io {

using namespace barymap::backend;
namespace {

namespace fs = std::filesystem;

class GraphIo : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = barymap::test::scratchDir() /
           ("barymap_io_" + std::string(::testing::UnitTest::GetInstance()->current_test_info()->name()));
    fs::remove_all(dir_);
    fs::create_directories(dir_);
  }
  void TearDown() override { fs::remove_all(dir_); }
  std::string write(const std::string& name, const std::string& text) {
    const std::string path = (dir_ / name).string();
    std::ofstream(path) << text;
    return path;
  }
  // The message of the ParseError readGraph throws on `text`.
  std::string errorOf(const std::string& text) {
    const std::string path = write("bad.g2o", text);
    try {
      readGraph(path);
    } catch (const ParseError& e) {
      return e.what();
    }
    return "no error";
  }
  fs::path dir_;
};

const char* kVertex0 = "VERTEX_SE3:QUAT 0 0 0 0 0 0 0 1\n";
const char* kVertex1 = "VERTEX_SE3:QUAT 1 1 0 0 0 0 0 1\n";
const char* kInfo = " 1 0 0 0 0 0 1 0 0 0 0 1 0 0 0 1 0 0 1 0 1\n";

TEST_F(GraphIo, G2oRoundTripKeepsFullPrecisionIdsAndInformation) {
  sim::PoseGraphSimOptions o;
  o.num_poses = 100;
  o.sigma_rotation = 0.01;
  o.sigma_translation = 0.03;
  PoseGraph g;
  const auto sim = sim::simulatePoseGraph(o);
  for (const Node& n : sim.graph.nodes()) g.addNode(7 * n.id + 5, n.T_world_node);
  for (const Edge& e : sim.graph.edges()) {
    Matrix6d info = e.information;
    info(0, 4) = info(4, 0) = 0.125;  // an off-diagonal entry must survive
    g.addEdge(7 * e.from + 5, 7 * e.to + 5, e.T_from_to, info);
  }
  for (GraphFormat format : {GraphFormat::G2o, GraphFormat::Toro}) {
    const std::string path = (dir_ / (format == GraphFormat::G2o ? "a.g2o" : "a.graph")).string();
    writeGraph(path, g, format);
    const LoadedGraph back = readGraph(path);
    EXPECT_EQ(back.format, format);
    ASSERT_EQ(back.graph.numNodes(), g.numNodes());
    ASSERT_EQ(back.graph.numEdges(), g.numEdges());
    EXPECT_TRUE(back.warnings.empty());
    for (int k = 0; k < g.numNodes(); ++k) {
      EXPECT_EQ(back.graph.nodes()[k].id, g.nodes()[k].id);
      EXPECT_LT((back.graph.nodes()[k].T_world_node.matrix() - g.nodes()[k].T_world_node.matrix()).norm(),
                1e-13);  // a few ULPs through quaternions or Euler angles; float32 would be 1e-7
    }
    for (int k = 0; k < g.numEdges(); ++k) {
      EXPECT_EQ(back.graph.edges()[k].from, g.edges()[k].from);
      EXPECT_LT((back.graph.edges()[k].T_from_to.matrix() - g.edges()[k].T_from_to.matrix()).norm(),
                1e-13);  // a few ULPs through quaternions or Euler angles; float32 would be 1e-7
      EXPECT_EQ(back.graph.edges()[k].information, g.edges()[k].information);
    }
  }
}

TEST_F(GraphIo, ToroEdgeWithoutInformationGetsIdentity) {
  const std::string path =
      write("t.graph", "VERTEX3 0 0 0 0 0 0 0\nVERTEX3 4 1 0 0 0 0 0.5\nEDGE3 0 4 1 0 0 0 0 0.5\n");
  const LoadedGraph g = readGraph(path);
  EXPECT_EQ(g.format, GraphFormat::Toro);
  ASSERT_EQ(g.graph.numEdges(), 1);
  EXPECT_EQ(g.graph.edges()[0].information, Matrix6d::Identity());
  EXPECT_NEAR(Eigen::AngleAxisd(g.graph.nodes()[1].T_world_node.linear()).angle(), 0.5, 1e-15);
}

// Fields apart by tabs and runs of spaces, lines ending in CR LF (a file from Windows), blank
// lines and comments: the same graph.
TEST_F(GraphIo, AnyWhiteSpaceSeparatesFields) {
  const LoadedGraph g = readGraph(write("w.g2o",
                                        "# a comment\r\n\r\nVERTEX_SE3:QUAT\t0  0 0 0 0 0 0 1\r\n"
                                        "  VERTEX_SE3:QUAT 7 2.5\t0 0 0 0 0 1 \t\r\n"
                                        "EDGE_SE3:QUAT 0\t7 2.5 0 0 0 0 0 1 4 0 0 0 0 0 4 0 0 0 0 4 0 0 0 "
                                        "1 0 0 1 0 1\r\n"));
  ASSERT_EQ(g.graph.numNodes(), 2);
  ASSERT_EQ(g.graph.numEdges(), 1);
  EXPECT_EQ(g.graph.nodes()[1].id, 7);
  EXPECT_EQ(g.graph.nodes()[1].T_world_node.translation().x(), 2.5);
  EXPECT_EQ(g.graph.edges()[0].information(0, 0), 4.0);
  EXPECT_EQ(g.graph.edges()[0].information(5, 5), 1.0);
}

TEST_F(GraphIo, MalformedInputNamesFileAndLine) {
  EXPECT_NE(errorOf(std::string(kVertex0) + "VERTEX_SE3:QUAT 1 1 0 0\n").find("bad.g2o:2:"), std::string::npos);
  EXPECT_NE(errorOf(std::string(kVertex0) + "VERTEX_SE3:QUAT 1 1 0 0\n").find("truncated"), std::string::npos);
  EXPECT_NE(errorOf(std::string(kVertex0) + "VERTEX_SE3:QUAT 1 nan 0 0 0 0 0 1\n").find("non-finite"),
            std::string::npos);
  EXPECT_NE(errorOf(std::string(kVertex0) + "VERTEX_SE3:QUAT 1 1 0 0 0 0 0 inf\n").find(":2:"), std::string::npos);
  EXPECT_NE(errorOf(std::string(kVertex0) + "VERTEX_SE3:QUAT 1 1 0 x 0 0 0 1\n").find("'x'"), std::string::npos);
  EXPECT_NE(errorOf(std::string(kVertex0) + kVertex1 + "EDGE_SE3:QUAT 0 1 1 0 0 0 0 0 1 1 0 0\n").find(":3:"),
            std::string::npos);
}

// Every decimal form strtod reads gives strtod's double (the same rounding); what it refuses,
// or reads as infinite, is refused with the line.
TEST_F(GraphIo, NumbersReadAsStrtodReadsThem) {
  std::vector<std::string> tokens = {"2.5",
                                     "+2.5",
                                     "-0.125",
                                     "1e-3",
                                     "1E+3",
                                     ".5",
                                     "5.",
                                     "-0",
                                     "0.1",
                                     "7",
                                     "+7",
                                     "9.99e8",
                                     "123456789.123456789",
                                     "2.2250738585072014e-308",
                                     "0.30000000000000004"};
  std::mt19937 rng(3);
  std::uniform_real_distribution<double> mantissa(-1.0, 1.0);
  std::uniform_int_distribution<int> exponent(-40, 25);
  char buf[40];
  for (int k = 0; k < 200; ++k) {
    std::snprintf(buf, sizeof buf, k % 2 ? "%.17g" : "%.9e", std::ldexp(mantissa(rng), exponent(rng)));
    tokens.push_back(buf);
  }
  for (const std::string& t : tokens) {
    SCOPED_TRACE(t);
    const LoadedGraph g = readGraph(write("n.g2o", "VERTEX_SE3:QUAT +3 " + t + " 0 0 0 0 0 1\n"));
    EXPECT_EQ(g.graph.nodes()[0].id, 3);
    EXPECT_EQ(g.graph.nodes()[0].T_world_node.translation().x(), std::strtod(t.c_str(), nullptr)) << t;
  }
  for (const char* bad : {"+-1", "--1", "1.0x", "+", "1e", "0x1p3"})
    EXPECT_NE(errorOf(std::string("VERTEX_SE3:QUAT 0 ") + bad + " 0 0 0 0 0 1\n").find(":1: expected a number"),
              std::string::npos)
        << bad;
  EXPECT_NE(errorOf("VERTEX_SE3:QUAT 0 1e400 0 0 0 0 0 1\n").find(":1: non-finite value '1e400'"), std::string::npos);
  // Finite but far beyond any map: refused with its size (not an overflowed norm).
  EXPECT_NE(errorOf("VERTEX_SE3:QUAT 0 1e300 0 0 0 0 0 1\n").find("a translation of 1e+300 m"), std::string::npos);
  EXPECT_NE(errorOf("VERTEX_SE3:QUAT 1.5 0 0 0 0 0 0 1\n").find(":1: expected an integer"), std::string::npos);
}

TEST_F(GraphIo, StructuralErrorsAreRejectedWithTheLine) {
  EXPECT_NE(errorOf(std::string(kVertex0) + kVertex0).find("bad.g2o:2: duplicate vertex id 0"), std::string::npos);
  EXPECT_NE(errorOf(std::string(kVertex0) + "EDGE_SE3:QUAT 0 5 1 0 0 0 0 0 1" + kInfo)
                .find(":2: edge refers to unknown vertex id 5"),
            std::string::npos);
  EXPECT_NE(errorOf(std::string(kVertex0) + "EDGE_SE3:QUAT 0 0 1 0 0 0 0 0 1" + kInfo).find(":2: self-loop"),
            std::string::npos);
  EXPECT_NE(errorOf("# only a comment\n").find("no vertices"), std::string::npos);
  EXPECT_NE(errorOf("").find("no vertices"), std::string::npos);
  EXPECT_NE(errorOf("VERTEX_SE2 0 0 0 0\n").find(":1: unsupported record 'VERTEX_SE2'"), std::string::npos);
}

TEST_F(GraphIo, QuaternionsSlightlyOffAreNormalisedAndFarOffRejected) {
  const std::string path = write("q.g2o", std::string(kVertex0) + "VERTEX_SE3:QUAT 1 1 0 0 0 0 0 1.01\n");
  const LoadedGraph g = readGraph(path);
  EXPECT_EQ(g.normalised_quaternions, 1);
  ASSERT_EQ(g.warnings.size(), 1u);
  EXPECT_NE(g.warnings[0].find("q.g2o:2:"), std::string::npos);
  EXPECT_NEAR(g.graph.nodes()[1].T_world_node.linear().determinant(), 1.0, 1e-14);
  EXPECT_NE(errorOf(std::string(kVertex0) + "VERTEX_SE3:QUAT 1 1 0 0 0 0 0 2\n").find("too far from 1"),
            std::string::npos);
  EXPECT_NE(errorOf(std::string(kVertex0) + "VERTEX_SE3:QUAT 1 1 0 0 0 0 0 0\n").find("too far from 1"),
            std::string::npos);
}

TEST_F(GraphIo, IndefiniteInformationIsRepairedWithAWarningAndZeroIsRejected) {
  const std::string path =
      write("i.g2o", std::string(kVertex0) + kVertex1 +
                         "EDGE_SE3:QUAT 0 1 1 0 0 0 0 0 1 1 2 0 0 0 0 1 0 0 0 0 1 0 0 0 1 0 0 1 0 1\n");
  const LoadedGraph g = readGraph(path);
  EXPECT_EQ(g.repaired_information, 1);
  EXPECT_EQ(g.graph.edges()[0].information.llt().info(), Eigen::Success);
  EXPECT_NE(errorOf(std::string(kVertex0) + kVertex1 +
                    "EDGE_SE3:QUAT 0 1 1 0 0 0 0 0 1 0 0 0 0 0 0 0 0 0 0 0 0 0 0 0 0 0 0 0 0 0\n")
                .find(":3: unusable information"),
            std::string::npos);
}

TEST_F(GraphIo, MissingFileIsAClearError) {
  EXPECT_THROW(
      {
        try {
          readGraph((dir_ / "nope.g2o").string());
        } catch (const std::runtime_error& e) {
          EXPECT_NE(std::string(e.what()).find("nope.g2o"), std::string::npos);
          EXPECT_NE(std::string(e.what()).find("No such file or directory"), std::string::npos) << e.what();
          throw;
        }
      },
      std::runtime_error);
}

TEST_F(GraphIo, AtomicWriteLeavesTheOldFileOnFailureAndNoTemporaries) {
  const std::string path = write("keep.txt", "old contents\n");
  EXPECT_THROW(writeFileAtomically(path,
                                   [](std::ostream& os) {
                                     os << "half a file";
                                     throw std::runtime_error("interrupted");
                                   }),
               std::runtime_error);
  std::ifstream in(path);
  std::string line;
  std::getline(in, line);
  EXPECT_EQ(line, "old contents");
  EXPECT_EQ(std::distance(fs::directory_iterator(dir_), fs::directory_iterator()), 1);
  EXPECT_THROW(writeFileAtomically((dir_ / "missing" / "x.txt").string(), [](std::ostream& os) { os << 1; }),
               std::runtime_error);
}

}  // namespace
}  // namespace barymap::io
