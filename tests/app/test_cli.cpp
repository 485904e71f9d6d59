// App: `barymap optimize` and `barymap eval` end to end, as a user runs them.
#include <barymap/backend/pose_graph.hpp>
#include <barymap/io/graph_io.hpp>
#include <barymap/sim/pose_graph_sim.hpp>

#include <gtest/gtest.h>

#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <set>
#include <sstream>

#include "../support/scratch.hpp"

namespace {

namespace fs = std::filesystem;

struct CommandResult {
  int code;
  std::string output;  // stdout + stderr
};

std::string testName() { return ::testing::UnitTest::GetInstance()->current_test_info()->name(); }

CommandResult run(const std::string& args) {
  const fs::path out = barymap::test::scratchDir() / ("barymap_cli_out_" + testName() + ".txt");
  const std::string cmd = std::string(BARYMAP_EXE) + " " + args + " > " + out.string() + " 2>&1";
  const int status = std::system(cmd.c_str());
  std::ifstream in(out);
  std::stringstream ss;
  ss << in.rdbuf();
  return {WEXITSTATUS(status), ss.str()};
}

class Cli : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = barymap::test::scratchDir() / ("barymap_cli_" + testName());
    fs::remove_all(dir_);
    fs::create_directories(dir_);
  }
  void TearDown() override { fs::remove_all(dir_); }
  std::string path(const std::string& name) const { return (dir_ / name).string(); }
  fs::path dir_;
};

// The back-end commands start without the front end: `barymap` itself loads no PCL, MRPT or ROS
// library (those are barymap-mapping's, which map, map-chunk and merge are handed to).
TEST_F(Cli, TheToolLoadsTheFrontEndOnlyForTheMappingCommands) {
  const CommandResult ldd = [&] {
    const std::string cmd = "ldd " + std::string(BARYMAP_EXE) + " > " + path("ldd.txt") + " 2>&1";
    const int status = std::system(cmd.c_str());
    std::ifstream in(path("ldd.txt"));
    std::stringstream ss;
    ss << in.rdbuf();
    return CommandResult{WEXITSTATUS(status), ss.str()};
  }();
  ASSERT_EQ(ldd.code, 0) << ldd.output;
  EXPECT_NE(ldd.output.find("libbarymap_backend"), std::string::npos) << ldd.output;
  for (const char* library : {"libpcl", "libmrpt", "librosbag", "libvtk", "libbarymap_frontend"})
    EXPECT_EQ(ldd.output.find(library), std::string::npos) << library << " in\n" << ldd.output;
  // The mapping commands run, through the hand-over, with their own usage and exit codes.
  const CommandResult map = run("map");
  EXPECT_EQ(map.code, 2) << map.output;
  EXPECT_NE(map.output.find("usage: barymap map SCANS_DIR"), std::string::npos) << map.output;
  const CommandResult chunk = run("map-chunk --help");
  EXPECT_EQ(chunk.code, 0) << chunk.output;
  EXPECT_NE(chunk.output.find("usage: barymap map-chunk"), std::string::npos) << chunk.output;
}

// One thread (--threads 1, which replaces BARYMAP_THREADS=1) writes the graph two threads write,
// byte for byte: a graph large enough for the factorisation and the solves to split.
TEST_F(Cli, OneThreadWritesTheGraphTwoThreadsWrite) {
  barymap::sim::PoseGraphSimOptions o;
  o.num_poses = 6000;
  o.laps = 4;
  o.sigma_rotation = 0.01;
  o.sigma_translation = 0.05;
  barymap::io::writeGraph(path("in.g2o"), barymap::sim::simulatePoseGraph(o).graph, barymap::io::GraphFormat::G2o);
  for (const char* mode : {"linear --refine 2", "paper"}) {
    const CommandResult two = run("optimize " + path("in.g2o") + " -o " + path("two.g2o") + " --mode " + mode);
    ASSERT_EQ(two.code, 0) << two.output;
    const CommandResult one =
        run("optimize " + path("in.g2o") + " -o " + path("one.g2o") + " --threads 1 --mode " + mode);
    ASSERT_EQ(one.code, 0) << one.output;
    std::ifstream a(path("two.g2o")), b(path("one.g2o"));
    std::stringstream sa, sb;
    sa << a.rdbuf(), sb << b.rdbuf();
    EXPECT_GT(sa.str().size(), 100000u);
    EXPECT_EQ(sa.str(), sb.str()) << mode;
  }
}

