// Front end (internal): a merge of several drives (see chunks.hpp): each drive joined in its
// own frame, placed beside the first, and one loop search and solve over them all.
#include "chunks.hpp"

#include <barymap/backend/gnss.hpp>
#include <barymap/backend/timing.hpp>

#include "mapper.hpp"

#include <stdexcept>

namespace barymap::frontend::detail {

using namespace barymap::backend;

namespace {

constexpr double kPlacementTranslationInformation = 1e-4;  // 1 / (100 m)^2
constexpr double kPlacementRotationInformation = 1e-2;     // 1 / (10 rad)^2

// Drive d's keyframes [k0, end) onto its GNSS fixes: the rigid transform from its frame to ENU.
Eigen::Isometry3d placeOnFixes(const std::vector<Keyframe>& keyframes, size_t k0, int d, const MappingResult& out,
                               const MappingConfig& config, const std::vector<TimedFix>& fixes) {
  std::vector<double> times;
  for (size_t k = k0; k < keyframes.size(); ++k) times.push_back(out.scans[keyframes[k].scan].file.time);
  const FixMatches matches = matchFixes(fixes, times, config.gnss.max_gap, std::vector<int>(times.size(), d));
  const Eigen::Vector3d lever(config.gnss.lever_x, config.gnss.lever_y, config.gnss.lever_z);
  std::vector<Eigen::Vector3d> antenna;
  for (const GnssFix& f : matches.fixes) antenna.push_back(keyframes[k0 + f.node].T_world * lever);
  if (antenna.size() < 3)
    throw std::runtime_error("drive " + std::to_string(d + 1) + " (" + out.drives[d].input + ") has " +
                             std::to_string(antenna.size()) +
                             " GNSS fixes matched to its keyframes: at least 3 place it beside the other drives "
                             "(map-chunk --gnss), or give it a --transform without GNSS");
  return alignToFixes(antenna, matches.fixes);
}

}  // namespace

MappingResult mapDrives(std::vector<std::vector<ChunkTrack>>& drives, const std::vector<DrivePlacement>& placements,
                        MappingResult out, const MappingConfig& config, const std::vector<TimedFix>& fixes,
                        const LoopVerifier& verifier) {
  Mapper mapper(config, out, fixes, frontendThreads(config.scale));
  if (verifier) mapper.setLoopVerifier(verifier);
  JoinedTracks joined;
  std::vector<Keyframe>& keyframes = joined.keyframes;
  out.chunks = 0;
  for (size_t d = 0; d < drives.size(); ++d) {
    DriveSpan& span = out.drives[d];
    requireReadable(joinedCount(drives[d]), span.scans, "of drive " + std::to_string(d + 1) + " (" + span.input + ")");
    out.chunks += static_cast<int>(drives[d].size());
    const size_t k0 = keyframes.size();
    backend::Stopwatch joining;
    joinChunks(drives[d], out, joined, span.first_scan, static_cast<int>(d));
    out.stage_seconds["join chunks"] += joining.elapsed();
    span.keyframes = static_cast<int>(keyframes.size() - k0);
    span.placed_by = placements[d].given ? "transform" : "gnss";
    const Eigen::Isometry3d T = placements[d].given
                                    ? placements[d].T_world_drive
                                    : placeOnFixes(keyframes, k0, static_cast<int>(d), out, config, fixes);
    for (size_t k = k0; k < keyframes.size(); ++k) keyframes[k].T_world = T * keyframes[k].T_world;
    // Until a loop joins them, only this edge ties the drive to the first: as weak as a gauge (the
    // graph stays connected for the solves between loops), so loops and fixes decide.
    if (d > 0) {
      Matrix6d weak = Matrix6d::Identity();
      weak.topLeftCorner<3, 3>() *= kPlacementTranslationInformation;
      weak.bottomRightCorner<3, 3>() *= kPlacementRotationInformation;
      joined.edges.push_back({0, static_cast<int>(k0), keyframes[0].T_world.inverse() * keyframes[k0].T_world, weak});
    }
  }
  mapper.adopt(std::move(joined));
  mapper.finish();
  const auto drive_of = [&](int scan) {
    int d = 0;
    while (d + 1 < static_cast<int>(out.drives.size()) && scan >= out.drives[d + 1].first_scan) ++d;
    return d;
  };
  for (const LoopAttempt& a : out.loops)
    if (a.accepted && drive_of(a.query_scan) != drive_of(a.candidate_scan))
      ++out.drives[drive_of(a.query_scan)].loops_to_others, ++out.drives[drive_of(a.candidate_scan)].loops_to_others;
  for (size_t d = 0; d < out.drives.size(); ++d)
    if (out.drives[d].loops_to_others == 0)
      out.warnings.push_back("drive " + std::to_string(d + 1) + " (" + out.drives[d].input +
                             ") shares no loop with the other drives: it is placed by its " +
                             (out.drives[d].placed_by == "gnss" ? "GNSS fixes" : "--transform") + " alone");
  return out;
}

}  // namespace barymap::frontend::detail
