// Front end: GNSS fixes matched to keyframes by time, for the final solve.
#pragma once

#include <barymap/backend/pose_graph.hpp>

#include <string>
#include <vector>

namespace barymap::frontend {

// A fix already in ENU, stamped with its time.
struct TimedFix {
  double time = 0.0;
  int line = 0;          // in the GNSS file, for the report
  backend::GnssFix fix;  // fix.node is ignored: the matching keyframe is found by time
  int drive = 0;         // the recording it belongs to (a merge of several drives)
};

struct FixMatches {
  std::vector<backend::GnssFix> fixes;  // node = the matched keyframe's index
  int unmatched = 0;
  std::vector<std::string> unmatched_reasons;  // "line N: ..." for each unmatched fix
};

// Each fix goes to the keyframe of its drive nearest in time, if one is within max_gap seconds.
// `keyframe_drives` (empty: all 0) in runs of one drive, `keyframe_times` ascending within each.
FixMatches matchFixes(const std::vector<TimedFix>& fixes, const std::vector<double>& keyframe_times, double max_gap,
                      const std::vector<int>& keyframe_drives = {});

}  // namespace barymap::frontend
