// Front end: fragments merged into one map (see fragment.hpp): checked, grouped into drives,
// joined and solved as a chunked run (chunks.hpp).
#include <barymap/backend/timing.hpp>
#include <barymap/frontend/fragment.hpp>

#include "chunks.hpp"
#include "fragment_files.hpp"

#include <algorithm>
#include <map>
#include <sstream>
#include <stdexcept>

namespace barymap::frontend {

using namespace detail;

namespace {

// The fragments of one drive in scan order, checked to own consecutive ranges covering it.
void checkCoverage(const std::vector<Fragment>& fragments, const std::string& drive) {
  const int n = static_cast<int>(fragments.front().list.files.size());
  int expected = 0;
  for (const Fragment& f : fragments) {
    if (f.chunk.own > expected)
      throw std::runtime_error("no fragment owns scans " + std::to_string(expected) + ":" +
                               std::to_string(f.chunk.own) + " (of 0:" + std::to_string(n) + drive +
                               "): a fragment is missing");
    if (f.chunk.own < expected)
      throw std::runtime_error("fragment '" + f.dir + "' owns scans " + std::to_string(f.chunk.own) + ":" +
                               std::to_string(f.chunk.end) + ", which overlap the fragment before it (up to " +
                               std::to_string(expected) + "): a fragment given twice, or cut otherwise");
    expected = f.chunk.end;
  }
  if (expected != n)
    throw std::runtime_error("no fragment owns scans " + std::to_string(expected) + ":" + std::to_string(n) +
                             " (of 0:" + std::to_string(n) + drive + "): a fragment is missing");
}

// Reads the fragments and groups them into drives (in the order their first fragment is given),
// each drive's fragments in scan order and checked to cover it; all of one configuration.
std::vector<std::vector<Fragment>> readDrives(const std::vector<std::string>& dirs) {
  std::vector<std::vector<Fragment>> drives;
  for (const std::string& d : dirs) {
    Fragment f = readFragment(d);
    const Fragment& first = drives.empty() ? f : drives.front().front();
    if (f.config != first.config) {
      // Name the first setting that differs.
      std::istringstream a(first.config_text), b(f.config_text);
      std::string la, lb;
      while (std::getline(a, la) && std::getline(b, lb) && la == lb) {
      }
      throw std::runtime_error("fragment '" + f.dir + "' was made with another configuration than '" + first.dir +
                               "' (first difference: '" + lb + "' against '" + la + "')");
    }
    auto same = std::find_if(drives.begin(), drives.end(),
                             [&](const std::vector<Fragment>& v) { return v.front().scan_list == f.scan_list; });
    if (same != drives.end()) {
      same->push_back(std::move(f));
    } else {
      drives.emplace_back();
      drives.back().push_back(std::move(f));
    }
  }
  const bool several = drives.size() > 1;
  for (size_t d = 0; d < drives.size(); ++d) {
    std::sort(drives[d].begin(), drives[d].end(),
              [](const Fragment& a, const Fragment& b) { return a.chunk.own < b.chunk.own; });
    checkCoverage(drives[d], several ? ", drive " + std::to_string(d + 1) + " (" + drives[d].front().input + ")" : "");
  }
  return drives;
}

}  // namespace

MappingResult mergeFragments(const std::vector<std::string>& dirs, MappingConfig& config, MergeInputs& inputs) {
  if (dirs.empty()) throw std::invalid_argument("no fragments to merge");
  backend::Stopwatch reading;
  std::vector<std::vector<Fragment>> drives = readDrives(dirs);
  const double read_seconds = reading.elapsed();
  // The fragments' own stages ran on their nodes: summed apart from the merge's, under their name.
  for (std::vector<Fragment>& drive : drives)
    for (Fragment& f : drive) {
      std::map<std::string, double> renamed;
      for (const auto& [name, seconds] : f.track.part.stage_seconds) renamed["fragments: " + name] += seconds;
      f.track.part.stage_seconds = std::move(renamed);
    }
  const auto timed = [read_seconds](MappingResult r) {
    r.stage_seconds["read fragments"] += read_seconds;
    return r;
  };
  const bool several = drives.size() > 1;
  config = drives.front().front().config_used;

  // GNSS: from the file (one drive), else from the fragments, in ENU at the first drive's first fix.
  const bool carried = std::any_of(drives.begin(), drives.end(), [](const std::vector<Fragment>& v) {
    return std::any_of(v.begin(), v.end(), [](const Fragment& f) { return f.has_gnss; });
  });
  if (!inputs.fixes.empty() && several)
    throw std::invalid_argument("--gnss gives the fixes of one drive, and the fragments are of " +
                                std::to_string(drives.size()) +
                                " drives: give each drive its fixes with map-chunk --gnss");
  std::vector<TimedFix> fixes = inputs.fixes;
  if (fixes.empty() && carried) {
    std::vector<io::GeodeticFix> first;
    for (const Fragment& f : drives.front()) first.insert(first.end(), f.fixes.begin(), f.fixes.end());
    if (first.empty()) throw std::runtime_error("drive 1 (" + drives.front().front().input + ") carries no GNSS fixes");
    inputs.georef = io::originAt(
        *std::min_element(first.begin(), first.end(), [](const auto& a, const auto& b) { return a.time < b.time; }));
    inputs.georeferenced = true;
    for (size_t d = 0; d < drives.size(); ++d)
      for (const Fragment& f : drives[d])
        for (const io::GeodeticFix& x : f.fixes)
          fixes.push_back({x.time, x.line, io::toEnuFix(x, inputs.georef), static_cast<int>(d)});
  }
  if (!inputs.fixes.empty()) inputs.georeferenced = true;

  MappingResult out;
  out.chunk_workers = 0;  // tracked elsewhere
  if (!several) {
    const Fragment& first = drives.front().front();
    out.scans = scanRecords(first.list.files);
    out.warnings = first.list.warnings;
    out.skipped_entries = first.list.skipped_entries;
    std::vector<ChunkTrack> tracks;
    for (Fragment& f : drives.front()) {
      f.track.source = f.dir;
      tracks.push_back(std::move(f.track));
    }
    drives.clear();
    return timed(mapTracks(tracks, std::move(out), config, fixes, "in the fragments", inputs.verifier));
  }
  // Several drives: placed by GNSS when the fragments carry it, else by a given transform each
  // (the first drive's frame is the map's unless it is given one too).
  std::vector<DrivePlacement> placements(drives.size());
  for (const auto& [dir, T] : inputs.transforms) {
    size_t d = 0;
    while (d < drives.size() &&
           std::none_of(drives[d].begin(), drives[d].end(), [&](const Fragment& f) { return f.dir == dir; }))
      ++d;
    if (d == drives.size())
      throw std::invalid_argument("--transform names '" + dir + "', which is not a fragment given");
    if (placements[d].given) throw std::invalid_argument("--transform given twice for drive " + std::to_string(d + 1));
    if (carried) throw std::invalid_argument("--transform: the fragments carry GNSS fixes, which place every drive");
    placements[d] = {true, T};
  }
  std::vector<std::vector<ChunkTrack>> tracks(drives.size());
  for (size_t d = 0; d < drives.size(); ++d) {
    const Fragment& first = drives[d].front();
    if (!carried && !placements[d].given && d > 0)
      throw std::invalid_argument("drive " + std::to_string(d + 1) + " (" + first.input + ", fragment '" + first.dir +
                                  "') has no GNSS fixes and no --transform: nothing places it beside drive 1");
    if (carried && std::none_of(drives[d].begin(), drives[d].end(), [](const Fragment& f) { return f.has_gnss; }))
      throw std::runtime_error("drive " + std::to_string(d + 1) + " (" + first.input +
                               ") carries no GNSS fixes, and the other drives are placed by theirs: make its "
                               "fragments with map-chunk --gnss");
    if (!carried && d == 0) placements[0].given = true;  // the map's frame, unless given one
    DriveSpan span;
    span.input = first.input;
    span.first_scan = static_cast<int>(out.scans.size());
    span.scans = static_cast<int>(first.list.files.size());
    out.drives.push_back(span);
    const std::string prefix = "drive" + std::to_string(d + 1) + "/";
    for (ScanRecord record : scanRecords(first.list.files)) {
      record.file.name = prefix + record.file.name;
      out.scans.push_back(std::move(record));
    }
    for (const std::string& w : first.list.warnings) out.warnings.push_back(prefix + w);
    for (const auto& [entry, why] : first.list.skipped_entries) out.skipped_entries.emplace_back(prefix + entry, why);
    for (Fragment& f : drives[d]) {
      f.track.source = f.dir;
      tracks[d].push_back(std::move(f.track));
    }
  }
  drives.clear();
  return timed(mapDrives(tracks, placements, std::move(out), config, fixes, inputs.verifier));
}

}  // namespace barymap::frontend
