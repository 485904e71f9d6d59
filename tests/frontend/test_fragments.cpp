// Front end, end to end: fragments (barymap map-chunk) merged (barymap merge) against the chunked
// run of the same scans in one process, and every way a set of fragments can be wrong.
#include <yaml-cpp/yaml.h>

#include "../support/run_barymap.hpp"
#include "../support/scratch.hpp"
#include "../support/sequence.hpp"

#include <gtest/gtest.h>

#include <chrono>
#include <cstdint>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <functional>
#include <set>
#include <string>
#include <thread>
#include <vector>

namespace {

namespace fs = std::filesystem;

using barymap::test::maxPoseDifference;
using barymap::test::run;
using barymap::test::slurp;

// A simulated sequence of 90 scans (two laps) in `dir`, and the barymap commands on it. ctest runs
// tests in parallel processes: each test has a folder of its own.
struct Workspace {
  fs::path dir;
  explicit Workspace(const std::string& name) : dir(barymap::test::scratchDir() / name) {
    fs::remove_all(dir);
    EXPECT_EQ(run("simulate " + seq().string() + " --scans 90 --seed 11 --quiet", dir.string() + ".sim.log"), 0)
        << slurp(dir.string() + ".sim.log");
  }
  ~Workspace() { fs::remove_all(dir); }
  fs::path seq() const { return dir / "seq"; }
  fs::path fragment(const std::string& range) const { return dir / ("frag_" + range.substr(0, range.find(':'))); }
  int chunk(const std::string& range, const fs::path& out, const std::string& args = "") const {
    return run(
        "map-chunk " + (seq() / "scans").string() + " --range " + range + " -o " + out.string() + " --quiet " + args,
        out.string() + ".log");
  }
  // Merges the fragments into `out`; the log holds what it printed.
  int merge(const std::vector<fs::path>& fragments, const fs::path& out) const {
    std::string list;
    for (const fs::path& f : fragments) list += f.string() + " ";
    return run("merge " + list + "-o " + out.string() + " --quiet", out.string() + ".log");
  }
  std::string log(const fs::path& out) const { return slurp(out.string() + ".log"); }
};

// The fragments of the chunks `map --set scale.chunk_scans=30` cuts, given in any order, merge to
// its poses and its map, bit for bit, loops across the fragments included; a set of fragments
// that is wrong in any way is refused, naming the fragment. (One test: the fragments are made once.)
TEST(Fragments, MergeGivesTheChunkedRunsPosesAndMapAndNamesEveryBadFragment) {
  const Workspace w("barymap_fragments");
  const fs::path& d = w.dir;
  for (const char* range : {"0:30", "30:60", "60:end"})
    ASSERT_EQ(w.chunk(range, w.fragment(range)), 0) << w.log(w.fragment(range));
  ASSERT_EQ(run("map " + (w.seq() / "scans").string() + " -o " + (d / "chunked").string() +
                    " --quiet --set scale.chunk_scans=30 --set scale.workers=2",
                d.string() + ".chunked.log"),
            0)
      << slurp(d.string() + ".chunked.log");
  ASSERT_EQ(w.merge({w.fragment("60"), w.fragment("0"), w.fragment("30")}, d / "merged"), 0)
      << slurp((d / "merged").string() + ".log");
  EXPECT_EQ(maxPoseDifference(d / "chunked" / "poses_kitti.txt", d / "merged" / "poses_kitti.txt"), 0.0);
  EXPECT_EQ(slurp(d / "chunked" / "map.pcd"), slurp(d / "merged" / "map.pcd"));
  // The per-scan records too: what decided each pose, its fitness, matches, flags, starts.
  const YAML::Node in_process = YAML::LoadFile((d / "chunked" / "report.json").string());
  const YAML::Node report = YAML::LoadFile((d / "merged" / "report.json").string());
  for (const char* key : {"registrations", "skipped_files", "degraded_scan_ranges", "degraded_causes"})
    EXPECT_EQ(YAML::Dump(report[key]), YAML::Dump(in_process[key])) << key;
  EXPECT_EQ(report["registrations"].size(), 90u);
  EXPECT_EQ(report["chunks"].as<int>(), 3);
  EXPECT_EQ(report["scans"].as<int>(), 90);
  EXPECT_EQ(report["status"].as<std::string>(), "ok");
  int across = 0;
  for (const auto& attempt : report["loops"]["attempts"])
    across += attempt["accepted"].as<bool>() && attempt["query_scan"].as<int>() >= 60 &&
              attempt["candidate_scan"].as<int>() < 30;
  EXPECT_GE(across, 1) << "no loop from the last fragment back to the first";
  // The loop candidates verified and the map's tiles assembled elsewhere (merge --verify-dir,
  // each round's 2 parts by `barymap verify`, the tiles' 2 by `barymap assemble`, as barymap-dask
  // runs them): the same attempts, poses and map.
  {
    const fs::path verify = d / "verify";
    int merged = -1;
    std::thread merging([&] {
      merged = run("merge " + w.fragment("0").string() + " " + w.fragment("30").string() + " " +
                       w.fragment("60").string() + " -o " + (d / "handed").string() + " --quiet --verify-dir " +
                       verify.string() + " --verify-parts 2 --verify-timeout 120",
                   (d / "handed").string() + ".log");
    });
    std::set<std::string> verified;
    int failures = 0;
    while (merged < 0) {
      if (fs::exists(verify))
        for (const auto& e : fs::directory_iterator(verify)) {
          const std::string round = e.path().string();
          if (e.path().extension() != ".jobs" || !verified.insert(round).second) continue;
          const std::string command = e.path().filename() == "tiles.jobs" ? "assemble " : "verify ";
          for (int part : {1, 0})
            failures += run(command + round + " --part " + std::to_string(part), round + ".log") != 0;
        }
      std::this_thread::sleep_for(std::chrono::milliseconds(10));
    }
    merging.join();
    ASSERT_EQ(merged, 0) << slurp((d / "handed").string() + ".log");
    EXPECT_EQ(failures, 0);
    EXPECT_GE(verified.size(), 3u);
    EXPECT_EQ(verified.count((verify / "tiles.jobs").string()), 1u);
    EXPECT_EQ(maxPoseDifference(d / "merged" / "poses_kitti.txt", d / "handed" / "poses_kitti.txt"), 0.0);
    EXPECT_EQ(slurp(d / "merged" / "map.pcd"), slurp(d / "handed" / "map.pcd"));
    YAML::Node handed = YAML::LoadFile((d / "handed" / "report.json").string())["loops"];
    YAML::Node own = YAML::Clone(report["loops"]);
    ASSERT_EQ(handed["attempts"].size(), own["attempts"].size());
    for (size_t i = 0; i < own["attempts"].size(); ++i)
      handed["attempts"][i]["seconds"] = own["attempts"][i]["seconds"];
    EXPECT_EQ(YAML::Dump(handed), YAML::Dump(own));
    // Nobody verifies: the merge stops with the reason, and writes nothing.
    EXPECT_EQ(run("merge " + w.fragment("0").string() + " " + w.fragment("30").string() + " " +
                      w.fragment("60").string() + " -o " + (d / "unanswered").string() + " --quiet --verify-dir " +
                      (d / "nobody").string() + " --verify-timeout 1",
                  (d / "unanswered").string() + ".log"),
              1);
    EXPECT_NE(slurp((d / "unanswered").string() + ".log").find("no verdicts in"), std::string::npos)
        << slurp((d / "unanswered").string() + ".log");
    EXPECT_FALSE(fs::exists(d / "unanswered" / "map.pcd"));
    // A round file claiming far more keyframes than it holds verifies as the round itself (memory
    // follows what the file holds, not the count); one claiming fewer than it names is refused.
    const fs::path round = d / "nobody" / "round-0001.jobs";
    ASSERT_TRUE(fs::exists(round));
    const auto claiming = [&](std::uint64_t total, const std::string& name) {
      std::string bytes = slurp(round);
      std::memcpy(&bytes[12], &total, sizeof total);  // after the magic (8 bytes) and the parts (4)
      std::ofstream(d / "nobody" / name, std::ios::binary) << bytes;
      return d / "nobody" / name;
    };
    const fs::path many = claiming(std::uint64_t{1} << 30, "many.jobs");
    EXPECT_EQ(run("verify " + round.string() + " --part 0", d.string() + ".own.log"), 0)
        << slurp(d.string() + ".own.log");
    EXPECT_EQ(run("verify " + many.string() + " --part 0", d.string() + ".many.log"), 0)
        << slurp(d.string() + ".many.log");
    const auto verdicts = [](fs::path jobs) { return jobs.replace_extension(".part-0.verdicts"); };
    ASSERT_TRUE(fs::exists(verdicts(many)));
    EXPECT_EQ(fs::file_size(verdicts(many)), fs::file_size(verdicts(round)));
    std::uint64_t held = 0;  // after the total: the count of keyframes the round holds
    std::memcpy(&held, slurp(round).data() + 20, sizeof held);
    const fs::path few = claiming(held, "few.jobs");  // as many as it holds: below the indices it names
    EXPECT_EQ(run("verify " + few.string() + " --part 0", d.string() + ".few.log"), 1);
    EXPECT_NE(slurp(d.string() + ".few.log").find("few.jobs: names keyframe"), std::string::npos)
        << slurp(d.string() + ".few.log");
    // A round file cut short is refused by name.
    fs::resize_file(round, fs::file_size(round) / 2);
    EXPECT_EQ(run("verify " + round.string() + " --part 0", d.string() + ".cut.log"), 1);
    EXPECT_NE(slurp(d.string() + ".cut.log").find("round-0001.jobs: ends early"), std::string::npos)
        << slurp(d.string() + ".cut.log");
  }

  // A fragment says what it is.
  const YAML::Node manifest = YAML::LoadFile((w.fragment("30") / "manifest.yaml").string());
  EXPECT_EQ(manifest["owns"][0].as<int>(), 30);
  EXPECT_EQ(manifest["owns"][1].as<int>(), 60);
  EXPECT_EQ(manifest["tracked"][0].as<int>(), 20);  // scale.chunk_overlap = 10 scans of warm-up

  // A missing or repeated fragment.
  ASSERT_EQ(w.merge({w.fragment("0"), w.fragment("60")}, d / "gap"), 1);
  EXPECT_NE(slurp((d / "gap").string() + ".log").find("no fragment owns scans 30:60"), std::string::npos)
      << slurp((d / "gap").string() + ".log");
  ASSERT_EQ(w.merge({w.fragment("0"), w.fragment("30")}, d / "short"), 1);
  EXPECT_NE(slurp((d / "short").string() + ".log").find("no fragment owns scans 60:90"), std::string::npos);
  ASSERT_EQ(w.merge({w.fragment("0"), w.fragment("30"), w.fragment("30"), w.fragment("60")}, d / "twice"), 1);
  EXPECT_NE(slurp((d / "twice").string() + ".log").find("overlap"), std::string::npos)
      << slurp((d / "twice").string() + ".log");
  EXPECT_FALSE(fs::exists(d / "twice" / "map.pcd"));

  // An incomplete or damaged fragment: copies of the second.
  const auto broken = [&](const std::string& name, const std::function<void(const fs::path&)>& damage) {
    const fs::path copy = d / name;
    fs::remove_all(copy);
    fs::copy(w.fragment("30"), copy);
    damage(copy);
    EXPECT_EQ(w.merge({w.fragment("0"), copy, w.fragment("60")}, d / (name + "_out")), 1);
    return slurp((d / (name + "_out")).string() + ".log");
  };
  std::string log = broken(
      "truncated", [](const fs::path& f) { fs::resize_file(f / "clouds.bin", fs::file_size(f / "clouds.bin") - 100); });
  EXPECT_NE(log.find("truncated"), std::string::npos) << log;
  EXPECT_NE(log.find("clouds.bin is "), std::string::npos) << log;
  log = broken("flipped", [](const fs::path& f) {
    std::fstream io(f / "track.bin", std::ios::in | std::ios::out | std::ios::binary);
    io.seekg(200);
    char c;
    io.get(c);
    io.seekp(200);
    io.put(static_cast<char>(c ^ 0x40));
  });
  EXPECT_NE(log.find("track.bin does not match its checksum"), std::string::npos) << log;
  log = broken("unfinished", [](const fs::path& f) { fs::remove(f / "manifest.yaml"); });
  EXPECT_NE(log.find("unfinished' has no manifest.yaml"), std::string::npos) << log;
  // A fragment of another format or record layout (another barymap) is refused, not misread.
  const auto edit_manifest = [](const fs::path& f, const std::string& from, const std::string& to) {
    std::string text = slurp(f / "manifest.yaml");
    const size_t at = text.find(from);
    ASSERT_NE(at, std::string::npos) << text;
    text.replace(at, from.size(), to);
    std::ofstream(f / "manifest.yaml") << text;
  };
  log = broken("version_4", [&](const fs::path& f) { edit_manifest(f, "barymap-fragment 5", "barymap-fragment 4"); });
  EXPECT_NE(log.find("is in fragment format 4, made by another version of barymap"), std::string::npos) << log;
  log = broken("relaid", [&](const fs::path& f) { edit_manifest(f, "layout: ", "layout: 0"); });
  EXPECT_NE(log.find("records are laid out as another build"), std::string::npos) << log;

  // A fragment of another configuration or sequence (short ranges: the checks come first).
  const fs::path other_config = d / "other_config";
  ASSERT_EQ(w.chunk("30:32", other_config, "--set preprocess.voxel_size=0.3"), 0)
      << slurp(other_config.string() + ".log");
  ASSERT_EQ(w.merge({w.fragment("0"), other_config}, d / "config_out"), 1);
  log = slurp((d / "config_out").string() + ".log");
  EXPECT_NE(log.find("another configuration"), std::string::npos) << log;
  EXPECT_NE(log.find("voxel_size: 0.3"), std::string::npos) << log;

  const fs::path other_seq = d / "other_seq";
  ASSERT_EQ(run("simulate " + other_seq.string() + " --scans 12 --seed 4 --quiet", other_seq.string() + ".log"), 0);
  const fs::path other = d / "other_frag";
  ASSERT_EQ(run("map-chunk " + (other_seq / "scans").string() + " --range 0:end -o " + other.string() + " --quiet",
                other.string() + ".log"),
            0)
      << slurp(other.string() + ".log");
  // Another scan list is another drive (test_multi_drive.cpp): this one's own scans are incomplete.
  ASSERT_EQ(w.merge({w.fragment("0"), other}, d / "seq_out"), 1);
  log = slurp((d / "seq_out").string() + ".log");
  EXPECT_NE(log.find("no fragment owns scans 30:90 (of 0:90, drive 1"), std::string::npos) << log;
}

TEST(Fragments, RangesOutsideTheSequenceAreUsageErrors) {
  const Workspace w("barymap_fragments_ranges");
  const fs::path out = w.dir / "bad_range";
  EXPECT_EQ(w.chunk("40:30", out, ""), 2);
  EXPECT_EQ(w.chunk("0:91", out, ""), 2);
  EXPECT_NE(slurp(out.string() + ".log").find("(0:90)"), std::string::npos) << slurp(out.string() + ".log");
  EXPECT_EQ(w.chunk("a:30", out, ""), 2);
  EXPECT_EQ(run("map-chunk " + (w.seq() / "scans").string() + " -o " + out.string(), out.string() + ".log"), 2);
  EXPECT_FALSE(fs::exists(out / "manifest.yaml"));
  // --plan prints the cut `map` makes: a remainder under one and a half chunks joins the last.
  const fs::path plan = w.dir / "plan";
  ASSERT_EQ(run("map-chunk " + (w.seq() / "scans").string() + " --plan --set scale.chunk_scans=30", plan), 0);
  EXPECT_EQ(slurp(plan), "0:30\n30:60\n60:90\n");
  ASSERT_EQ(run("map-chunk " + (w.seq() / "scans").string() + " --plan --set scale.chunk_scans=40", plan), 0);
  EXPECT_EQ(slurp(plan), "0:40\n40:90\n");
  EXPECT_EQ(run("map-chunk " + (w.seq() / "scans").string() + " --plan", plan), 2);
}

}  // namespace
