// Front end: fragments. A fragment is one chunk of a sequence tracked by one process and kept as
// files (its keyframe clouds at map and registration resolution, local poses, odometry edges with
// their information, the per-scan records and scan times, the configuration, a manifest with the
// size and checksum of every file), so that chunks can be tracked by many processes or machines
// and merged by one: `barymap map-chunk` writes one, `barymap merge` maps from several. A merge
// of the fragments of the chunks `barymap map --set scale.chunk_scans=C` cuts gives its poses.
#pragma once

#include <barymap/frontend/mapping.hpp>

#include <string>
#include <utility>
#include <vector>

namespace barymap::frontend {

// The scan ranges [own, end) a chunked run (scale.chunk_scans > 0) cuts `n` scans into: chunks
// of chunk_scans, a short remainder (under half a chunk) joined to the last. The fragments of
// these ranges merge to that run's result.
std::vector<std::pair<int, int>> chunkRanges(int n, const ScaleConfig& scale);

// Tracks the scans [own, end) of `source` (its odometry starting scale.chunk_overlap scans
// before `own` and running on to a keyframe at the first readable scan at or after `end`) and
// writes the fragment to `dir`: staged, then moved in with the manifest last, so a fragment
// that is there is complete. Throws std::invalid_argument for a range outside the sequence.
void writeFragment(const ScanSource& source, const MappingConfig& config, int own, int end, const std::string& dir,
                   const Progress& progress = {});

// Maps from the fragments of one sequence, given in any order: checks that each is complete
// (sizes and checksums), that all were made from the same scan list with the same
// configuration (scale.* aside) and that they own consecutive ranges covering the sequence,
// naming the fragment otherwise (std::runtime_error); then joins them, searches loops and solves
// as a chunked `barymap map` does. `config` receives the fragments' configuration.
MappingResult mergeFragments(const std::vector<std::string>& dirs, MappingConfig& config,
                             const std::vector<TimedFix>& fixes = {});

}  // namespace barymap::frontend