TEST_F(Cli, OptimizeWritesGraphAndReportAndEvalMeasuresTheGain) {
  barymap::sim::PoseGraphSimOptions o;
  o.num_poses = 300;
  o.sigma_rotation = 0.01;
  o.sigma_translation = 0.05;
  auto sim = barymap::sim::simulatePoseGraph(o);
  barymap::io::writeGraph(path("in.g2o"), sim.graph, barymap::io::GraphFormat::G2o);
  barymap::backend::PoseGraph truth = sim.graph;
  truth.setPoses(sim.truth);
  barymap::io::writeGraph(path("truth.g2o"), truth, barymap::io::GraphFormat::G2o);

  const CommandResult opt =
      run("optimize " + path("in.g2o") + " -o " + path("out.g2o") + " --report " + path("r.json"));
  ASSERT_EQ(opt.code, 0) << opt.output;
  EXPECT_NE(opt.output.find("objective 0.5*chi2"), std::string::npos);
  EXPECT_NE(opt.output.find("stage 1"), std::string::npos);
  std::ifstream report(path("r.json"));
  std::stringstream ss;
  ss << report.rdbuf();
  for (const char* key : {"\"solve_seconds\"", "\"objective_before\"", "\"objective_after\"", "\"rho\"",
                          "\"mode\": \"linear\"", "\"nodes\": 300", "\"edges\"", "\"stages\""})
    EXPECT_NE(ss.str().find(key), std::string::npos) << key << "\n" << ss.str();
  // The vector code the solve ran (named beside timings).
  EXPECT_TRUE(ss.str().find("\"dense_kernels\": \"avx512\"") != std::string::npos ||
              ss.str().find("\"dense_kernels\": \"avx2\"") != std::string::npos ||
              ss.str().find("\"dense_kernels\": \"generic\"") != std::string::npos)
      << ss.str();

  const barymap::io::LoadedGraph out = barymap::io::readGraph(path("out.g2o"));
  EXPECT_EQ(out.graph.numNodes(), 300);
  EXPECT_EQ(out.graph.numEdges(), sim.graph.numEdges());

  const CommandResult before = run("eval " + path("in.g2o") + " " + path("truth.g2o"));
  const CommandResult after = run("eval " + path("out.g2o") + " " + path("truth.g2o"));
  ASSERT_EQ(after.code, 0) << after.output;
  auto ate = [](const std::string& text) {
    const auto at = text.find("ATE rmse: ");
    return at == std::string::npos ? -1.0 : std::atof(text.c_str() + at + 10);
  };
  EXPECT_GT(ate(before.output), 0.0);
  EXPECT_LT(ate(after.output), 0.2 * ate(before.output)) << before.output << after.output;
}

