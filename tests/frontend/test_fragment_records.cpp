// Front end: the records a fragment stores (fragment_records.hpp) written and read back. Every
// field of every record is set to a value none has by default and compared field by field, here,
// apart from the field lists: a field a list leaves out comes back as its default and fails.
#include "../support/scratch.hpp"
#include "checksum.hpp"
#include "fragment_records.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <filesystem>
#include <fstream>
#include <string>

#include <unistd.h>

namespace {

namespace fs = std::filesystem;
namespace io = barymap::io;
using namespace barymap::frontend;
using namespace barymap::frontend::detail;

// A record that gains a field must gain it in its fields() list and below: these sizes say when
// one did (x86-64, GCC, no -march).
static_assert(sizeof(ScanFile) == 72, "ScanFile changed: update fields() in fragment_records.hpp and this test");
static_assert(sizeof(OdometryStep) == 208, "OdometryStep changed: update fields() and this test");
static_assert(sizeof(ScanRecord) == 464, "ScanRecord changed: update fields() and this test");
static_assert(sizeof(Keyframe) == 224, "Keyframe changed: update fields() and this test");
static_assert(sizeof(KeyframeEdge) == 432, "KeyframeEdge changed: update fields() and this test");
static_assert(sizeof(ScanAttachment) == 144, "ScanAttachment changed: update fields() and this test");
static_assert(sizeof(io::GeodeticFix) == 72, "GeodeticFix changed: update fields() and this test");
static_assert(sizeof(Chunk) == 12 && sizeof(ReadCount) == 48, "Chunk/ReadCount changed: update fields()");

constexpr char kMagic[8] = {'T', 'E', 'S', 'T', 'R', 'E', 'C', '1'};

Eigen::Isometry3d pose(double k) {
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  T.linear() = Eigen::AngleAxisd(0.1 * k, Eigen::Vector3d(1, 2, 3).normalized()).toRotationMatrix();
  T.translation() = Eigen::Vector3d(k, -2 * k, 0.5 * k);
  return T;
}

// A file of this test's own: CTest runs the tests of this file at once, in processes of their own.
fs::path scratchFile(const std::string& what) {
  return barymap::test::scratchDir() /
         ("barymap_fragment_" + what + "_" + ::testing::UnitTest::GetInstance()->current_test_info()->name() + "_" +
          std::to_string(::getpid()) + ".bin");
}

template <class T>
T roundTrip(const T& record) {
  const fs::path path = scratchFile("records");
  {
    std::ofstream os(path, std::ios::binary);
    os.write(kMagic, 8);
    Writer w(os);
    w(record);
  }
  Reader r(path.string(), kMagic);
  T back{};
  r(back);
  fs::remove(path);
  return back;
}

ScanFile scanFile(int k) {
  return {"/data/scans/" + std::to_string(k) + ".pcd", std::to_string(k) + ".pcd", 17.25 + k};
}

OdometryStep step() {
  OdometryStep s;
  s.T_world_scan = pose(3);
  s.fitness = 0.011;
  s.inlier_ratio = 0.83;
  s.matches = 612;
  s.prior_radius = 0.42;
  s.weakest_constraint = 0.07;
  s.starts = 5;
  s.decision = StepDecision::Retry;
  s.degraded = true;
  s.degenerate = true;
  s.ambiguous = true;
  s.speed_jump = true;
  s.previous_speed_jump = true;
  s.weak_direction = Eigen::Vector3d(0.6, 0.8, 0.0);
  return s;
}

void expectSame(const Eigen::Isometry3d& a, const Eigen::Isometry3d& b) { EXPECT_EQ(a.matrix(), b.matrix()); }

void expectSame(const ScanFile& a, const ScanFile& b) {
  EXPECT_EQ(a.path, b.path);
  EXPECT_EQ(a.name, b.name);
  EXPECT_EQ(a.time, b.time);
}

void expectSame(const OdometryStep& a, const OdometryStep& b) {
  expectSame(a.T_world_scan, b.T_world_scan);
  EXPECT_EQ(a.fitness, b.fitness);
  EXPECT_EQ(a.inlier_ratio, b.inlier_ratio);
  EXPECT_EQ(a.matches, b.matches);
  EXPECT_EQ(a.prior_radius, b.prior_radius);
  EXPECT_EQ(a.weakest_constraint, b.weakest_constraint);
  EXPECT_EQ(a.starts, b.starts);
  EXPECT_EQ(a.decision, b.decision);
  EXPECT_EQ(a.degraded, b.degraded);
  EXPECT_EQ(a.degenerate, b.degenerate);
  EXPECT_EQ(a.ambiguous, b.ambiguous);
  EXPECT_EQ(a.speed_jump, b.speed_jump);
  EXPECT_EQ(a.previous_speed_jump, b.previous_speed_jump);
  EXPECT_EQ(a.weak_direction, b.weak_direction);
}

TEST(FragmentRecords, EveryFieldOfAScanRecordComesBack) {
  ScanRecord r;
  r.file = scanFile(7);
  r.step = step();
  r.T_world = pose(4);
  r.skipped = true;
  r.skip_reason = "7.pcd: 3 points after preprocessing";
  r.keyframe = 12;
  const ScanRecord back = roundTrip(r);
  expectSame(back.file, r.file);
  expectSame(back.step, r.step);
  expectSame(back.T_world, r.T_world);
  EXPECT_EQ(back.skipped, r.skipped);
  EXPECT_EQ(back.skip_reason, r.skip_reason);
  EXPECT_EQ(back.keyframe, r.keyframe);
}

TEST(FragmentRecords, EveryFieldOfTheGraphRecordsComesBack) {
  Keyframe k;
  k.scan = 31;
  k.T_world = pose(5);
  k.travelled = 123.5;
  k.drive = 2;
  const Keyframe kb = roundTrip(k);
  EXPECT_EQ(kb.scan, k.scan);
  expectSame(kb.T_world, k.T_world);
  EXPECT_EQ(kb.travelled, k.travelled);
  EXPECT_EQ(kb.drive, k.drive);

  KeyframeEdge e;
  e.kf_a = 3;
  e.kf_b = 9;
  e.T_a_b = pose(6);
  for (int i = 0; i < 36; ++i) e.information(i) = 1.0 + i;
  const KeyframeEdge eb = roundTrip(e);
  EXPECT_EQ(eb.kf_a, e.kf_a);
  EXPECT_EQ(eb.kf_b, e.kf_b);
  expectSame(eb.T_a_b, e.T_a_b);
  EXPECT_EQ(eb.information, e.information);

  const std::map<int, ScanAttachment> attached = {{40, {7, pose(7)}}, {41, {8, pose(8)}}};
  const std::map<int, ScanAttachment> ab = roundTrip(attached);
  ASSERT_EQ(ab.size(), 2u);
  for (const auto& [scan, a] : attached) {
    ASSERT_EQ(ab.count(scan), 1u);
    EXPECT_EQ(ab.at(scan).keyframe, a.keyframe);
    expectSame(ab.at(scan).T_kf_scan, a.T_kf_scan);
  }
}

TEST(FragmentRecords, EveryFieldOfAFixAndOfTheTrackHeaderComesBack) {
  io::GeodeticFix x;
  x.vertex = 77;
  x.time = 1700000123.25;
  x.lat = 22.3, x.lon = 114.2, x.alt = 31.5;
  x.has_altitude = false;
  x.sigma_h = 0.7, x.sigma_v = 1.9;
  x.line = 42;
  const io::GeodeticFix xb = roundTrip(x);
  EXPECT_EQ(xb.vertex, x.vertex);
  EXPECT_EQ(xb.time, x.time);
  EXPECT_EQ(xb.lat, x.lat);
  EXPECT_EQ(xb.lon, x.lon);
  EXPECT_EQ(xb.alt, x.alt);
  EXPECT_EQ(xb.has_altitude, x.has_altitude);
  EXPECT_EQ(xb.sigma_h, x.sigma_h);
  EXPECT_EQ(xb.sigma_v, x.sigma_v);
  EXPECT_EQ(xb.line, x.line);

  TrackHeader h;
  h.list.files = {scanFile(1), scanFile(2)};
  h.list.time_source = "times.txt at /data";
  h.list.skipped_entries = {{"3.pcd", "a link that dangles"}};
  h.list.warnings = {"two scans share a time"};
  h.chunk = {20, 30, 60};
  h.count.readable = 29;
  h.count.first_error = "44.pcd: not a PCD file";
  h.count.last = 61;
  h.ended = true;
  h.deskewed_scans = 17;
  h.stage_seconds = {{"odometry registration", 1.5}, {"submap", 0.25}};
  const TrackHeader hb = roundTrip(h);
  ASSERT_EQ(hb.list.files.size(), 2u);
  for (size_t i = 0; i < 2; ++i) expectSame(hb.list.files[i], h.list.files[i]);
  EXPECT_EQ(hb.list.time_source, h.list.time_source);
  EXPECT_EQ(hb.list.skipped_entries, h.list.skipped_entries);
  EXPECT_EQ(hb.list.warnings, h.list.warnings);
  EXPECT_EQ(hb.chunk.begin, h.chunk.begin);
  EXPECT_EQ(hb.chunk.own, h.chunk.own);
  EXPECT_EQ(hb.chunk.end, h.chunk.end);
  EXPECT_EQ(hb.count.readable, h.count.readable);
  EXPECT_EQ(hb.count.first_error, h.count.first_error);
  EXPECT_EQ(hb.count.last, h.count.last);
  EXPECT_EQ(hb.ended, h.ended);
  EXPECT_EQ(hb.deskewed_scans, h.deskewed_scans);
  EXPECT_EQ(hb.stage_seconds, h.stage_seconds);
}

// What a damaged but well-formed file can hold is refused with the file's name.
TEST(FragmentRecords, AnUnknownDecisionOrAnImpossibleCountIsRefused) {
  const fs::path path = scratchFile("bad");
  {
    std::ofstream os(path, std::ios::binary);
    os.write(kMagic, 8);
    Writer w(os);
    OdometryStep s = step();
    s.decision = static_cast<StepDecision>(9);
    w(s);
  }
  {
    Reader r(path.string(), kMagic);
    OdometryStep back;
    try {
      r(back);
      ADD_FAILURE() << "an unknown decision was read";
    } catch (const std::runtime_error& e) {
      EXPECT_NE(std::string(e.what()).find(path.filename().string() + ": holds an unknown value (9)"),
                std::string::npos)
          << e.what();
    }
  }
  {
    std::ofstream os(path, std::ios::binary);
    os.write(kMagic, 8);
    Writer w(os);
    w(std::uint64_t(1) << 40);  // a vector's length
  }
  Reader r(path.string(), kMagic);
  std::vector<ScanRecord> records;
  EXPECT_THROW(r(records), std::runtime_error);
  fs::remove(path);
}

// The layout names every field's stored type in order: a field more or less, or of another type,
// is another layout (a fragment of it is then refused, not misread).
TEST(FragmentRecords, TheLayoutFollowsTheFields) {
  Layout step_layout;
  OdometryStep s;
  step_layout(s);
  EXPECT_EQ(step_layout.text(), "{T f64 f64 f64 f64 i32 i32 e3 u8 u8 u8 u8 u8 m3x1 } ");
  const std::string all = fragmentLayout();
  EXPECT_NE(all.find(step_layout.text()), std::string::npos);
  EXPECT_EQ(all, fragmentLayout());
}

}  // namespace

