// App: the cases of issue 12 that a user meets from the command line. Each ends in a clean error
// (naming what is wrong) or a correct result, never a crash, a NaN written or a half-written set.
#include <barymap/io/graph_io.hpp>
#include <barymap/io/trajectory_io.hpp>
#include <barymap/sim/pose_graph_sim.hpp>

#include <gtest/gtest.h>

#include <fcntl.h>
#include <sys/file.h>
#include <unistd.h>

#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <sstream>

#include "../support/scratch.hpp"

namespace {

namespace fs = std::filesystem;

struct CommandResult {
  int code;
  std::string output;  // stdout + stderr
};

std::string slurp(const fs::path& p) {
  std::ifstream in(p, std::ios::binary);
  return std::string((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
}

class Robustness : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = barymap::test::scratchDir() /
           ("barymap_robust_" + std::string(::testing::UnitTest::GetInstance()->current_test_info()->name()));
    fs::remove_all(dir_);
    fs::create_directories(dir_);
  }
  void TearDown() override { fs::remove_all(dir_); }
  std::string path(const std::string& name) const { return (dir_ / name).string(); }
  CommandResult run(const std::string& args) const {
    const std::string log = path("command.log");
    const int status = std::system((std::string(BARYMAP_EXE) + " " + args + " > " + log + " 2>&1").c_str());
    return {WEXITSTATUS(status), slurp(log)};
  }
  // A small simulated scan sequence: DIR/seq/scans, with times.txt beside the scans folder. Its
  // 12 scans are metres apart, so a map of it is degraded (exit code 3): the tests that map it
  // check the output folder, and pass --allow-degraded.
  std::string sequence() const {
    const std::string seq = path("seq");
    EXPECT_EQ(std::system((std::string(BARYMAP_EXE) + " simulate " + seq +
                           " --scans 12 --beams 8 --azimuth-res 1 > /dev/null 2>&1")
                              .c_str()),
              0);
    return seq;
  }
  fs::path dir_;
};

void writeText(const std::string& file, const std::string& text) { std::ofstream(file) << text; }

// A three-vertex chain in g2o; `t` is the second edge's x translation.
std::string chain(const std::string& t, const std::string& extra = "") {
  const std::string info = " 1 0 0 0 0 0 1 0 0 0 0 1 0 0 0 1 0 0 1 0 1";
  return "VERTEX_SE3:QUAT 0 0 0 0 0 0 0 1\nVERTEX_SE3:QUAT 1 1 0 0 0 0 0 1\nVERTEX_SE3:QUAT 2 2 0 0 0 0 0 1\n"
         "EDGE_SE3:QUAT 0 1 1 0 0 0 0 0 1" +
         info + "\nEDGE_SE3:QUAT 1 2 " + t + " 0 0 0 0 0 1" + info + "\n" + extra;
}

TEST_F(Robustness, GeodeticOriginOutOfRangeIsAUsageError) {
  ASSERT_EQ(run("simulate-graph " + path("g.g2o") + " --drive " + path("f.csv")).code, 0);
  for (const std::string origin : {"95,0,0", "-91,0,0", "0,181,0", "10,10,1e308"}) {
    const CommandResult r = run("optimize " + path("g.g2o") + " -o " + path("o.g2o") + " --gnss " + path("f.csv") +
                                " --gnss-origin " + origin);
    EXPECT_EQ(r.code, 2) << origin << "\n" << r.output;
    EXPECT_NE(r.output.find("--gnss-origin " + origin + ": "), std::string::npos) << r.output;
    EXPECT_FALSE(fs::exists(path("o.g2o")));
  }
}

TEST_F(Robustness, OutOfRangeMagnitudesAreNamedAndNothingNonFiniteIsWritten) {
  writeText(path("huge.g2o"), chain("1e154"));
  for (const std::string mode : {"linear", "paper"}) {
    const CommandResult r = run("optimize " + path("huge.g2o") + " -o " + path("o.g2o") + " --mode " + mode);
    EXPECT_EQ(r.code, 1) << r.output;
    EXPECT_NE(r.output.find("huge.g2o:5: edge 1-2 has a translation of 1e+154 m (at most 1e+09 m)"), std::string::npos)
        << r.output;
    EXPECT_FALSE(fs::exists(path("o.g2o")));
  }
  // Large but in range: the linear mode solves it; the paper mode's one-shot system is singular in
  // double precision, and says so, writing nothing.
  writeText(path("big.g2o"), chain("1e8"));
  const CommandResult linear = run("optimize " + path("big.g2o") + " -o " + path("o.g2o"));
  EXPECT_EQ(linear.code, 0) << linear.output;
  EXPECT_EQ(slurp(path("o.g2o")).find("nan"), std::string::npos);
  fs::remove(path("o.g2o"));
  const CommandResult paper = run("optimize " + path("big.g2o") + " -o " + path("o.g2o") + " --mode paper");
  if (paper.code != 0) {
    EXPECT_EQ(paper.code, 1);
    EXPECT_NE(paper.output.find("extreme magnitude"), std::string::npos) << paper.output;
    EXPECT_FALSE(fs::exists(path("o.g2o")));
  } else {
    EXPECT_EQ(slurp(path("o.g2o")).find("nan"), std::string::npos);
  }
}

TEST_F(Robustness, EvalOfCoordinatesTooLargeToAlignIsAnError) {
  std::string a, b;
  for (int k = 0; k < 5; ++k) {
    a += "1 0 0 " + std::string(k == 2 ? "-1e308" : std::to_string(k)) + " 0 1 0 0 0 0 1 0\n";
    b += "1 0 0 " + std::to_string(k) + " 0 1 0 0 0 0 1 0\n";
  }
  writeText(path("a.txt"), a);
  writeText(path("b.txt"), b);
  for (int repeat = 0; repeat < 3; ++repeat) {  // the same answer every time
    const CommandResult r = run("eval " + path("a.txt") + " " + path("b.txt"));
    EXPECT_EQ(r.code, 1) << r.output;
    EXPECT_NE(r.output.find("not finite"), std::string::npos) << r.output;
    EXPECT_EQ(run("eval " + path("a.txt") + " " + path("b.txt") + " --no-align").code, 1);
  }
}

TEST_F(Robustness, GnssVertexIdsAreIntegersAndFixNamesAKnownVertex) {
  writeText(path("g.g2o"), chain("1"));
  writeText(path("f.csv"), "vertex,lat,lon,alt,sigma_h,sigma_v\n1e300,22.3,114.2,20,1,1\n0,22.3,114.2,20,1,1\n");
  const CommandResult r = run("optimize " + path("g.g2o") + " -o " + path("o.g2o") + " --gnss " + path("f.csv"));
  EXPECT_EQ(r.code, 0) << r.output;
  EXPECT_NE(r.output.find("f.csv:2: vertex id must be an integer"), std::string::npos) << r.output;
  // FIX: an unknown id is an error at its line; a known one is the anchor.
  writeText(path("fix.g2o"), chain("1", "FIX 7\n"));
  const CommandResult bad = run("optimize " + path("fix.g2o") + " -o " + path("o.g2o"));
  EXPECT_EQ(bad.code, 1) << bad.output;
  EXPECT_NE(bad.output.find("fix.g2o:6: FIX names unknown vertex id 7"), std::string::npos) << bad.output;
  writeText(path("fix.g2o"), chain("1", "FIX 2\n"));
  const CommandResult good = run("optimize " + path("fix.g2o") + " -o " + path("o.g2o"));
  EXPECT_EQ(good.code, 0) << good.output;
  EXPECT_NE(good.output.find("anchor id 2"), std::string::npos) << good.output;
  const barymap::io::LoadedGraph out = barymap::io::readGraph(path("o.g2o"));
  EXPECT_NEAR(out.graph.nodes()[2].T_world_node.translation().x(), 2.0, 1e-12);  // kept
}

TEST_F(Robustness, IntegerOptionsOutOfRangeAndClashingOutputsAreUsageErrors) {
  const CommandResult poses = run("simulate-graph " + path("g.g2o") + " --poses 4294967298");
  EXPECT_EQ(poses.code, 2);
  EXPECT_NE(poses.output.find("option --poses must be an integer from 2 to 10000000, got '4294967298'"),
            std::string::npos)
      << poses.output;
  EXPECT_FALSE(fs::exists(path("g.g2o")));
  const CommandResult scans = run("simulate " + path("s") + " --scans -5");
  EXPECT_EQ(scans.code, 2);
  EXPECT_NE(scans.output.find("--scans"), std::string::npos) << scans.output;
  writeText(path("c.g2o"), chain("1"));
  const CommandResult same = run("optimize " + path("c.g2o") + " -o " + path("x.g2o") + " --report " + path("x.g2o"));
  EXPECT_EQ(same.code, 2) << same.output;
  EXPECT_NE(same.output.find("--report and -o name the same file"), std::string::npos) << same.output;
}

TEST_F(Robustness, ScanFolderLinksTrailingSlashAndOddNames) {
  const std::string seq = sequence();
  const fs::path scans = fs::path(seq) / "scans";
  // Links that loop (scan-named and not) and one that dangles; a corrupt scan whose name is not UTF-8.
  fs::create_symlink("b.txt", scans / "a.txt");
  fs::create_symlink("a.txt", scans / "b.txt");
  fs::create_symlink("zz_d.pcd", scans / "zz_c.pcd");
  fs::create_symlink("zz_c.pcd", scans / "zz_d.pcd");
  fs::create_symlink("nowhere.pcd", scans / "zz_x.pcd");
  fs::remove(scans / "000005.pcd");
  std::ofstream(scans / "000005_\xff\xfe.pcd") << "garbage";
  // "DIR/": the times.txt beside DIR is found.
  const CommandResult r = run("map " + scans.string() + "/ -o " + path("out") + " --quiet --allow-degraded");
  ASSERT_EQ(r.code, 0) << r.output;
  const std::string report = slurp(path("out/report.json"));
  EXPECT_NE(report.find("\"skipped_entries\": 3"), std::string::npos) << report;
  EXPECT_NE(report.find("zz_x.pcd"), std::string::npos);
  EXPECT_NE(report.find("000005_\\ufffd\\ufffd.pcd"), std::string::npos) << "names escaped into valid UTF-8";
  for (unsigned char c : report) EXPECT_LT(c, 0x80) << "report.json holds a raw non-ASCII byte";
  // The stamps are those of the times.txt beside the folder, not the index fallback.
  const barymap::io::Trajectory tum = barymap::io::readTrajectory(path("out/trajectory_tum.txt"));
  std::ifstream times(fs::path(seq) / "times.txt");
  std::vector<double> t;
  for (double v; times >> v;) t.push_back(v);
  ASSERT_EQ(t.size(), 12u);
  ASSERT_EQ(tum.stamps.size(), t.size());
  for (size_t k = 0; k < t.size(); ++k) EXPECT_NEAR(tum.stamps[k], t[k], 1e-6) << k;
  EXPECT_GT(t[0], 1.0) << "the fallback starts at 0: the simulator's stamps must not, for this test to tell";
}

TEST_F(Robustness, OutputFolderIsLockedCleanedAndNeverTheScanFolder) {
  const std::string seq = sequence();
  const std::string scans = seq + "/scans";
  const CommandResult into_scans = run("map " + scans + " -o " + scans);
  EXPECT_EQ(into_scans.code, 2) << into_scans.output;
  EXPECT_NE(into_scans.output.find("the output folder is the scan folder"), std::string::npos);
  EXPECT_FALSE(fs::exists(fs::path(scans) / "map.pcd"));
  // What a killed run leaves is removed; a previous run's files it does not write again go too.
  fs::create_directories(path("out/.staging.4242"));
  writeText(path("out/map.pcd.tmp.4242"), "half");
  writeText(path("out/georef.yaml"), "from an older GNSS run");
  writeText(path("out/notes.txt"), "the user's");
  ASSERT_EQ(run("map " + scans + " -o " + path("out") + " --quiet --allow-degraded").code, 0);
  EXPECT_FALSE(fs::exists(path("out/.staging.4242")));
  EXPECT_FALSE(fs::exists(path("out/map.pcd.tmp.4242")));
  EXPECT_FALSE(fs::exists(path("out/georef.yaml")));
  EXPECT_TRUE(fs::exists(path("out/notes.txt")));
  for (const char* f : {"map.pcd", "poses_kitti.txt", "trajectory_tum.txt", "graph.g2o", "report.json", "preview.png",
                        "config_used.yaml"})
    EXPECT_TRUE(fs::exists(path(std::string("out/") + f))) << f;
  for (const auto& e : fs::directory_iterator(path("out")))
    EXPECT_EQ(e.path().filename().string().rfind(".staging.", 0), std::string::npos) << e.path();
  // While another process holds the folder, a run is refused before any work and changes nothing.
  const std::string before = slurp(path("out/report.json"));
  const int fd = ::open(path("out/.barymap.lock").c_str(), O_RDWR);
  ASSERT_GE(fd, 0);
  ASSERT_EQ(::flock(fd, LOCK_EX | LOCK_NB), 0);
  const CommandResult busy = run("map " + scans + " -o " + path("out") + " --quiet");
  ::close(fd);
  EXPECT_EQ(busy.code, 1) << busy.output;
  EXPECT_NE(busy.output.find("another barymap run is writing to"), std::string::npos) << busy.output;
  EXPECT_EQ(slurp(path("out/report.json")), before);
}

// A write that fails part way (a full disk; here a file-size limit, which fails writes the same
// way) leaves the previous complete set as it was, and no staging folder behind.
TEST_F(Robustness, AWriteThatFailsLeavesThePreviousCompleteSet) {
  const std::string seq = sequence();
  const std::string scans = seq + "/scans";
  ASSERT_EQ(run("map " + scans + " -o " + path("out") + " --quiet --allow-degraded").code, 0);
  const std::string report = slurp(path("out/report.json")), poses = slurp(path("out/poses_kitti.txt"));
  // The map clouds kept in memory, so that it is the outputs' write that fails.
  const auto limited = [&](const std::string& args) {
    const std::string cmd = "sh -c 'trap \"\" XFSZ; ulimit -f 8; exec " + std::string(BARYMAP_EXE) + " map " + scans +
                            " -o " + path("out") + " --quiet " + args + "' > " + path("full.log") + " 2>&1";
    return WEXITSTATUS(std::system(cmd.c_str()));
  };
  EXPECT_NE(
      limited(
          "--set map.voxel_size=0.05 --set scale.spill_map_clouds=false --set scale.spill_registration_clouds=false"),
      0)
      << slurp(path("full.log"));
  EXPECT_NE(slurp(path("full.log")).find("failed"), std::string::npos) << slurp(path("full.log"));
  EXPECT_EQ(slurp(path("out/report.json")), report);
  EXPECT_EQ(slurp(path("out/poses_kitti.txt")), poses);
  // Spilled, the temporary file's write fails first: a clear error, and the set is still intact.
  EXPECT_EQ(limited("--set map.voxel_size=0.05"), 1) << slurp(path("full.log"));
  EXPECT_NE(slurp(path("full.log")).find(" clouds to the temporary file failed"), std::string::npos)
      << slurp(path("full.log"));
  EXPECT_EQ(slurp(path("out/report.json")), report);
  for (const auto& e : fs::directory_iterator(path("out"))) {
    const std::string name = e.path().filename().string();
    EXPECT_EQ(name.rfind(".staging.", 0), std::string::npos) << name;
    EXPECT_EQ(name.find(".tmp."), std::string::npos) << name;
  }
}

}  // namespace
