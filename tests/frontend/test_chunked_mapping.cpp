// Front end, end to end: chunked mapping (scale.chunk_scans) against the simulator's ground truth,
// against the one-pass run of the same scans, and with any number of threads.
#include <barymap/backend/metrics.hpp>
#include <barymap/frontend/config.hpp>
#include <barymap/io/graph_io.hpp>
#include <barymap/io/trajectory_io.hpp>

#include <yaml-cpp/yaml.h>

#include "../support/run_barymap.hpp"
#include "../support/scratch.hpp"
#include "../support/sequence.hpp"

#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <map>
#include <set>
#include <stdexcept>

namespace {

namespace fs = std::filesystem;

using barymap::test::maxPoseDifference;
using barymap::test::run;
using barymap::test::slurp;

double ateAgainstTruth(const fs::path& out, const fs::path& seq) {
  const auto est = barymap::io::readTrajectory((out / "poses_kitti.txt").string()).T_world_pose;
  const auto gt = barymap::io::readTrajectory((seq / "ground_truth_kitti.txt").string()).T_world_pose;
  EXPECT_EQ(est.size(), gt.size());
  if (est.size() != gt.size()) return 1e9;
  return barymap::backend::absoluteTrajectoryError(est, gt).rmse;
}

int mapScans(const fs::path& seq, const fs::path& out, const std::string& args) {
  return run("map " + (seq / "scans").string() + " -o " + out.string() + " --quiet " + args, out.string() + ".log");
}

// Two laps of 60 scans in three chunks of 40: the second lap's loops join the third chunk to the
// first. As accurate as the one-pass run, and the same poses on one thread as on two, chunked
// or not; in two chunks, the first finds the loops within it.
TEST(ChunkedMapping, TwoLapsInThreeChunksMatchTheTruthAndTheOnePassRun) {
  const fs::path dir = barymap::test::scratchDir() / "barymap_chunked_laps";
  fs::remove_all(dir);
  const fs::path seq = dir / "seq";
  ASSERT_EQ(run("simulate " + seq.string() + " --scans 120 --seed 11 --quiet", dir.string() + ".sim.log"), 0)
      << slurp(dir.string() + ".sim.log");
  ASSERT_EQ(mapScans(seq, dir / "one_pass", ""), 0) << slurp((dir / "one_pass").string() + ".log");
  const std::string chunked = "--set scale.chunk_scans=40 --set scale.chunk_overlap=10";
  ASSERT_EQ(mapScans(seq, dir / "two", chunked + " --set scale.workers=2"), 0)
      << slurp((dir / "two").string() + ".log");
  ASSERT_EQ(mapScans(seq, dir / "one", chunked + " --set scale.workers=1"), 0)
      << slurp((dir / "one").string() + ".log");

  const double one_pass = ateAgainstTruth(dir / "one_pass", seq), two = ateAgainstTruth(dir / "two", seq);
  EXPECT_LT(two, 0.05);  // a path of ~100 m
  EXPECT_LE(two, std::max(1.1 * one_pass, one_pass + 0.005))
      << "chunked " << two << " m, one pass " << one_pass << " m";
  EXPECT_LT(maxPoseDifference(dir / "one" / "poses_kitti.txt", dir / "two" / "poses_kitti.txt"), 1e-9);
  // Keyframe clouds spilled to a temporary file (the default) or kept in memory: the same run.
  const std::string in_memory = " --set scale.spill_map_clouds=false --set scale.spill_registration_clouds=false";
  ASSERT_EQ(mapScans(seq, dir / "one_pass_memory", in_memory), 0) << slurp((dir / "one_pass_memory").string() + ".log");
  ASSERT_EQ(mapScans(seq, dir / "two_memory", chunked + " --set scale.workers=2" + in_memory), 0)
      << slurp((dir / "two_memory").string() + ".log");
  // The one pass searches each keyframe's loops beside the next scans' tracking on a second
  // thread (default scale.workers: the machine's cores); on one thread the same run.
  ASSERT_EQ(mapScans(seq, dir / "one_pass_one_thread", "--set scale.workers=1"), 0)
      << slurp((dir / "one_pass_one_thread").string() + ".log");
  EXPECT_EQ(maxPoseDifference(dir / "one_pass" / "poses_kitti.txt", dir / "one_pass_one_thread" / "poses_kitti.txt"),
            0.0);
  EXPECT_EQ(slurp(dir / "one_pass" / "map.pcd"), slurp(dir / "one_pass_one_thread" / "map.pcd"));
  for (const char* run : {"one_pass", "two"}) {
    EXPECT_EQ(
        maxPoseDifference(dir / run / "poses_kitti.txt", dir / (std::string(run) + "_memory") / "poses_kitti.txt"), 0.0)
        << run;
    EXPECT_EQ(slurp(dir / run / "map.pcd"), slurp(dir / (std::string(run) + "_memory") / "map.pcd")) << run;
  }

  const YAML::Node report = YAML::LoadFile((dir / "two" / "report.json").string());
  EXPECT_EQ(report["chunks"].as<int>(), 3);
  EXPECT_EQ(report["chunk_workers"].as<int>(), 2);
  EXPECT_EQ(report["status"].as<std::string>(), "ok");
  EXPECT_EQ(report["scans"].as<int>(), 120);
  // A loop from the second lap's last chunk back to the first chunk, true within 2 m.
  const auto gt = barymap::io::readTrajectory((seq / "ground_truth_kitti.txt").string()).T_world_pose;
  int across = 0;
  for (const auto& attempt : report["loops"]["attempts"]) {
    if (!attempt["accepted"].as<bool>()) continue;
    const auto q = attempt["query_scan"].as<size_t>(), c = attempt["candidate_scan"].as<size_t>();
    EXPECT_LE((gt[q].translation() - gt[c].translation()).norm(), 2.0) << "false loop " << q << "-" << c;
    across += q >= 80 && c < 40;
  }
  EXPECT_GE(across, 1);
  // Loops are verified in rounds of loop_closure.batch_queries queries from one estimate (tasks
  // for the workers), each round's loops solved together; query by query (1), as the one pass
  // does, the same loops and the same accuracy.
  std::map<int, std::set<size_t>> round_queries;
  for (const auto& attempt : report["loops"]["attempts"]) {
    round_queries[attempt["round"].as<int>()].insert(attempt["query_scan"].as<size_t>());
    EXPECT_GT(attempt["seconds"].as<double>(), 0.0);
  }
  size_t widest = 0;
  for (const auto& [round, queries] : round_queries) widest = std::max(widest, queries.size());
  EXPECT_GE(widest, 4u);
  ASSERT_EQ(mapScans(seq, dir / "by_query", chunked + " --set scale.workers=2 --set loop_closure.batch_queries=1"), 0)
      << slurp((dir / "by_query").string() + ".log");
  const YAML::Node by_query = YAML::LoadFile((dir / "by_query" / "report.json").string());
  const double batched_loops = report["loops"]["accepted"].as<double>();
  const double query_loops = by_query["loops"]["accepted"].as<double>();
  EXPECT_NEAR(batched_loops, query_loops, 0.1 * query_loops);
  const double by_query_ate = ateAgainstTruth(dir / "by_query", seq);
  EXPECT_LE(two, std::max(1.1 * by_query_ate, by_query_ate + 0.005))
      << "batched " << two << " m, query by query " << by_query_ate << " m";
  EXPECT_GT(by_query["backend_solves"].as<int>(), report["backend_solves"].as<int>())
      << "query by query solves after each accepted loop, batches once per round";

  // The solved graph is one chain through the chunks' joins: keyframes - 1 odometry edges.
  const barymap::io::LoadedGraph graph = barymap::io::readGraph((dir / "two" / "graph.g2o").string());
  EXPECT_EQ(graph.graph.numNodes(), report["keyframes"].as<int>());
  EXPECT_EQ(graph.graph.numEdges(), report["keyframes"].as<int>() - 1 + report["loops"]["accepted"].as<int>() -
                                        report["loops_rejected_as_outliers"].as<int>());

  // In chunks of 80 and 40 the first chunk holds the start of the second lap: it finds those
  // loops itself (attempts of round -1), and the search after the join tries only the pairs
  // across the chunks. Every loop true, as accurate as the one pass.
  ASSERT_EQ(mapScans(seq, dir / "chunked", "--set scale.chunk_scans=80 --set scale.chunk_overlap=10"), 0)
      << slurp((dir / "chunked").string() + ".log");
  const YAML::Node own_report = YAML::LoadFile((dir / "chunked" / "report.json").string());
  ASSERT_EQ(own_report["chunks"].as<int>(), 2);
  int own = 0, across_own = 0;
  for (const auto& attempt : own_report["loops"]["attempts"]) {
    const auto q = attempt["query_scan"].as<size_t>(), c = attempt["candidate_scan"].as<size_t>();
    const bool accepted = attempt["accepted"].as<bool>();
    if (accepted) EXPECT_LE((gt[q].translation() - gt[c].translation()).norm(), 2.0) << "false loop " << q << "-" << c;
    if (attempt["round"].as<int>() < 0) {  // the first chunk's (scans 0-80): the second has no revisit of its own
      EXPECT_LE(q, 80u) << q << "-" << c;
      own += accepted;
    } else {
      EXPECT_TRUE(q > 80 && c <= 80) << "a pair within one chunk tried again: " << q << "-" << c;
      across_own += accepted;
    }
  }
  EXPECT_GE(own, 3);
  EXPECT_GE(across_own, 3);
  const double in_two = ateAgainstTruth(dir / "chunked", seq);
  EXPECT_LT(in_two, 0.05);
  EXPECT_LE(in_two, std::max(1.1 * one_pass, one_pass + 0.005))
      << "in two chunks " << in_two << " m, one pass " << one_pass;
  fs::remove_all(dir);
}

// The scans where the second chunk starts cannot be read: the chunks join at the next readable
// one, the skipped scans are reported once with their reason, and the run is partial.
TEST(ChunkedMapping, UnreadableScansWhereAChunkStarts) {
  const fs::path dir = barymap::test::scratchDir() / "barymap_chunked_boundary";
  fs::remove_all(dir);
  const fs::path seq = dir / "seq";
  ASSERT_EQ(run("simulate " + seq.string() + " --scans 60 --laps 1 --seed 5 --quiet", dir.string() + ".sim.log"), 0)
      << slurp(dir.string() + ".sim.log");
  for (const char* name : {"000030.pcd", "000031.pcd"}) std::ofstream(seq / "scans" / name) << "corrupted by the test";
  ASSERT_EQ(mapScans(seq, dir / "out", "--set scale.chunk_scans=30 --set scale.chunk_overlap=5 --set scale.workers=2"),
            3)
      << slurp((dir / "out").string() + ".log");
  EXPECT_LT(ateAgainstTruth(dir / "out", seq), 0.05);  // a path of ~70 m
  const auto est = barymap::io::readTrajectory((dir / "out" / "poses_kitti.txt").string()).T_world_pose;
  const auto gt = barymap::io::readTrajectory((seq / "ground_truth_kitti.txt").string()).T_world_pose;
  // The skipped scans' poses are interpolated between their neighbours'.
  EXPECT_LT((est[30].translation() - gt[30].translation()).norm(), 0.3);
  const YAML::Node report = YAML::LoadFile((dir / "out" / "report.json").string());
  EXPECT_EQ(report["chunks"].as<int>(), 2);
  EXPECT_EQ(report["status"].as<std::string>(), "partial");
  ASSERT_EQ(report["skipped"].as<int>(), 2);
  EXPECT_EQ(report["skipped_files"][0]["file"].as<std::string>(), "000030.pcd");
  EXPECT_EQ(report["skipped_files"][1]["file"].as<std::string>(), "000031.pcd");
  EXPECT_EQ(report["registrations"].size(), 58u);  // one per readable scan, warm-up not counted twice
  fs::remove_all(dir);
}

TEST(ChunkedMapping, ChunksShorterThanTwiceTheOverlapAreRefused) {
  barymap::frontend::MappingConfig config;
  EXPECT_NO_THROW(barymap::frontend::applyOverride(config, "scale.chunk_scans=20"));
  try {
    barymap::frontend::applyOverride(config, "scale.chunk_scans=15");
    FAIL() << "expected an error";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("scale.chunk_scans"), std::string::npos) << e.what();
  }
}

}  // namespace