TEST_F(Cli, BadInputGivesAClearErrorAndNonZeroExit) {
  std::ofstream(path("bad.g2o")) << "VERTEX_SE3:QUAT 0 0 0 0 0 0 0 1\nVERTEX_SE3:QUAT 1 0 0\n";
  CommandResult r = run("optimize " + path("bad.g2o") + " -o " + path("o.g2o"));
  EXPECT_NE(r.code, 0);
  EXPECT_NE(r.output.find("bad.g2o:2:"), std::string::npos) << r.output;
  EXPECT_FALSE(fs::exists(path("o.g2o")));

  r = run("optimize " + path("missing.g2o") + " -o " + path("o.g2o"));
  EXPECT_NE(r.code, 0);
  EXPECT_NE(r.output.find("missing.g2o"), std::string::npos) << r.output;

  std::ofstream(path("split.g2o")) << "VERTEX_SE3:QUAT 0 0 0 0 0 0 0 1\nVERTEX_SE3:QUAT 1 0 0 0 0 0 0 1\n";
  r = run("optimize " + path("split.g2o") + " -o " + path("o.g2o"));
  EXPECT_NE(r.code, 0);
  EXPECT_NE(r.output.find("no edges"), std::string::npos) << r.output;

  r = run("optimize " + path("split.g2o") + " -o " + path("o.g2o") + " --mode fancy");
  EXPECT_EQ(r.code, 2);
  EXPECT_NE(r.output.find("unknown mode 'fancy'"), std::string::npos) << r.output;
  r = run("optimize " + path("split.g2o"));
  EXPECT_EQ(r.code, 2);
  r = run("optimize " + path("split.g2o") + " -o " + path("o.g2o") + " --anchor 77");
  EXPECT_EQ(r.code, 2);
  EXPECT_NE(r.output.find("77"), std::string::npos);

  // A --config that is not there, or is a folder, says which, before any scan is read.
  fs::create_directories(path("scans"));
  r = run("map " + path("scans") + " -o " + path("m") + " --config " + path("nothere.yaml"));
  EXPECT_EQ(r.code, 1);
  EXPECT_NE(r.output.find("nothere.yaml' does not exist"), std::string::npos) << r.output;
  r = run("map " + path("scans") + " -o " + path("m") + " --config " + path("scans"));
  EXPECT_EQ(r.code, 1);
  EXPECT_NE(r.output.find("scans' is a folder"), std::string::npos) << r.output;
}

TEST_F(Cli, GnssFusionPutsTheGraphInEnuAndWritesTheGeoreference) {
  CommandResult r = run("simulate-graph " + path("drive.g2o") + " --drive " + path("fixes.csv") + " --truth " +
                        path("truth.g2o") + " --seed 9");
  ASSERT_EQ(r.code, 0) << r.output;
  // One bad line (a non-positive sigma) and one unknown vertex: reported, skipped.
  { std::ofstream(path("fixes.csv"), std::ios::app) << "5,22.3,114.2,20,0,3\n999999,22.3,114.2,20,1.5,3\n"; }
  r = run("optimize " + path("drive.g2o") + " -o " + path("fused.g2o") + " --gnss " + path("fixes.csv") +
          " --gnss-origin 22.3364,114.2655,20 --utm --report " + path("g.json"));
  ASSERT_EQ(r.code, 0) << r.output;
  EXPECT_NE(r.output.find("unknown vertex id 999999"), std::string::npos) << r.output;
  EXPECT_NE(r.output.find("sigmas must be positive"), std::string::npos) << r.output;
  EXPECT_TRUE(fs::exists(path("georef.yaml")));
  EXPECT_TRUE(fs::exists(path("fused.g2o.utm.csv")));
  // ENU with no alignment: the output is in the ENU frame at the simulator's origin.
  const CommandResult fused = run("eval " + path("fused.g2o") + " " + path("truth.g2o") + " --no-align");
  const CommandResult unfused = run("eval " + path("drive.g2o") + " " + path("truth.g2o") + " --no-align");
  auto ate = [](const std::string& text) {
    const auto at = text.find("ATE rmse: ");
    return at == std::string::npos ? -1.0 : std::atof(text.c_str() + at + 10);
  };
  EXPECT_LT(ate(fused.output), 1.5) << fused.output;
  EXPECT_GT(ate(unfused.output), 20.0) << unfused.output;
  // Too few fixes: a warning and no GNSS.
  { std::ofstream(path("two.csv")) << "vertex,lat,lon,alt,sigma_h,sigma_v\n0,22.3,114.2,20,1.5,3\n"; }
  r = run("optimize " + path("drive.g2o") + " -o " + path("plain.g2o") + " --gnss " + path("two.csv"));
  EXPECT_EQ(r.code, 0) << r.output;
  EXPECT_NE(r.output.find("solving without GNSS"), std::string::npos) << r.output;
}

