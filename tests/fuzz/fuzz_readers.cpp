// Fuzzing every reader: a mutation driver of our own (it runs in the normal build, CI included).
//
//   fuzz_readers replay CORPUS_DIR            every file of CORPUS_DIR/<target>/ through its reader
//   fuzz_readers mutate [--cases N] [--seed S] [--target T] [--keep DIR]
//                                             N mutants of generated seeds for each target
//
// Each case runs in a forked child with an alarm, so a crash or a hang is counted and named, not
// fatal. A case passes when the reader parses the input (and what it returns is finite: graphs are
// also solved, trajectories evaluated) or rejects it with an exception; it fails on a signal, a
// hang (10 s), a non-finite result, or an allocation peak above max(32 MB, 16 x the input's size).
// Exit code 0 only when no case failed. Counts per target and outcome are printed.
#include <barymap/backend/metrics.hpp>
#include <barymap/backend/optimize.hpp>
#include <barymap/frontend/config.hpp>
#include <barymap/io/gnss_io.hpp>
#include <barymap/io/graph_io.hpp>
#include <barymap/io/point_cloud_io.hpp>
#include <barymap/io/scan_readers.hpp>
#include <barymap/io/trajectory_io.hpp>
#include <barymap/sim/pose_graph_sim.hpp>
#ifdef BARYMAP_WITH_ROSBAG2
#include <sqlite3.h>
#include <barymap/rosbag2/bag_source.hpp>

#include "../support/mcap_bytes.hpp"
#endif

#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <array>
#include <atomic>
#include <cctype>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <functional>
#include <map>
#include <new>
#include <random>
#include <sstream>
#include <string>
#include <vector>

namespace fs = std::filesystem;

// ---- allocation accounting: the live heap bytes and their peak, for the whole process.
namespace {
std::atomic<long long> live_bytes{0}, peak_bytes{0};
}  // namespace

void* operator new(size_t n) {
  void* p = std::malloc(n + 16);
  if (!p) throw std::bad_alloc();
  *static_cast<size_t*>(p) = n;
  const long long now = live_bytes += static_cast<long long>(n);
  for (long long peak = peak_bytes; now > peak && !peak_bytes.compare_exchange_weak(peak, now);) {
  }
  return static_cast<char*>(p) + 16;
}
void operator delete(void* p) noexcept {
  if (!p) return;
  char* base = static_cast<char*>(p) - 16;
  live_bytes -= static_cast<long long>(*reinterpret_cast<size_t*>(base));
  std::free(base);
}
void operator delete(void* p, size_t) noexcept { operator delete(p); }
void* operator new[](size_t n) { return operator new(n); }
void operator delete[](void* p) noexcept { operator delete(p); }
void operator delete[](void* p, size_t) noexcept { operator delete(p); }
// The nothrow forms too (std::stable_sort's buffer): under ASan they are not routed through the
// ones above by themselves, and a block must be freed by the form that counted it.
void* operator new(size_t n, const std::nothrow_t&) noexcept {
  try {
    return operator new(n);
  } catch (const std::bad_alloc&) {
    return nullptr;
  }
}
void* operator new[](size_t n, const std::nothrow_t& tag) noexcept { return operator new(n, tag); }
void operator delete(void* p, const std::nothrow_t&) noexcept { operator delete(p); }
void operator delete[](void* p, const std::nothrow_t&) noexcept { operator delete(p); }

