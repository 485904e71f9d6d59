// Front end: how good a mapping run is. Its status (ok, partial, degraded), the report.json
// `barymap map` writes, and the lines it prints about them: one definition, the same for a library
// user and the command line.
#pragma once

#include <barymap/frontend/map_export.hpp>
#include <barymap/frontend/mapping.hpp>
#include <barymap/io/gnss_io.hpp>
#include <barymap/io/json.hpp>

#include <string>
#include <utility>
#include <vector>

namespace barymap::frontend {

// Whether a run can be trusted: degraded when more than `max_degraded_share` of the registered
// scans were degraded or degenerate (registration.max_degraded_share); those scans as ranges "a-b".
// Partial when part of the input was skipped (unreadable scans, scan-named entries that are not
// files, unusable GNSS lines): the map is built, but not from everything the user gave.
struct MappingStatus {
  bool degraded = false;
  bool partial = false;
  int skipped_inputs = 0;  // skipped scans, entries and GNSS lines
  int degraded_scans = 0;  // degraded or degenerate, by cause (each scan counted once, first
                           // cause that applies):
  int unregistered = 0;    // degraded: no start registered consistently
  int ambiguous = 0;       // two places matched alike (OdometryStep::ambiguous)
  int speed_jumps = 0;     // a speed that jumped and jumped back (OdometryStep::speed_jump)
  int open_direction = 0;  // the geometry left a direction open (degenerate otherwise)
  int registered = 0;      // scans that were read (the share's denominator)
  double degraded_share = 0.0;
  std::vector<std::string> ranges;
  std::vector<std::string> lost;  // stretches where most of `lost_window` consecutive scans are
                                  // undecided: unregistered, ambiguous or a speed jump
};
// `limits`: registration.max_degraded_share, and registration.lost_window: a run with more than
// half of that many consecutive registered scans undecided (unregistered, ambiguous, a speed
// jump: not a direction left open, which the prior holds) is degraded too (0: not judged).
// `gnss_lines_skipped`: lines of the GNSS input that could not be used.
MappingStatus mappingStatus(const MappingResult& result, const RegistrationConfig& limits, int gnss_lines_skipped = 0);
// "degraded", "partial" or "ok", in that order of precedence.
const char* toString(const MappingStatus& status);
// Whether the outputs can be used as they are: neither degraded nor partial.
inline bool trusted(const MappingStatus& status) { return !status.degraded && !status.partial; }

// What the run's report says beyond the result: its input and outputs.
struct RunFacts {
  std::string input;                         // what was mapped (a folder, a bag, fragments)
  bool gnss_given = false;                   // fixes were given (--gnss, --gnss-topic, fragments')
  const io::Georeference* georef = nullptr;  // their ENU origin, when the map is georeferenced
  std::vector<std::string> gnss_skipped;     // unusable lines of the GNSS input
  size_t map_points = 0;
  int map_tiles = 1;                     // tiles the map was assembled in
  std::vector<double> map_tile_seconds;  // each tile's assembly (AssembledMap::tileSeconds)
  MapOutputs outputs;                    // the files written (report.json aside)
  double total_seconds = 0.0;
  double peak_memory_mb = 0.0;
  // The process's peak memory as it stood when each phase ended ("mapping", "map assembly",
  // "write outputs"): the phase where it last rose holds the peak.
  std::vector<std::pair<std::string, double>> peak_memory_mb_after;
};

// The report of a run: its status, scans, skipped files (with the reason), keyframes,
// interpolated and degraded scans, per-scan registration (who decided the pose, fitness, inlier
// ratio, the prior's uncertainty, starts tried), loop candidates tried/accepted/rejected with
// fitness, back-end solves and the last solve, per-stage seconds; then the facts of the run.
io::Json mappingReport(const MappingResult& result, const MappingConfig& config, const RunFacts& facts);

// report.html: the same for a person, one self-contained file (no network): the status in words
// and the warnings, the trajectory from above coloured by how each step was decided with the
// loops (accepted, rejected with the reason), per-scan plots (fitness, inlier ratio, weakest
// constraint, prior radius, step length, speed) with the degraded ranges shaded, the GNSS fixes
// and their residuals, the loop table, the chunks or fragments and where they were joined, stage
// times, memory and the configuration's differences from the defaults. Runs longer than
// 4,000 scans are decimated in the plots (said on the page).
std::string mappingReportHtml(const MappingResult& result, const MappingConfig& config, const RunFacts& facts);

// What a run must say about itself, one line each: the result's warnings, the scans skipped, the
// share degraded and why (a warning, or an error beyond the limit) and, for a map that cannot be
// trusted as it is, an error naming its status (`allow_degraded`: the exit code stays 0).
std::vector<std::string> statusMessages(const MappingResult& result, const MappingStatus& status,
                                        const MappingConfig& config, bool allow_degraded);

}  // namespace barymap::frontend
