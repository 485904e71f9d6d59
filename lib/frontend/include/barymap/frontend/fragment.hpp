// Front end: fragments. A fragment is one chunk of a sequence tracked by one process and kept as
// files (its keyframe clouds at map and registration resolution, local poses, odometry edges with
// their information, the per-scan records and scan times, the configuration, a manifest with the
// size and checksum of every file), so that chunks can be tracked by many processes or machines
// and merged by one: `barymap map-chunk` writes one, `barymap merge` maps from several. A merge
// of the fragments of the chunks `barymap map --set scale.chunk_scans=C` cuts gives its poses.
#pragma once

#include <barymap/frontend/loop_closure.hpp>
#include <barymap/frontend/mapping.hpp>
#include <barymap/io/gnss_io.hpp>

#include <map>
#include <string>
#include <utility>
#include <vector>

namespace barymap::frontend {

// Tracks the scans [own, end) of `source` (its odometry starting scale.chunk_overlap scans
// before `own` and running on to a keyframe at the first readable scan at or after `end`) and
// writes the fragment to `dir`: staged, then moved in with the manifest last, so a fragment
// that is there is complete. `fixes` (a GNSS file's): those in the time the fragment owns go
// with it, so that a merge of several drives can place each one. Throws std::invalid_argument for
// a range outside the sequence.
void writeFragment(const ScanSource& source, const MappingConfig& config, int own, int end, const std::string& dir,
                   const Progress& progress = {}, const std::vector<io::GeodeticFix>& fixes = {});

// What a merge is given besides the fragments.
struct MergeInputs {
  // GNSS fixes from a file (merge --gnss) in the ENU frame of `georef`, for a merge of one drive;
  // without them, the fixes the fragments carry (map-chunk --gnss) are used, in the ENU frame at
  // the first drive's first fix, which is then written to `georef`.
  std::vector<TimedFix> fixes;
  io::Georeference georef;
  bool georeferenced = false;  // fixes given, or found in the fragments (out)
  // Fragment folder -> where its drive's first scan frame is in the map's frame (the first
  // drive's first scan), for drives without GNSS.
  std::map<std::string, Eigen::Isometry3d> transforms;
  // Where the loop candidates are verified (loop_tasks.hpp: on other machines); unset, on this
  // process's threads. The decisions are the same.
  LoopVerifier verifier;
};

// Maps from fragments given in any order: checks that each is complete (sizes and checksums) and
// that all were made with the same configuration (scale.* aside), naming the fragment otherwise
// (std::runtime_error). Fragments made from one scan list are one drive; a drive's fragments must
// own consecutive ranges covering its sequence. One drive is joined, searched for loops and
// solved as a chunked `barymap map` does. Several (numbered in the order their first fragment is
// given) are each joined in their own frame, placed (by GNSS, or by a given transform), searched
// for loops over all keyframes (between drives too) and solved as one map; their scans follow one
// another in the result, named driveN/SCAN. `config` receives the fragments' configuration.
MappingResult mergeFragments(const std::vector<std::string>& dirs, MappingConfig& config, MergeInputs& inputs);

}  // namespace barymap::frontend
