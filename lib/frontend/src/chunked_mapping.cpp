// Front end (internal): chunked mapping (see chunks.hpp): the sequence cut into chunks, each
// chunk's odometry, and the chunks' tracks joined into one before the loops are searched.
#include <barymap/backend/timing.hpp>

#include "chunks.hpp"

#include "mapper.hpp"

#include <algorithm>
#include <stdexcept>

namespace barymap::frontend {

namespace detail {

std::vector<Chunk> cutChunks(int n, const ScaleConfig& scale) {
  std::vector<Chunk> chunks;
  for (int own = 0; own < n; own += scale.chunk_scans) {
    // A short remainder joins the chunk before it.
    const int end = n - own < scale.chunk_scans * 3 / 2 ? n : own + scale.chunk_scans;
    chunks.push_back({std::max(0, own - scale.chunk_overlap), own, end});
    if (end == n) break;
  }
  return chunks;
}

ReadCount joinedCount(const std::vector<ChunkTrack>& tracks) {
  ReadCount total;
  for (const ChunkTrack& t : tracks) {
    total.readable += t.count.readable;
    if (total.first_error.empty()) total.first_error = t.count.first_error;
  }
  return total;
}

void requireReadable(const ReadCount& count, int scans, const std::string& input) {
  if (count.readable == 0)
    throw std::runtime_error("none of the " + std::to_string(scans) + " scans " + input +
                             " could be read (the first: " + count.first_error + ")");
}

ChunkTrack trackChunk(const ScanSource& source, const MappingConfig& config, const Chunk& chunk,
                      const std::function<void()>& scan_done) {
  ChunkTrack t;
  t.part.scans = scanRecords(source.scans().files);
  const int n = static_cast<int>(t.part.scans.size());
  const std::vector<TimedFix> no_fixes;
  Mapper mapper(config, t.part, no_fixes, 1);  // the chunks share the cores, one each
  std::vector<int> force = {chunk.own};
  if (chunk.end < n) force.push_back(chunk.end);
  mapper.forceKeyframes(force);
  t.count = trackScans(
      source, config, mapper, t.part, chunk.begin, chunk.end < n,
      [&](int i) { return i >= chunk.own && i < chunk.end; }, scan_done);
  t.ended = chunk.end < n && mapper.forcedAll();
  mapper.recheckLoops();
  mapper.addStageSeconds(t.part);
  t.keyframes = mapper.keyframes();
  t.edges = mapper.odometryEdges();
  t.attached = mapper.attached();
  t.loops = mapper.loops();
  return t;
}

void joinChunks(std::vector<ChunkTrack>& tracks, MappingResult& out, JoinedTracks& joined, int scan_offset, int drive) {
  std::vector<Keyframe>& keyframes = joined.keyframes;
  int shared = -1;   // global index of the previous chunk's end keyframe
  int own_from = 0;  // the first scan the next chunk owns (of the drive)
  for (size_t j = 0; j < tracks.size(); ++j) {
    ChunkTrack& t = tracks[j];
    for (int i = own_from; i <= t.count.last; ++i) {
      // What the chunk decided; the name stays the result's (a drive's scans are prefixed).
      ScanRecord& r = out.scans[scan_offset + i];
      r.step = t.part.scans[i].step;
      r.skipped = t.part.scans[i].skipped;
      r.skip_reason = t.part.scans[i].skip_reason;
    }
    for (const auto& [name, seconds] : t.part.stage_seconds) out.stage_seconds[name] += seconds;
    out.deskewed_scans += t.part.deskewed_scans;
    // The chunk's first kept keyframe: the one it shares with the chunk before, or its first own.
    const int first_scan = shared >= 0 ? keyframes[shared].scan - scan_offset : own_from;
    int first = 0;
    while (first < static_cast<int>(t.keyframes.size()) && t.keyframes[first].scan < first_scan) ++first;
    if (first == static_cast<int>(t.keyframes.size())) {
      if (shared >= 0)
        throw std::runtime_error("chunk " + std::to_string(j + 1) + " lost track of the scan that joins it to chunk " +
                                 std::to_string(j) + ": map without scale.chunk_scans");
      own_from = t.count.last + 1;
      continue;
    }
    Eigen::Isometry3d T_global_local = Eigen::Isometry3d::Identity();
    double travel_offset = 0.0;
    std::vector<int> global(t.keyframes.size(), -1);
    if (shared >= 0) {
      if (t.keyframes[first].scan != keyframes[shared].scan - scan_offset)
        throw std::runtime_error(
            "chunks " + std::to_string(j) + " and " + std::to_string(j + 1) +
            " do not start and end at the same scan (" + out.scans[keyframes[shared].scan].file.name + ", " +
            out.scans[scan_offset + t.keyframes[first].scan].file.name + "): map without scale.chunk_scans");
      T_global_local = keyframes[shared].T_world * t.keyframes[first].T_world.inverse();
      travel_offset = keyframes[shared].travelled - t.keyframes[first].travelled;
      global[first] = shared;
    }
    for (size_t k = first; k < t.keyframes.size(); ++k) {
      if (global[k] >= 0) continue;
      Keyframe kf = t.keyframes[k];
      kf.T_world = T_global_local * kf.T_world;
      kf.travelled += travel_offset;
      kf.scan += scan_offset;
      kf.drive = drive;
      kf.chunk = static_cast<int>(out.chunk_spans.size());  // the one it shares keeps the earlier chunk's
      global[k] = static_cast<int>(keyframes.size());
      keyframes.push_back(std::move(kf));
      out.keyframe_map_clouds.append(t.part.keyframe_map_clouds, k);
    }
    for (const KeyframeEdge& e : t.edges)
      if (e.kf_a >= first) joined.edges.push_back({global[e.kf_a], global[e.kf_b], e.T_a_b, e.information});
    for (const auto& [scan, a] : t.attached)
      if (scan > t.keyframes[first].scan && scan <= t.count.last)
        joined.attached[scan_offset + scan] = {global[a.keyframe], a.T_kf_scan};
    // The chunk's own loops and attempts between the keyframes kept (not its warm-up's).
    for (const KeyframeEdge& e : t.loops)
      if (std::min(e.kf_a, e.kf_b) >= first)
        joined.loops.push_back({global[e.kf_a], global[e.kf_b], e.T_a_b, e.information});
    std::map<int, int> kept;  // scan -> global keyframe
    for (size_t k = first; k < t.keyframes.size(); ++k) kept[t.keyframes[k].scan] = global[k];
    for (LoopAttempt a : t.part.loops) {
      const auto query = kept.find(a.query_scan), candidate = kept.find(a.candidate_scan);
      if (query == kept.end() || candidate == kept.end()) continue;
      joined.tried.insert({candidate->second, query->second});
      a.query_scan += scan_offset;
      a.candidate_scan += scan_offset;
      a.round = -1;
      out.loops.push_back(std::move(a));
    }
    out.chunk_spans.push_back({t.source.empty() ? "chunk " + std::to_string(j + 1) : t.source, scan_offset + own_from,
                               scan_offset + t.count.last, shared >= 0 ? keyframes[shared].scan : -1});
    shared = t.ended ? global.back() : -1;
    own_from = t.count.last + 1;
    t.part = MappingResult();  // its clouds are the map's now
  }
}

MappingResult mapTracks(std::vector<ChunkTrack>& tracks, MappingResult out, const MappingConfig& config,
                        const std::vector<TimedFix>& fixes, const std::string& input, const LoopVerifier& verifier) {
  Mapper mapper(config, out, fixes, frontendThreads(config.scale));
  if (verifier) mapper.setLoopVerifier(verifier);
  out.chunks = static_cast<int>(tracks.size());
  requireReadable(joinedCount(tracks), static_cast<int>(out.scans.size()), input);
  JoinedTracks joined;
  backend::Stopwatch joining;
  joinChunks(tracks, out, joined);
  out.stage_seconds["join chunks"] += joining.elapsed();
  mapper.adopt(std::move(joined));
  mapper.finish();
  return out;
}

}  // namespace detail

std::vector<std::pair<int, int>> chunkRanges(int n, const ScaleConfig& scale) {
  if (scale.chunk_scans <= 0)
    throw std::invalid_argument("scale.chunk_scans is 0: the sequence is not cut into chunks");
  std::vector<std::pair<int, int>> ranges;
  for (const detail::Chunk& c : detail::cutChunks(n, scale)) ranges.emplace_back(c.own, c.end);
  return ranges;
}

}  // namespace barymap::frontend
