// Front end: GNSS fixes matched to keyframes by time.
#include <barymap/frontend/gnss_matching.hpp>

#include <algorithm>
#include <cmath>

namespace barymap::frontend {

FixMatches matchFixes(const std::vector<TimedFix>& fixes, const std::vector<double>& times, double max_gap) {
  FixMatches out;
  for (const TimedFix& t : fixes) {
    const auto it = std::lower_bound(times.begin(), times.end(), t.time);
    int best = -1;
    double gap = max_gap;
    for (auto c : {it, it == times.begin() ? it : it - 1}) {
      if (c == times.end()) continue;
      const double d = std::abs(*c - t.time);
      if (d <= gap) gap = d, best = static_cast<int>(c - times.begin());
    }
    if (best < 0) {
      ++out.unmatched;
      const bool outside = times.empty() || t.time < times.front() - max_gap || t.time > times.back() + max_gap;
      out.unmatched_reasons.push_back("line " + std::to_string(t.line) +
                                      (outside ? ": time outside the scans' time range"
                                               : ": no keyframe within gnss.max_gap"));
      continue;
    }
    GnssFix f = t.fix;
    f.node = best;
    out.fixes.push_back(f);
  }
  return out;
}

}  // namespace barymap::frontend
