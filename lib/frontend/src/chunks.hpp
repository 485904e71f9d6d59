// Front end (internal): chunks of a sequence, tracked apart and joined (mapping.cpp), and kept as
// fragments between processes (fragment.cpp).
#pragma once

#include <barymap/frontend/keyframe_graph.hpp>
#include <barymap/frontend/mapping.hpp>

#include <functional>
#include <map>
#include <string>
#include <vector>

namespace barymap::frontend {

// What reading a range of scans met: the readable ones and the first that was not.
struct ReadCount {
  int readable = 0;
  std::string first_error;  // file and reason of the first unreadable scan
  int last = -1;            // the last scan tracked
};

// A chunk of the sequence: its odometry starts at `begin` (warm-up), keeps its keyframes from
// the first at or after `own` and ends with a keyframe at the first readable scan at or after
// `end`, which the next chunk starts from.
struct Chunk {
  int begin = 0, own = 0, end = 0;
};

struct ChunkTrack {
  MappingResult part;  // the per-scan records of the scans it tracked, its keyframes' clouds
  std::vector<Keyframe> keyframes;
  std::vector<KeyframeEdge> edges;
  std::map<int, ScanAttachment> attached;
  ReadCount count;
  bool ended = false;  // it made its end keyframe (else it ran to the last scan)
};

namespace detail {

// The odometry of one chunk, from its own identity, loops off.
ChunkTrack trackChunk(const ScanSource& source, const MappingConfig& config, const Chunk& chunk,
                      const std::function<void()>& scan_done);

// The chunks' tracks (in order, consecutive) joined, their loops searched in keyframe order and the
// graph solved: the rest of a chunked run. `out` carries the scan list and the warnings so far;
// `input` names the input in errors.
MappingResult mapTracks(std::vector<ChunkTrack>& tracks, MappingResult out, const MappingConfig& config,
                        const std::vector<TimedFix>& fixes, const std::string& input);

// Where a drive of a merge is put before its loops to the others are searched: by a given
// transform (its first scan's frame in the first drive's), else onto its GNSS fixes (ENU).
struct DrivePlacement {
  bool given = false;
  Eigen::Isometry3d T_world_drive = Eigen::Isometry3d::Identity();
};

// Several drives' chunk tracks (each drive's in order, consecutive): each drive joined in its own
// frame and placed, then loops searched over all keyframes (so between drives too) and solved.
// `out.scans` holds the drives' scans one after the other, `out.drives` where each starts.
MappingResult mapDrives(std::vector<std::vector<ChunkTrack>>& drives, const std::vector<DrivePlacement>& placements,
                        MappingResult out, const MappingConfig& config, const std::vector<TimedFix>& fixes);

}  // namespace detail

}  // namespace barymap::frontend
