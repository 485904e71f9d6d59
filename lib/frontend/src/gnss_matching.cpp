// Front end: GNSS fixes matched to keyframes by time.
#include <barymap/frontend/gnss_matching.hpp>

#include <algorithm>
#include <cmath>

namespace barymap::frontend {

using namespace barymap::backend;

FixMatches matchFixes(const std::vector<TimedFix>& fixes, const std::vector<double>& all_times, double max_gap,
                      const std::vector<int>& drives) {
  FixMatches out;
  for (const TimedFix& t : fixes) {
    // The keyframes of the fix's drive: [begin, end) of the list.
    auto begin = all_times.begin(), end = all_times.end();
    if (!drives.empty()) {
      const auto range = std::equal_range(drives.begin(), drives.end(), t.drive);
      begin = all_times.begin() + (range.first - drives.begin());
      end = all_times.begin() + (range.second - drives.begin());
    }
    const auto it = std::lower_bound(begin, end, t.time);
    int best = -1;
    double gap = max_gap;
    for (auto c : {it, it == begin ? it : it - 1}) {
      if (c == end) continue;
      const double d = std::abs(*c - t.time);
      if (d <= gap) gap = d, best = static_cast<int>(c - all_times.begin());
    }
    if (best < 0) {
      ++out.unmatched;
      const bool outside = begin == end || t.time < *begin - max_gap || t.time > *(end - 1) + max_gap;
      out.unmatched_reasons.push_back(
          "line " + std::to_string(t.line) +
          (outside ? ": time outside the scans' time range" : ": no keyframe within gnss.max_gap"));
      continue;
    }
    GnssFix f = t.fix;
    f.node = best;
    out.fixes.push_back(f);
  }
  return out;
}

}  // namespace barymap::frontend