// The fragments' file checksum is XXH64 (seed 0): its published values (the reference
// implementation's, also Python's xxhash), whole and fed in pieces that split its 32-byte stripes.
TEST(FragmentRecords, TheFileChecksumIsXxh64) {
  using barymap::frontend::detail::Xxh64;
  auto whole = [](const std::string& s) {
    Xxh64 h;
    h.update(s.data(), s.size());
    return h.digest();
  };
  EXPECT_EQ(whole(""), 0xef46db3751d8e999ull);
  EXPECT_EQ(whole("a"), 0xd24ec4f1a98c6e5bull);
  EXPECT_EQ(whole("abc"), 0x44bc2cf5ad770999ull);
  std::string bytes;
  for (int rep = 0; rep < 5; ++rep)
    for (int b = 0; b < 256; ++b) bytes.push_back(static_cast<char>(b));
  bytes += "xyz";  // 1283 bytes: stripes, then 8-, 4- and 1-byte tails
  EXPECT_EQ(whole(bytes), 0xafd18a3957d3670aull);
  for (size_t piece : {1, 7, 31, 33, 100}) {
    Xxh64 h;
    for (size_t at = 0; at < bytes.size(); at += piece) h.update(bytes.data() + at, std::min(piece, bytes.size() - at));
    EXPECT_EQ(h.digest(), 0xafd18a3957d3670aull) << "pieces of " << piece;
  }
}
