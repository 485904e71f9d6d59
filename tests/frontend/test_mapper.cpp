// Front end: the mapper (one pass) and the join of chunks, driven directly with simulated scans
// and checked against the simulator's poses.
#include <barymap/sim/lidar_sim.hpp>

#include "../support/simulated_scan.hpp"
#include "chunks.hpp"
#include "mapper.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <memory>
#include <stdexcept>

namespace barymap::frontend::detail {
namespace {

struct Drive : test::SimulatedDrive {
  PreparedScan prepared(int i) const {
    PreparedScan p;
    p.ok = true;
    p.registration = scan(i);
    p.map_cloud = p.registration.points;
    return p;
  }
  MappingResult result(int n) const {
    std::vector<ScanFile> files;
    for (int i = 0; i < n; ++i) files.push_back({"", std::to_string(i) + ".pcd", 0.1 * i});
    MappingResult out;
    out.scans = scanRecords(files);
    return out;
  }
};

const Drive& drive() {
  static const Drive d;
  return d;
}

MappingConfig odometryOnly() {
  MappingConfig c;
  c.loop_closure.enabled = false;
  c.scale.spill_map_clouds = c.scale.spill_registration_clouds = false;
  return c;
}

double error(const Eigen::Isometry3d& a, const Eigen::Isometry3d& b) { return (a.inverse() * b).translation().norm(); }

// Scans given in order come out with their poses (to centimetres of the truth), one record each:
// a keyframe's record names its keyframe, a forced index is a keyframe, a skipped scan is
// interpolated between its neighbours.
TEST(Mapper, RecordsEveryScanAndItsPoseInOnePass) {
  const Drive& d = drive();
  const MappingConfig c = odometryOnly();
  const int n = 14;
  MappingResult out = d.result(n);
  const std::vector<TimedFix> no_fixes;
  Mapper mapper(c, out, no_fixes, 1);
  mapper.forceKeyframes({5});
  for (int i = 0; i < n; ++i) {
    if (i == 8)
      mapper.skip(i, "unreadable");
    else
      mapper.addScan(i, d.prepared(i));
  }
  EXPECT_TRUE(mapper.forcedAll());
  mapper.finish();
  ASSERT_EQ(out.scans.size(), static_cast<size_t>(n));
  for (int i = 0; i < n; ++i) {
    EXPECT_LT(error(out.scans[i].T_world, d.truth[i]), i == 8 ? 0.1 : 0.05) << "scan " << i;
    EXPECT_EQ(out.scans[i].skipped, i == 8);
    if (i != 8 && i > 0) {
      EXPECT_EQ(out.scans[i].step.decision, StepDecision::Scan) << "scan " << i;
    }
  }
  EXPECT_EQ(out.scans[8].skip_reason, "unreadable");
  ASSERT_GE(out.keyframe_scans.size(), 2u);
  EXPECT_EQ(out.keyframe_scans.front(), 0);
  EXPECT_NE(std::find(out.keyframe_scans.begin(), out.keyframe_scans.end(), 5), out.keyframe_scans.end());
  for (int i = 0; i < n; ++i) {
    const auto k = std::find(out.keyframe_scans.begin(), out.keyframe_scans.end(), i);
    EXPECT_EQ(out.scans[i].keyframe, k == out.keyframe_scans.end() ? -1 : k - out.keyframe_scans.begin()) << i;
  }
  EXPECT_EQ(out.graph.numNodes(), static_cast<int>(out.keyframe_scans.size()));
  EXPECT_EQ(out.keyframe_map_clouds.size(), out.keyframe_scans.size());
  EXPECT_EQ(out.scans[0].T_world.matrix(), Eigen::Matrix4d::Identity());
}

// One chunk's odometry over [begin, last], its keyframes forced at `own` and `end`.
ChunkTrack trackRange(const MappingConfig& c, int n, int begin, int own, int end) {
  const Drive& d = drive();
  ChunkTrack t;
  t.part = d.result(n);
  const std::vector<TimedFix> no_fixes;
  Mapper mapper(c, t.part, no_fixes, 1);
  mapper.forceKeyframes({own, end});
  for (int i = begin; i < n; ++i) {
    mapper.addScan(i, d.prepared(i));
    t.count.readable += i >= own && i < end;
    t.count.last = i;
    if (mapper.forcedAll()) break;
  }
  t.ended = mapper.forcedAll();
  t.keyframes = mapper.keyframes();
  t.edges = mapper.odometryEdges();
  t.attached = mapper.attached();
  return t;
}

// Two chunks tracked apart, each from its own frame, join at the keyframe they share: the second
// is moved onto the first's end keyframe, so the joined keyframes are where the truth has them,
// and each scan's record is the one of the chunk that owns it.
TEST(Mapper, ChunksJoinAtTheKeyframeTheyShare) {
  const Drive& d = drive();
  const MappingConfig c = odometryOnly();
  const int n = 16;
  std::vector<ChunkTrack> tracks = {trackRange(c, n, 0, 0, 8), trackRange(c, n, 4, 8, n)};
  ASSERT_TRUE(tracks[0].ended);
  EXPECT_EQ(tracks[0].count.last, 8);
  const OdometryStep second_owned = tracks[1].part.scans[9].step;
  MappingResult out = d.result(n);
  JoinedTracks joined;
  joinChunks(tracks, out, joined);
  const std::vector<Keyframe>& keyframes = joined.keyframes;
  const std::vector<KeyframeEdge>& edges = joined.edges;
  const std::map<int, ScanAttachment>& attached = joined.attached;
  ASSERT_GE(keyframes.size(), 3u);
  for (size_t k = 1; k < keyframes.size(); ++k) EXPECT_LT(keyframes[k - 1].scan, keyframes[k].scan);
  EXPECT_EQ(keyframes.front().scan, 0);
  EXPECT_EQ(edges.size(), keyframes.size() - 1);  // one chain: the warm-up keyframes are dropped
  for (const Keyframe& kf : keyframes) EXPECT_LT(error(kf.T_world, d.truth[kf.scan]), 0.08) << "scan " << kf.scan;
  EXPECT_EQ(out.scans[9].step.T_world_scan.matrix(), second_owned.T_world_scan.matrix());
  EXPECT_EQ(out.scans[9].step.fitness, second_owned.fitness);
  for (const auto& [scan, a] : attached) EXPECT_LT(a.keyframe, static_cast<int>(keyframes.size())) << scan;
}

// A chunk that did not reach the scan the next one starts from cannot be joined: said so.
TEST(Mapper, AChunkWithoutTheSharedKeyframeIsAnError) {
  const MappingConfig c = odometryOnly();
  const int n = 16;
  std::vector<ChunkTrack> tracks = {trackRange(c, n, 0, 0, 8), trackRange(c, n, 10, 10, n)};
  MappingResult out = drive().result(n);
  JoinedTracks joined;
  try {
    joinChunks(tracks, out, joined);
    ADD_FAILURE() << "joined";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("do not start and end at the same scan"), std::string::npos) << e.what();
  }
}

}  // namespace
}  // namespace barymap::frontend::detail