namespace {

namespace io = barymap::io;
namespace sim = barymap::sim;
namespace frontend = barymap::frontend;
using namespace barymap::backend;

bool finite(const std::vector<Eigen::Isometry3d>& poses) {
  for (const Eigen::Isometry3d& T : poses)
    if (!T.matrix().allFinite()) return false;
  return true;
}

#ifdef BARYMAP_WITH_ROSBAG2
bool readRos2Bag(const std::string& path) {
  const barymap::rosbag2::BagScanSource source(path);
  for (size_t k = 0; k < source.scans().files.size(); ++k) {
    frontend::Cloud cloud;
    std::string error;
    std::vector<double> time;
    if (source.read(k, cloud, error, &time) && !time.empty() && time.size() != cloud.size()) return false;
  }
  for (const io::BagTopic& t : barymap::rosbag2::bagTopics(path))
    if (t.type == "sensor_msgs/msg/NavSatFix")
      for (const io::GeodeticFix& f : barymap::rosbag2::readBagFixes(path, t.name).file.fixes)
        if (!std::isfinite(f.sigma_h) || !std::isfinite(f.sigma_v)) return false;
  return true;
}

// A rosbag2 SQLite file of these topics and messages, as rosbag2's schema has it.
void writeDb3(const std::string& path, const std::vector<std::pair<std::string, std::string>>& topics,
              const std::vector<std::pair<int, std::string>>& messages) {
  sqlite3* db = nullptr;
  sqlite3_open(path.c_str(), &db);
  sqlite3_exec(db,
               "CREATE TABLE topics(id INTEGER PRIMARY KEY, name TEXT NOT NULL, type TEXT NOT NULL, "
               "serialization_format TEXT NOT NULL, offered_qos_profiles TEXT NOT NULL);"
               "CREATE TABLE messages(id INTEGER PRIMARY KEY, topic_id INTEGER NOT NULL, timestamp INTEGER NOT NULL, "
               "data BLOB NOT NULL);",
               nullptr, nullptr, nullptr);
  sqlite3_stmt* s = nullptr;
  sqlite3_prepare_v2(db, "INSERT INTO topics VALUES (?, ?, ?, 'cdr', '')", -1, &s, nullptr);
  for (size_t k = 0; k < topics.size(); ++k) {
    sqlite3_bind_int(s, 1, static_cast<int>(k + 1));
    sqlite3_bind_text(s, 2, topics[k].first.c_str(), -1, SQLITE_TRANSIENT);
    sqlite3_bind_text(s, 3, topics[k].second.c_str(), -1, SQLITE_TRANSIENT);
    sqlite3_step(s);
    sqlite3_reset(s);
  }
  sqlite3_finalize(s);
  sqlite3_prepare_v2(db, "INSERT INTO messages(topic_id, timestamp, data) VALUES (?, ?, ?)", -1, &s, nullptr);
  for (size_t k = 0; k < messages.size(); ++k) {
    sqlite3_bind_int(s, 1, messages[k].first);
    sqlite3_bind_int64(s, 2, static_cast<sqlite3_int64>(1'000'000'000 + 100'000'000 * k));
    sqlite3_bind_blob(s, 3, messages[k].second.data(), static_cast<int>(messages[k].second.size()), SQLITE_TRANSIENT);
    sqlite3_step(s);
    sqlite3_reset(s);
  }
  sqlite3_finalize(s);
  sqlite3_close(db);
}
#endif

// Each target reads one file and returns false when what it read (or computed) is not finite.
// Rejections are exceptions.
const std::map<std::string, std::function<bool(const std::string&)>>& targets() {
  static const std::map<std::string, std::function<bool(const std::string&)>> t = {
      {"g2o",
       [](const std::string& path) {
         const io::LoadedGraph g = io::readGraph(path);
         if (!finite(g.graph.poses())) return false;
         if (g.graph.numNodes() > 2000) return true;
         for (const Mode mode : {Mode::Linear, Mode::Paper}) {
           OptimizeOptions o;
           o.solve.mode = mode;
           o.solve.refine_iterations = mode == Mode::Linear ? 2 : 0;
           o.reject_outliers = mode == Mode::Linear;
           const OptimizeResult r = optimize(g.graph, {}, o);
           if (r.solve.status != SolveStatus::Failed &&
               (!finite(r.solve.T_world_node) || !std::isfinite(r.solve.objective_final)))
             return false;
         }
         return true;
       }},
      {"trajectory",
       [](const std::string& path) {
         const io::Trajectory t = io::readTrajectory(path);
         if (!finite(t.T_world_pose)) return false;
         if (t.T_world_pose.size() < 2) return true;
         std::vector<Eigen::Isometry3d> shifted = t.T_world_pose;
         for (Eigen::Isometry3d& T : shifted) T.translation().x() += 1.0;
         try {
           const AbsoluteError a = absoluteTrajectoryError(shifted, t.T_world_pose);
           const RelativeError r = relativePoseError(shifted, t.T_world_pose, 1);
           return std::isfinite(a.rmse) && std::isfinite(r.translation_rmse);
         } catch (const std::invalid_argument&) {
           return true;  // refused as too large: a clean error
         }
       }},
      {"gnss",
       [](const std::string& path) {
         std::ifstream in(path);
         std::string header;
         std::getline(in, header);
         const io::GnssFile f = io::readGnssCsv(path, header.rfind("time", 0) == 0 ? "time" : "vertex");
         if (f.fixes.empty()) return true;
         const io::Georeference origin = io::originAt(f.fixes.front());
         for (const io::GeodeticFix& g : f.fixes)
           if (!io::toEnuFix(g, origin).enu.allFinite()) return false;
         return true;
       }},
      {"config",
       [](const std::string& path) {
         const frontend::MappingConfig c = frontend::loadMappingConfig(path);
         const std::string yaml = frontend::toYaml(c);
         return yaml.find("nan") == std::string::npos && yaml.find("inf") == std::string::npos;
       }},
      // Scan coordinates may be NaN (PCD/PLY allow it; the mapper drops such points).
      // With a time vector, so the per-point time path is fuzzed too (its length must match).
      {"pcd",
       [](const std::string& path) {
         std::vector<double> time;
         const size_t n = io::readPcd(path, &time).size();
         return time.empty() || time.size() == n;
       }},
      {"ply",
       [](const std::string& path) {
         std::vector<double> time;
         const size_t n = io::readPly(path, &time).size();
         return time.empty() || time.size() == n;
       }},
#ifdef BARYMAP_WITH_ROSBAG2
      // ROS 2 bags: every scan read (a scan that does not decode is an error for it, not a
      // rejection of the bag) and the fixes of the NavSatFix topic, when there is one.
      {"mcap", [](const std::string& path) { return readRos2Bag(path); }},
      {"db3", [](const std::string& path) { return readRos2Bag(path); }},
#endif
      // Every 16 bytes are one point (a size that is not a multiple is refused).
      {"bin",
       [](const std::string& path) {
         return io::readKittiBin(path).size() * 16 == static_cast<size_t>(std::filesystem::file_size(path));
       }},
  };
  return t;
}

enum Outcome { kParsed, kRejected, kCrash, kHang, kNonFinite, kBloat, kOutcomes };
const char* kOutcomeName[kOutcomes] = {"parsed", "rejected", "crash", "hang", "non-finite", "bloat"};

struct CaseResult {
  Outcome outcome = kCrash;
  long long peak = 0;
};

CaseResult runCase(const std::string& target, const std::string& path) {
  int fds[2];
  if (pipe(fds) != 0) std::abort();
  const long long size = static_cast<long long>(fs::file_size(path));
  const pid_t child = fork();
  if (child == 0) {
    close(fds[0]);
    alarm(10);
    CaseResult r;
    const long long before = live_bytes;
    peak_bytes = before;
    try {
      r.outcome = targets().at(target)(path) ? kParsed : kNonFinite;
    } catch (const std::exception&) {
      r.outcome = kRejected;
    }
    r.peak = peak_bytes - before;
    if (r.outcome != kNonFinite && r.peak > std::max<long long>(32LL << 20, 16 * size)) r.outcome = kBloat;
    if (write(fds[1], &r, sizeof r) != sizeof r) _exit(3);
    _exit(0);
  }
  close(fds[1]);
  CaseResult r;
  const ssize_t got = read(fds[0], &r, sizeof r);
  close(fds[0]);
  int status = 0;
  waitpid(child, &status, 0);
  if (WIFSIGNALED(status))
    r.outcome = WTERMSIG(status) == SIGALRM ? kHang : kCrash;
  else if (got != static_cast<ssize_t>(sizeof r))
    r.outcome = kCrash;
  return r;
}

// ---- seeds: files the project itself writes, one family per target.
std::vector<std::string> writeSeeds(const fs::path& dir, const std::string& target) {
  fs::create_directories(dir);
  std::vector<std::string> out;
  auto file = [&](const std::string& name) {
    out.push_back((dir / name).string());
    return out.back();
  };
  sim::PoseGraphSimOptions o;
  o.num_poses = 40;
  o.sigma_translation = 0.02;
  o.sigma_rotation = 0.005;
  const sim::SimulatedPoseGraph s = sim::simulatePoseGraph(o);
  if (target == "g2o") {
    io::writeGraph(file("a.g2o"), s.graph, io::GraphFormat::G2o);
    io::writeGraph(file("a.graph"), s.graph, io::GraphFormat::Toro);
  } else if (target == "trajectory") {
    io::writeTrajectoryKitti(file("k.txt"), s.truth);
    std::vector<double> stamps;
    for (size_t k = 0; k < s.truth.size(); ++k) stamps.push_back(100.0 + 0.1 * k);
    io::writeTrajectoryTum(file("t.txt"), stamps, s.truth);
    io::writeGraph(file("v.g2o"), s.graph, io::GraphFormat::G2o);
  } else if (target == "gnss") {
    std::ofstream(file("v.csv")) << "vertex,lat,lon,alt,sigma_h,sigma_v\n0,22.3364,114.2655,20,1.5,3\n"
                                    "1,22.3365,114.2656,,1.5,3\n2,22.3366,114.2657,21.5,1.5,3\n";
    std::ofstream(file("t.csv")) << "time,lat,lon,alt,sigma_h,sigma_v\n1700000000.1,22.3364,114.2655,20,0.5,1\n"
                                    "1700000000.6,-33.9,151.2,5,0.5,1\n";
#ifdef BARYMAP_WITH_ROSBAG2
  } else if (target == "mcap" || target == "db3") {
    namespace t = barymap::test;
    const std::vector<std::string> topics = {"/points", "/fix"};
    const std::vector<std::string> types = {"sensor_msgs/msg/PointCloud2", "sensor_msgs/msg/NavSatFix"};
    std::vector<t::McapMessage> messages = {
        {1, t::cdrCloud(6, 72, 72)}, {2, t::cdrFix(7, 22.3, 114.2, 10, 1.5)}, {1, t::cdrCloud(3, 36, 36, "lidar")}};
    if (target == "mcap") {
      std::ofstream(file("loose.mcap"), std::ios::binary) << t::mcapFile(topics, types, messages);
      std::ofstream(file("summary.mcap"), std::ios::binary) << t::mcapFile(topics, types, messages, {true, "", true});
      std::ofstream(file("zstd.mcap"), std::ios::binary) << t::mcapFile(topics, types, messages, {true, "zstd", true});
      std::ofstream(file("lz4.mcap"), std::ios::binary) << t::mcapFile(topics, types, messages, {true, "lz4", false});
    } else {
      std::vector<std::pair<int, std::string>> rows;
      for (const t::McapMessage& m : messages) rows.emplace_back(m.channel, m.payload);
      writeDb3(file("bag.db3"), {{topics[0], types[0]}, {topics[1], types[1]}}, rows);
    }
#endif
  } else if (target == "config") {
    std::ofstream(file("default.yaml")) << frontend::toYaml(frontend::MappingConfig{});
  } else {
    std::vector<io::PointXYZI> pts;
    for (int k = 0; k < 30; ++k) pts.push_back({0.3f * k, -0.2f * k, 1.0f + 0.01f * k, static_cast<float>(k)});
    if (target == "pcd") {
      io::writePcdBinary(file("b.pcd"), pts);
      std::ofstream a(file("a.pcd"));
      a << "# .PCD v0.7\nVERSION 0.7\nFIELDS x y z intensity\nSIZE 4 4 4 4\nTYPE F F F F\nCOUNT 1 1 1 1\nWIDTH "
        << pts.size() << "\nHEIGHT 1\nVIEWPOINT 0 0 0 1 0 0 0\nPOINTS " << pts.size() << "\nDATA ascii\n";
      for (const auto& p : pts) a << p.x << " " << p.y << " " << p.z << " " << p.intensity << "\n";
    } else if (target == "ply") {
      std::ofstream a(file("a.ply"));
      a << "ply\nformat ascii 1.0\nelement vertex " << pts.size()
        << "\nproperty float x\nproperty float y\nproperty float z\nproperty float intensity\n"
           "element face 1\nproperty list uchar int vertex_indices\nend_header\n";
      for (const auto& p : pts) a << p.x << " " << p.y << " " << p.z << " " << p.intensity << "\n";
      a << "3 0 1 2\n";
      std::ofstream b(file("b.ply"), std::ios::binary);
      b << "ply\nformat binary_little_endian 1.0\nelement vertex " << pts.size()
        << "\nproperty float x\nproperty float y\nproperty float z\nproperty list uchar int idx\nend_header\n";
      for (const auto& p : pts) {
        b.write(reinterpret_cast<const char*>(&p), 12);
        const unsigned char n = 1;
        const int idx = 7;
        b.write(reinterpret_cast<const char*>(&n), 1);
        b.write(reinterpret_cast<const char*>(&idx), 4);
      }
    } else {
      std::ofstream b(file("a.bin"), std::ios::binary);
      b.write(reinterpret_cast<const char*>(pts.data()), static_cast<std::streamsize>(pts.size() * 16));
    }
  }
  return out;
}

// ---- mutations: bytes flipped, replaced, inserted, deleted; truncation; lines duplicated,
// dropped or swapped; number tokens replaced by extreme values.
std::string mutate(std::string s, std::mt19937& rng) {
  static const char* extreme[] = {"0",
                                  "-1",
                                  "1e308",
                                  "-1e308",
                                  "nan",
                                  "inf",
                                  "-inf",
                                  "4294967297",
                                  "18446744073709551616",
                                  "9223372036854775807",
                                  "-9223372036854775808",
                                  "1e-320",
                                  "0x10",
                                  "1.5",
                                  "99999999999999999999",
                                  "",
                                  "-0",
                                  "1e154",
                                  "2147483648"};
  auto pick = [&](size_t n) { return n == 0 ? size_t{0} : std::uniform_int_distribution<size_t>(0, n - 1)(rng); };
  const int rounds = 1 + static_cast<int>(pick(3));
  for (int r = 0; r < rounds; ++r) {
    switch (pick(8)) {
      case 0:
        if (!s.empty()) s[pick(s.size())] ^= static_cast<char>(1 << pick(8));
        break;
      case 1:
        if (!s.empty()) s[pick(s.size())] = static_cast<char>(pick(256));
        break;
      case 2: s.insert(pick(s.size() + 1), std::string(1 + pick(8), static_cast<char>(pick(256)))); break;
      case 3:
        if (!s.empty()) {
          const size_t a = pick(s.size());
          s.erase(a, 1 + pick(std::min<size_t>(64, s.size() - a)));
        }
        break;
      case 4: s.resize(pick(s.size() + 1)); break;
      case 5: {  // a line duplicated, dropped or swapped with the next
        std::vector<std::string> lines;
        std::istringstream in(s);
        for (std::string l; std::getline(in, l);) lines.push_back(l);
        if (lines.size() < 2) break;
        const size_t k = pick(lines.size() - 1);
        const size_t how = pick(3);
        if (how == 0)
          lines.insert(lines.begin() + k, lines[k]);
        else if (how == 1)
          lines.erase(lines.begin() + k);
        else
          std::swap(lines[k], lines[k + 1]);
        s.clear();
        for (const std::string& l : lines) s += l + "\n";
        break;
      }
      default: {  // a number token replaced
        std::vector<std::pair<size_t, size_t>> tokens;
        for (size_t i = 0; i < s.size();) {
          if (std::isdigit(static_cast<unsigned char>(s[i])) || s[i] == '-' || s[i] == '.') {
            size_t j = i;
            while (j < s.size() &&
                   (std::isalnum(static_cast<unsigned char>(s[j])) || s[j] == '-' || s[j] == '.' || s[j] == '+'))
              ++j;
            tokens.emplace_back(i, j - i);
            i = j;
          } else {
            ++i;
          }
        }
        if (tokens.empty()) break;
        const auto [at, len] = tokens[pick(tokens.size())];
        s.replace(at, len, extreme[pick(sizeof extreme / sizeof *extreme)]);
      }
    }
  }
  return s;
}

std::string slurp(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  return std::string((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
}

struct Tally {
  std::map<std::string, std::array<long long, kOutcomes>> counts;
  long long failures = 0;
  long long max_peak = 0;
  void add(const std::string& target, const std::string& what, const CaseResult& r) {
    counts[target][r.outcome] += 1;
    max_peak = std::max(max_peak, r.peak);
    if (r.outcome >= kCrash) {
      ++failures;
      std::printf("FAIL %s %s: %s\n", target.c_str(), what.c_str(), kOutcomeName[r.outcome]);
    }
  }
  int print() const {
    std::printf("%-11s", "target");
    for (const char* n : kOutcomeName) std::printf(" %11s", n);
    std::printf("\n");
    for (const auto& [t, c] : counts) {
      std::printf("%-11s", t.c_str());
      for (long long v : c) std::printf(" %11lld", v);
      std::printf("\n");
    }
    std::printf("largest allocation peak of a case: %.1f MB; %lld failing cases\n", max_peak / 1048576.0, failures);
    return failures == 0 ? 0 : 1;
  }
};

}  // namespace

int main(int argc, char** argv) {
  const std::string mode = argc > 1 ? argv[1] : "";
  if (mode == "replay" && argc == 3) {
    Tally tally;
    for (const auto& [target, read] : targets()) {
      (void)read;
      const fs::path dir = fs::path(argv[2]) / target;
      if (!fs::is_directory(dir)) continue;
      std::vector<fs::path> files;
      for (const auto& e : fs::directory_iterator(dir)) files.push_back(e.path());
      std::sort(files.begin(), files.end());
      for (const fs::path& f : files) tally.add(target, f.filename().string(), runCase(target, f.string()));
    }
    if (tally.counts.empty()) {
      std::fprintf(stderr, "fuzz_readers: no corpus in %s\n", argv[2]);
      return 2;
    }
    return tally.print();
  }
  if (mode == "mutate") {
    long long cases = 500;
    unsigned seed = 1;
    std::string only, keep;
    for (int k = 2; k + 1 < argc; k += 2) {
      const std::string a = argv[k];
      if (a == "--cases")
        cases = std::atoll(argv[k + 1]);
      else if (a == "--seed")
        seed = static_cast<unsigned>(std::atoll(argv[k + 1]));
      else if (a == "--target")
        only = argv[k + 1];
      else if (a == "--keep")
        keep = argv[k + 1];
    }
    const fs::path work = fs::temp_directory_path() / ("barymap_fuzz_" + std::to_string(getpid()));
    Tally tally;
    std::mt19937 rng(seed);
    for (const auto& [target, read] : targets()) {
      (void)read;
      if (!only.empty() && target != only) continue;
      const std::vector<std::string> seeds = writeSeeds(work / "seeds" / target, target);
      std::vector<std::string> bytes;
      for (const std::string& s : seeds) bytes.push_back(slurp(s));
      for (long long c = 0; c < cases; ++c) {
        const size_t k = c % seeds.size();
        const std::string input = mutate(bytes[k], rng);
        const std::string path = (work / ("case" + fs::path(seeds[k]).extension().string())).string();
        std::ofstream(path, std::ios::binary) << input;
        const CaseResult r = runCase(target, path);
        tally.add(target, "case " + std::to_string(c) + " (seed " + std::to_string(seed) + ")", r);
        if (r.outcome >= kCrash && !keep.empty()) {
          fs::create_directories(fs::path(keep) / target);
          fs::copy_file(path,
                        fs::path(keep) / target /
                            ("seed" + std::to_string(seed) + "_case" + std::to_string(c) +
                             fs::path(seeds[k]).extension().string()),
                        fs::copy_options::overwrite_existing);
        }
      }
    }
    fs::remove_all(work);
    return tally.print();
  }
  std::fprintf(stderr,
               "usage: fuzz_readers replay CORPUS_DIR | mutate [--cases N] [--seed S] [--target T] [--keep DIR]\n");
  return 2;
}