TEST_F(Cli, RejectOutliersKeepsAcceptedEdgesAndListsTheRest) {
  barymap::sim::PoseGraphSimOptions o;
  o.num_poses = 800;
  o.sigma_rotation = 0.005;
  o.sigma_translation = 0.03;
  const auto sim = barymap::sim::simulatePoseGraph(o);
  std::vector<int> false_edges;
  const barymap::backend::PoseGraph g = barymap::sim::injectFalseLoops(sim.graph, 0.1, 3, false_edges);
  ASSERT_GT(false_edges.size(), 5u);
  barymap::io::writeGraph(path("in.g2o"), g, barymap::io::GraphFormat::G2o);
  const CommandResult r =
      run("optimize " + path("in.g2o") + " -o " + path("out.g2o") + " --reject-outliers --report " + path("r.json"));
  ASSERT_EQ(r.code, 0) << r.output;
  EXPECT_NE(r.output.find("outlier rejection:"), std::string::npos) << r.output;
  const barymap::io::LoadedGraph out = barymap::io::readGraph(path("out.g2o"));
  const int dropped = g.numEdges() - out.graph.numEdges();
  EXPECT_GE(dropped, static_cast<int>(0.9 * false_edges.size()));
  EXPECT_LE(dropped, static_cast<int>(false_edges.size()) + g.numEdges() / 50);
  std::ifstream report(path("r.json"));
  std::stringstream ss;
  ss << report.rdbuf();
  EXPECT_NE(ss.str().find("\"rejected_edges\""), std::string::npos);
  EXPECT_NE(ss.str().find("\"reason\""), std::string::npos);
  // At most 10 % of the false loops survive (a pair that is also a true edge is not counted).
  std::set<std::pair<std::int64_t, std::int64_t>> true_pairs, false_pairs;
  for (const auto& e : sim.graph.edges()) true_pairs.insert({sim.graph.nodes()[e.from].id, sim.graph.nodes()[e.to].id});
  for (int e : false_edges) {
    const std::pair<std::int64_t, std::int64_t> key{g.nodes()[g.edges()[e].from].id, g.nodes()[g.edges()[e].to].id};
    if (!true_pairs.count(key)) false_pairs.insert(key);
  }
  int surviving = 0;
  for (const auto& oe : out.graph.edges())
    surviving += static_cast<int>(false_pairs.count({out.graph.nodes()[oe.from].id, out.graph.nodes()[oe.to].id}));
  EXPECT_LE(surviving, static_cast<int>(false_pairs.size()) / 10) << surviving << " of " << false_pairs.size();
}

TEST_F(Cli, SharedBenchmarkDefaultModeMeetsTheAccuracyBars) {
  const std::string dir = std::string(BARYMAP_SHARED_DIR) + "/data/posegraph";
  if (!fs::exists(dir + "/sphere2500.g2o")) GTEST_SKIP() << "shared pose graphs not found at " << dir;
  CommandResult r = run("optimize " + dir + "/sphere2500.g2o -o " + path("s.g2o") + " --report " + path("s.json"));
  ASSERT_EQ(r.code, 0) << r.output;
  const auto at = r.output.find(", after ");
  ASSERT_NE(at, std::string::npos);
  EXPECT_LE(std::atof(r.output.c_str() + at + 8), 1.10 * 675.70) << r.output;
  r = run("eval " + path("s.g2o") + " " + dir + "/sphere2500_groundtruth_poses.g2o");
  const auto ate = r.output.find("ATE rmse: ");
  ASSERT_NE(ate, std::string::npos);
  EXPECT_LE(std::atof(r.output.c_str() + ate + 10), 0.30) << r.output;
  r = run("optimize " + dir + "/parking-garage.g2o -o " + path("g.g2o"));
  const auto after = r.output.find(", after ");
  ASSERT_NE(after, std::string::npos);
  EXPECT_LE(std::atof(r.output.c_str() + after + 8), 1.10 * 0.634192) << r.output;
}

}  // namespace

