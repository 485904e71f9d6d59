// Front end (internal): chunks of a sequence, tracked apart and joined (chunked_mapping.cpp),
// several drives placed and mapped together (drives.cpp), and chunks kept as fragments between
// processes (fragment.cpp, merge.cpp).
#pragma once

#include <barymap/frontend/keyframe_graph.hpp>
#include <barymap/frontend/loop_closure.hpp>
#include <barymap/frontend/mapping.hpp>

#include <functional>
#include <map>
#include <set>
#include <string>
#include <utility>
#include <vector>

namespace barymap::frontend::detail {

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
  MappingResult part;  // the per-scan records of the scans it tracked, its keyframes' clouds, its loop attempts
  std::vector<Keyframe> keyframes;
  std::vector<KeyframeEdge> edges;
  std::vector<KeyframeEdge> loops;  // the loops its own search accepted, between its keyframes
  std::map<int, ScanAttachment> attached;
  ReadCount count;
  bool ended = false;  // it made its end keyframe (else it ran to the last scan)
  std::string source;  // what it came from, for the report: "chunk N" or a fragment's folder
};

// The chunks `n` scans are cut into with scale.chunk_scans (see chunkRanges), with their warm-up.
std::vector<Chunk> cutChunks(int n, const ScaleConfig& scale);

// The odometry of one chunk, from its own identity, and the loops between its own keyframes
// (searched as the single pass searches them, when loop_closure.enabled).
ChunkTrack trackChunk(const ScanSource& source, const MappingConfig& config, const Chunk& chunk,
                      const std::function<void()>& scan_done);

// Chunks joined: their keyframes (each labelled with its chunk), odometry edges, attached scans,
// the loops the chunks found and the keyframe pairs they tried, as (candidate, query).
struct JoinedTracks {
  std::vector<Keyframe> keyframes;
  std::vector<KeyframeEdge> edges;
  std::map<int, ScanAttachment> attached;
  std::vector<KeyframeEdge> loops;
  std::set<std::pair<int, int>> tried;
};

// Joins the chunks' tracks into one trajectory in the first chunk's frame: each chunk is moved
// onto the keyframe it shares with the one before (that chunk's end keyframe, registered by its
// odometry), and the records of the scans each one owns are copied into `out`, with the loop
// attempts of its own search (round -1). The tracks are of one drive whose scans start at
// `scan_offset` in `out` (a merge of several drives). Throws std::runtime_error when a chunk lost
// the scan that joins it to the one before.
void joinChunks(std::vector<ChunkTrack>& tracks, MappingResult& out, JoinedTracks& joined, int scan_offset = 0,
                int drive = 0);

// The counts of the tracks together, and an error naming the first unreadable scan when none of
// `scans` scans (`input`: "in FOLDER", "of drive 2 (...)") could be read.
ReadCount joinedCount(const std::vector<ChunkTrack>& tracks);
void requireReadable(const ReadCount& count, int scans, const std::string& input);

// The chunks' tracks (in order, consecutive) joined, their loops searched in keyframe order and the
// graph solved: the rest of a chunked run. `out` carries the scan records and the warnings so far;
// `input` names the input in errors ("in FOLDER").
// `verifier`: where the loop candidates are verified, when not on this process's threads.
MappingResult mapTracks(std::vector<ChunkTrack>& tracks, MappingResult out, const MappingConfig& config,
                        const std::vector<TimedFix>& fixes, const std::string& input,
                        const LoopVerifier& verifier = {});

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
                        MappingResult out, const MappingConfig& config, const std::vector<TimedFix>& fixes,
                        const LoopVerifier& verifier = {});

}  // namespace barymap::frontend::detail
