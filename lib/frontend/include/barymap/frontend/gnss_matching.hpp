// Front end: GNSS fixes matched to keyframes by time, for the final solve.
#pragma once

#include <barymap/backend/pose_graph.hpp>

#include <string>
#include <vector>

namespace barymap::frontend {

// A fix already in ENU, stamped with its time.
struct TimedFix {
  double time = 0.0;
  int line = 0;  // in the GNSS file, for the report
  GnssFix fix;   // fix.node is ignored: the matching keyframe is found by time
};

struct FixMatches {
  std::vector<GnssFix> fixes;                  // node = the matched keyframe's index
  int unmatched = 0;
  std::vector<std::string> unmatched_reasons;  // "line N: ..." for each unmatched fix
};

// Each fix goes to the keyframe nearest in time, if one is within max_gap seconds.
// `keyframe_times` ascending.
FixMatches matchFixes(const std::vector<TimedFix>& fixes, const std::vector<double>& keyframe_times, double max_gap);

}  // namespace barymap::frontend
