// Front end: a run's status, report and messages (see report.hpp).
#include <barymap/frontend/report.hpp>

#include <barymap/io/report.hpp>

#include <algorithm>
#include <cstdarg>
#include <cstdio>

namespace barymap::frontend {

using namespace barymap::backend;

namespace {

io::Json stringArray(const std::vector<std::string>& items) {
  io::Json a = io::Json::array();
  for (const std::string& item : items) a.push(item);
  return a;
}

std::string format(const char* fmt, ...) __attribute__((format(printf, 1, 2)));
std::string format(const char* fmt, ...) {
  char buf[1024];
  va_list args;
  va_start(args, fmt);
  std::vsnprintf(buf, sizeof buf, fmt, args);
  va_end(args);
  return buf;
}

// Scans a to b as "a-b", or "a".
std::string rangeText(size_t a, size_t b) {
  return a == b ? std::to_string(a) : std::to_string(a) + "-" + std::to_string(b);
}

// The first eight items joined by ", ", and "..." for more.
std::string firstFew(const std::vector<std::string>& items) {
  std::string text;
  for (size_t k = 0; k < items.size() && k < 8; ++k) text += (k ? ", " : "") + items[k];
  if (items.size() > 8) text += ", ...";
  return text;
}

// Consecutive weak scans as "a-b" (or "a"), in input order; skipped scans inside a run of weak
// ones do not end it.
std::vector<std::string> weakRanges(const std::vector<ScanRecord>& scans) {
  std::vector<std::string> ranges;
  for (size_t k = 0; k < scans.size(); ++k) {
    if (!scans[k].weak()) continue;
    size_t e = k;
    while (e + 1 < scans.size() && (scans[e + 1].weak() || scans[e + 1].skipped)) ++e;
    while (e > k && !scans[e].weak()) --e;
    ranges.push_back(rangeText(k, e));
    k = e;
  }
  return ranges;
}

io::Json skippedFiles(const MappingResult& r) {
  io::Json files = io::Json::array();
  for (const ScanRecord& s : r.scans) {
    if (!s.skipped) continue;
    io::Json f;
    f["file"] = s.file.name;
    f["reason"] = s.skip_reason;
    f["pose"] = "interpolated";
    files.push(f);
  }
  for (const auto& [name, why] : r.skipped_entries) {
    io::Json f;
    f["file"] = name;
    f["reason"] = why;
    f["pose"] = "none (not a readable file)";
    files.push(f);
  }
  return files;
}

io::Json driveSpans(const std::vector<DriveSpan>& spans) {
  io::Json drives = io::Json::array();
  for (const DriveSpan& d : spans) {
    io::Json e;
    e["input"] = d.input;
    e["first_scan"] = d.first_scan;
    e["scans"] = d.scans;
    e["keyframes"] = d.keyframes;
    e["placed_by"] = d.placed_by;
    e["loops_to_other_drives"] = d.loops_to_others;
    drives.push(e);
  }
  return drives;
}

io::Json registrations(const std::vector<ScanRecord>& scans) {
  io::Json per_scan = io::Json::array();
  for (size_t k = 0; k < scans.size(); ++k) {
    if (scans[k].skipped) continue;
    const OdometryStep& step = scans[k].step;
    io::Json e;
    e["scan"] = static_cast<std::int64_t>(k);
    e["decided_by"] = toString(step.decision);
    e["fitness"] = step.fitness;
    e["inlier_ratio"] = step.inlier_ratio;
    e["prior_radius"] = step.prior_radius;
    e["weakest_constraint"] = step.weakest_constraint;
    e["degenerate"] = step.degenerate;
    e["ambiguous"] = step.ambiguous;
    e["speed_jump"] = step.speed_jump;
    e["starts"] = step.starts;
    per_scan.push(e);
  }
  return per_scan;
}

io::Json loopAttempts(const std::vector<LoopAttempt>& attempts) {
  int accepted = 0;
  for (const LoopAttempt& l : attempts) accepted += l.accepted;
  io::Json loops;
  loops["tried"] = static_cast<std::int64_t>(attempts.size());
  loops["accepted"] = accepted;
  loops["rejected"] = static_cast<std::int64_t>(attempts.size()) - accepted;
  io::Json& list = loops["attempts"];
  list = io::Json::array();
  for (const LoopAttempt& l : attempts) {
    io::Json a;
    a["query_scan"] = l.query_scan;
    a["candidate_scan"] = l.candidate_scan;
    a["distance"] = l.distance;
    a["fitness"] = l.fitness;
    a["inlier_ratio"] = l.inlier_ratio;
    a["offset"] = l.offset;
    a["accepted"] = l.accepted;
    if (!l.accepted) a["reason"] = l.reason;
    a["seconds"] = l.seconds;
    a["round"] = l.round;
    list.push(a);
  }
  return loops;
}

// The status and its causes, as the report gives them.
void addStatus(io::Json& j, const MappingResult& r, const MappingStatus& status) {
  int degenerate = 0;
  for (const ScanRecord& s : r.scans) degenerate += s.step.degenerate;
  j["degenerate_registrations"] = degenerate;
  j["status"] = toString(status);
  j["degraded_share"] = status.degraded_share;
  j["degraded_scan_ranges"] = stringArray(status.ranges);
  j["lost_scan_ranges"] = stringArray(status.lost);
  io::Json& causes = j["degraded_causes"];
  causes["no_start_registered"] = status.unregistered;
  causes["two_places_alike"] = status.ambiguous;
  causes["speed_jumped_and_back"] = status.speed_jumps;
  causes["a_direction_open"] = status.open_direction;
}

void addFacts(io::Json& j, const MappingResult& r, const MappingConfig& config, const RunFacts& facts) {
  if (facts.gnss_given) {
    j["gnss_lines_skipped"] = static_cast<std::int64_t>(facts.gnss_skipped.size());
    if (r.gnss_used && facts.georef) {
      j["georef"]["lat"] = facts.georef->lat0;
      j["georef"]["lon"] = facts.georef->lon0;
      j["georef"]["alt"] = facts.georef->alt0;
    }
  }
  j["input"] = facts.input;
  j["map_points"] = static_cast<std::int64_t>(facts.map_points);
  j["map_tiles"] = facts.map_tiles;
  io::Json tile_seconds = io::Json::array();
  for (double seconds : facts.map_tile_seconds) tile_seconds.push(seconds);
  j["map_tile_seconds"] = tile_seconds;
  j["map_files"] = stringArray(facts.outputs.files);
  if (config.map.format.las) {
    j["las"]["crs"] = facts.outputs.las_crs;
    j["las"]["intensity_scale"] = facts.outputs.las_intensity_scale;
  }
  j["total_seconds"] = facts.total_seconds;
  j["scans_per_second"] = r.scans.size() / std::max(facts.total_seconds, 1e-9);
  j["peak_memory_mb"] = facts.peak_memory_mb;
  if (!facts.peak_memory_mb_after.empty()) {
    io::Json& after = j["peak_memory_mb_after"];
    after = io::Json::object();
    for (const auto& [phase, mb] : facts.peak_memory_mb_after) after[phase] = mb;
  }
}

// A scan whose place the odometry could not decide: none registered, two alike, or a speed that
// jumped and back. (A direction the geometry left open is the prior's, which is weaker, not lost.)
bool undecided(const ScanRecord& s) { return !s.skipped && (s.step.degraded || s.step.ambiguous || s.step.speed_jump); }

// Stretches where more than half of `window` consecutive registered scans are undecided: from
// the first undecided scan of such a window to the last, overlapping ones joined.
std::vector<std::string> lostRanges(const std::vector<ScanRecord>& scans, int window) {
  std::vector<size_t> registered;
  for (size_t k = 0; k < scans.size(); ++k)
    if (!scans[k].skipped) registered.push_back(k);
  std::vector<std::string> ranges;
  if (window <= 0 || registered.size() < static_cast<size_t>(window)) return ranges;
  const auto w = static_cast<size_t>(window);
  int in_window = 0;           // undecided scans among the last `window`
  long first = -1, last = -1;  // the lost stretch being built
  const auto close = [&]() {
    if (first < 0) return;
    ranges.push_back(rangeText(static_cast<size_t>(first), static_cast<size_t>(last)));
    first = last = -1;
  };
  for (size_t i = 0; i < registered.size(); ++i) {
    in_window += undecided(scans[registered[i]]);
    if (i >= w) in_window -= undecided(scans[registered[i - w]]);
    if (i + 1 < w || 2 * in_window <= window) continue;
    // This window is lost: its undecided scans extend the stretch, or start one.
    long lo = -1, hi = -1;
    for (size_t j = i + 1 - w; j <= i; ++j)
      if (undecided(scans[registered[j]])) {
        if (lo < 0) lo = static_cast<long>(registered[j]);
        hi = static_cast<long>(registered[j]);
      }
    if (first >= 0 && lo > last) close();
    if (first < 0) first = lo;
    last = std::max(last, hi);
  }
  close();
  return ranges;
}

}  // namespace

MappingStatus mappingStatus(const MappingResult& r, const RegistrationConfig& limits, int gnss_lines_skipped) {
  MappingStatus status;
  for (const ScanRecord& s : r.scans) {
    if (s.skipped) continue;
    ++status.registered;
    if (!s.weak()) continue;
    ++status.degraded_scans;
    if (s.step.degraded)
      ++status.unregistered;
    else if (s.step.ambiguous)
      ++status.ambiguous;
    else if (s.step.speed_jump)
      ++status.speed_jumps;
    else
      ++status.open_direction;
  }
  status.skipped_inputs = r.skippedScans() + static_cast<int>(r.skipped_entries.size()) + gnss_lines_skipped;
  status.partial = status.skipped_inputs > 0;
  status.degraded_share = status.registered ? static_cast<double>(status.degraded_scans) / status.registered : 0.0;
  status.ranges = weakRanges(r.scans);
  status.lost = lostRanges(r.scans, limits.lost_window);
  status.degraded = status.degraded_share > limits.max_degraded_share || !status.lost.empty();
  return status;
}

const char* toString(const MappingStatus& status) {
  return status.degraded ? "degraded" : status.partial ? "partial" : "ok";
}

io::Json mappingReport(const MappingResult& r, const MappingConfig& config, const RunFacts& facts) {
  const MappingStatus status = mappingStatus(r, config.registration, static_cast<int>(facts.gnss_skipped.size()));
  io::Json j = io::Json::object();
  int degraded = 0;
  for (const ScanRecord& s : r.scans) degraded += s.step.degraded;
  j["scans"] = static_cast<std::int64_t>(r.scans.size());
  j["skipped"] = r.skippedScans();
  j["skipped_files"] = skippedFiles(r);
  j["skipped_entries"] = static_cast<std::int64_t>(r.skipped_entries.size());
  j["keyframes"] = static_cast<std::int64_t>(r.keyframe_scans.size());
  j["degraded_registrations"] = degraded;
  j["deskewed_scans"] = r.deskewed_scans;
  j["chunks"] = r.chunks;
  j["chunk_workers"] = r.chunk_workers;
  if (!r.drives.empty()) j["drives"] = driveSpans(r.drives);
  addStatus(j, r, status);
  j["registrations"] = registrations(r.scans);
  j["loops"] = loopAttempts(r.loops);
  j["backend_solves"] = r.solves;
  j["loops_rejected_as_outliers"] = static_cast<std::int64_t>(r.outlier_loop_reasons.size());
  j["gnss_fixes_matched"] = r.gnss_matched;
  j["gnss_fixes_unmatched"] = r.gnss_unmatched;
  j["gnss_unmatched"] = stringArray(r.gnss_unmatched_reasons);
  j["loops_rejected"] = stringArray(r.outlier_loop_reasons);
  j["world_frame"] = r.gnss_used ? "ENU (see georef.yaml)" : "first scan";
  if (r.solves > 0) j["last_solve"] = io::solveReport(r.graph, r.solve_options, r.last_solve);
  io::Json& stages = j["stage_seconds"];
  stages = io::Json::object();
  for (const auto& [name, seconds] : r.stage_seconds) stages[name] = seconds;
  j["warnings"] = stringArray(r.warnings);
  addFacts(j, r, config, facts);
  return j;
}

std::vector<std::string> statusMessages(const MappingResult& result, const MappingStatus& status,
                                        const MappingConfig& config, bool allow_degraded) {
  std::vector<std::string> lines;
  for (const std::string& w : result.warnings) lines.push_back("warning: " + w);
  for (const ScanRecord& s : result.scans)
    if (s.skipped) lines.push_back("warning: skipped " + s.file.name + ": " + s.skip_reason);
  // The registration summary, always: a degraded run must not pass unnoticed.
  if (status.degraded_scans > 0) {
    lines.push_back(format("%s: %d of %d registered scans degraded or degenerate (%.1f%%, limit %.1f%%): scans %s",
                           status.degraded ? "error" : "warning", status.degraded_scans, status.registered,
                           100.0 * status.degraded_share, 100.0 * config.registration.max_degraded_share,
                           firstFew(status.ranges).c_str()));
    lines.push_back(
        format("  no start registered %d, two places matched alike %d, speed jumped and back %d, a direction open %d",
               status.unregistered, status.ambiguous, status.speed_jumps, status.open_direction));
  }
  if (!status.lost.empty()) {
    lines.push_back(
        format("error: the track is lost at scans %s: most of %d consecutive scans there were not "
               "registered, matched two places alike or jumped in speed (registration.lost_window)",
               firstFew(status.lost).c_str(), config.registration.lost_window));
  }
  if (!trusted(status)) {
    const std::string skipped = status.partial ? ", " + std::to_string(status.skipped_inputs) +
                                                     (status.skipped_inputs == 1 ? " input skipped" : " inputs skipped")
                                               : "";
    lines.push_back(std::string("error: the map is ") + toString(status) + " (report.json: \"status\": \"" +
                    toString(status) + "\"" + skipped + ")" +
                    (allow_degraded ? "" : "; exit code 3 (--allow-degraded for 0)"));
  }
  return lines;
}

}  // namespace barymap::frontend