namespace {

// A mistyped command, option, choice or configuration key is a short usage error (exit 2) that
// names it and suggests the nearest spelling, not a page of help.
TEST_F(Cli, UsageErrorsNameTheMistakeAndSuggestTheNearest) {
  struct Case {
    std::string args, expect;
  };
  const std::vector<Case> cases = {
      {"maps x", "unknown command 'maps' (did you mean map?)"},
      {"mpa x", "(did you mean map?)"},
      {"optimise x", "(did you mean optimize?)"},
      {"map x -o " + path("o") + " --qiet", "unknown option '--qiet' (did you mean --quiet?)"},
      {"map x -o " + path("o") + " --allow-degrade", "(did you mean --allow-degraded?)"},
      {"map x -o " + path("o") + " --set preprocess.voxl_size=1", "(did you mean preprocess.voxel_size?)"},
      {"eval a b --align sim", "--align sim: expected se3, sim3 or none (did you mean sim3?)"},
      {"simulate " + path("s") + " --scans -5", "option --scans must be an integer from 2 to"},
  };
  for (const Case& c : cases) {
    const CommandResult r = run(c.args);
    EXPECT_EQ(r.code, 2) << c.args << "\n" << r.output;
    EXPECT_NE(r.output.find(c.expect), std::string::npos) << c.args << "\n" << r.output;
    EXPECT_LT(std::count(r.output.begin(), r.output.end(), '\n'), 4) << "short, not the whole help\n" << r.output;
  }
  // No suggestion for a word that is nothing like a command.
  const CommandResult far = run("zebra");
  EXPECT_EQ(far.output.find("did you mean"), std::string::npos) << far.output;
  const CommandResult version = run("--version");
  EXPECT_EQ(version.code, 0);
  EXPECT_EQ(version.output.rfind("barymap ", 0), 0u) << version.output;
}

// eval --align: sim3 removes a scale that se3 cannot and prints it; none compares as is. Files of
// unequal length without ids or stamps are refused with what would make them comparable.
TEST_F(Cli, EvalAlignmentsAndUnequalLengths) {
  std::ofstream est(path("est.txt")), gt(path("gt.txt")), short_gt(path("short.txt"));
  for (std::ofstream* f : {&est, &gt, &short_gt}) f->precision(17);
  for (int k = 0; k < 40; ++k) {
    const double x = 5.0 * std::cos(0.15 * k), y = 3.0 * std::sin(0.15 * k), z = 0.1 * k;
    // KITTI rows: identity rotation; the estimate is the truth at half scale.
    gt << "1 0 0 " << x << " 0 1 0 " << y << " 0 0 1 " << z << "\n";
    est << "1 0 0 " << 0.5 * x << " 0 1 0 " << 0.5 * y << " 0 0 1 " << 0.5 * z << "\n";
    if (k < 39) short_gt << "1 0 0 " << x << " 0 1 0 " << y << " 0 0 1 " << z << "\n";
  }
  est.close(), gt.close(), short_gt.close();
  auto ate = [](const std::string& text) {
    const auto at = text.find("ATE rmse: ");
    return at == std::string::npos ? -1.0 : std::atof(text.c_str() + at + 10);
  };
  const CommandResult se3 = run("eval " + path("est.txt") + " " + path("gt.txt"));
  const CommandResult sim3 = run("eval " + path("est.txt") + " " + path("gt.txt") + " --align sim3");
  const CommandResult none = run("eval " + path("est.txt") + " " + path("gt.txt") + " --align none");
  ASSERT_EQ(sim3.code, 0) << sim3.output;
  EXPECT_GT(ate(se3.output), 1.0) << se3.output;
  EXPECT_LT(ate(sim3.output), 1e-6) << sim3.output;
  EXPECT_NE(sim3.output.find("scale 2.000000"), std::string::npos) << sim3.output;
  EXPECT_GE(ate(none.output), ate(se3.output)) << none.output;
  const CommandResult unequal = run("eval " + path("est.txt") + " " + path("short.txt"));
  EXPECT_EQ(unequal.code, 1);
  EXPECT_NE(unequal.output.find("40 poses"), std::string::npos) << unequal.output;
  EXPECT_NE(unequal.output.find("39"), std::string::npos) << unequal.output;
  EXPECT_NE(unequal.output.find("cannot be matched"), std::string::npos) << unequal.output;
}

}  // namespace
