// App: `barymap map`: a folder of scans to an optimised map; `barymap map-chunk` and `barymap merge`:
// the same in pieces, for many processes or machines.
#include "cli.hpp"

#include <barymap/backend/cores.hpp>
#include <barymap/backend/timing.hpp>
#include <barymap/frontend/fragment.hpp>
#include <barymap/frontend/loop_tasks.hpp>
#include <barymap/frontend/report.hpp>
#include <barymap/io/atomic_file.hpp>
#include <barymap/io/gnss_io.hpp>
#include <barymap/io/output_folder.hpp>
#include <barymap/io/scan_readers.hpp>
#ifdef BARYMAP_WITH_ROSBAG
#include <barymap/rosbag/bag_source.hpp>
#endif
#ifdef BARYMAP_WITH_ROSBAG2
#include <barymap/rosbag2/bag_source.hpp>
#endif
#ifdef BARYMAP_WITH_MRPT
#include "mrpt_module.hpp"
#endif

#include <sys/resource.h>

#include <algorithm>
#include <cctype>
#include <cstdio>
#include <filesystem>
#include <iostream>
#include <memory>
#include <optional>

namespace barymap::app {

using namespace barymap::backend;

namespace {
const char* kHelp =
    "usage: barymap map SCANS_DIR|DRIVE.bag|ROS2_BAG|DATASET.rawlog -o OUT_DIR [options]\n"
    "\n"
    "Registers the scans of SCANS_DIR (*.pcd, *.ply, KITTI *.bin, natural order), the\n"
    "sensor_msgs/PointCloud2 messages of a ROS 1 bag or a ROS 2 bag (its folder, or one .mcap or\n"
    ".db3 file; Livox CustomMsg too) or the 3D observations of an MRPT rawlog\n"
    "(CObservationPointCloud, CObservationVelodyneScan, CObservation3DRangeScan; scans with\n"
    "per-point time are deskewed) against a\n"
    "keyframe submap with PCL GICP, closes loops by proximity verified by registration, optimises\n"
    "the keyframe graph with the linear back end and writes to OUT_DIR:\n"
    "  map.pcd             merged map, binary PCD with intensity, world = the first scan's frame\n"
    "  map.ply, map.las    the same map as PLY and LAS 1.4 with --set map.format=pcd,ply,las;\n"
    "                      with --gnss map.las is in UTM (the origin's zone) and carries its CRS\n"
    "  poses_kitti.txt     one 3x4 scan->world pose per input scan, in input order\n"
    "  trajectory_tum.txt  the same as TUM (time x y z qx qy qz qw)\n"
    "  graph.g2o           the optimised keyframe graph (vertex id = scan index)\n"
    "  report.json         counts, loop attempts, per-stage times, peak memory\n"
    "  preview.png         top-down view: map, trajectory (red), accepted loops (green)\n"
    "  config_used.yaml    the configuration of this run\n"
    "\n"
    "options:\n"
    "  -o, --output DIR    output folder (created; files are replaced atomically)\n"
    "  --config FILE       YAML configuration (see config/default.yaml for every key)\n"
    "  --preset NAME       vehicle (road vehicles: turns of at most 60 deg/s, a keyframe every\n"
    "                      metre) or handheld (walking or jogging: at most 3 m/s); the defaults fit any\n"
    "                      carrier up to 40 m/s; --config and --set apply on top\n"
    "  --set KEY=VALUE     override one key, e.g. --set registration.method=icp (repeatable)\n"
    "  --gnss FILE         fuse GNSS fixes (CSV time,lat,lon,alt,sigma_h,sigma_v, alt may be\n"
    "                      empty), matched to keyframes by time (gnss.max_gap); the outputs are\n"
    "                      then in the local ENU frame at the first usable fix (georef.yaml)\n"
    "  --topic TOPIC       the bag's cloud topic (needed when it has several)\n"
    "  --gnss-topic TOPIC  fuse the bag's sensor_msgs/NavSatFix fixes instead of a CSV\n"
    "  --sensor-label L    the rawlog's 3D sensor (needed when it has several)\n"
    "  --simplemap         also map.simplemap: the keyframes at their optimised poses with their\n"
    "                      clouds, an mrpt::maps::CSimpleMap (MRPT, MOLA)\n"
    "  --utm               with GNSS, also trajectory_utm.csv (scan, time, zone, easting,\n"
    "                      northing, ellipsoidal height)\n"
    "  --allow-degraded    exit 0 even when the run is degraded or partial (see below)\n"
    "  --quiet             no progress on stderr\n"
    "\n"
    "A scan whose registration is not consistent with the motion bounds (motion.*) from any start\n"
    "is degraded: its pose comes from the motion prior. When more than\n"
    "registration.max_degraded_share of the scans are degraded, every output is still written but\n"
    "report.json says \"status\": \"degraded\" with the scan ranges, and the exit code is 3.\n"
    "When input was skipped (an unreadable scan, whose pose is interpolated; a bad GNSS line), the\n"
    "status is \"partial\", the skipped files are listed, and the exit code is 3 as well.\n"
    "\n"
    "Long sequences: --set scale.chunk_scans=100 tracks chunks of 100 scans on scale.workers threads\n"
    "(default: every core), joined where they meet, then searches loops and solves once; the poses do\n"
    "not depend on the number of workers (a folder only: bags and rawlogs are read in one pass).\n"
    "`barymap map-chunk` and `barymap merge` do the same in separate processes or on other machines.\n";

double peakMemoryMb() {
  rusage usage{};
  getrusage(RUSAGE_SELF, &usage);
  return usage.ru_maxrss / 1024.0;
}
}  // namespace

bool hasExtension(const std::string& path, const char* ext) { return io::lowerExtension(path) == ext; }

// A rosbag2 folder or file. A folder of scans is never one: it holds no metadata.yaml, .mcap or .db3.
bool isRos2Bag(const std::string& input) {
  const std::string ext = io::lowerExtension(input);
  if (!std::filesystem::is_directory(input)) return ext == ".mcap" || ext == ".db3";
#ifdef BARYMAP_WITH_ROSBAG2
  return rosbag2::isBag(input);
#else
  return std::filesystem::exists(std::filesystem::path(input) / "metadata.yaml");
#endif
}

// The scans to map: a folder, a ROS 1 or ROS 2 bag's cloud topic or an MRPT rawlog's 3D sensor.
std::unique_ptr<frontend::ScanSource> openInput(const std::string& input, const Args& args,
                                                const frontend::MappingConfig& config) {
  const bool file = !std::filesystem::is_directory(input);
  const bool bag = file && hasExtension(input, ".bag");
  const bool bag2 = isRos2Bag(input);
  const bool rawlog = file && hasExtension(input, ".rawlog");
  if (!bag && !bag2 && args.has("--topic"))
    throw UsageError("--topic is for ROS bags; '" + input + "' is not a .bag, .mcap or .db3 file or a rosbag2 folder");
  if (!bag && !bag2 && args.has("--gnss-topic"))
    throw UsageError("--gnss-topic is for ROS bags; '" + input +
                     "' is not a .bag, .mcap or .db3 file or a rosbag2 folder");
  if (!rawlog && args.has("--sensor-label"))
    throw UsageError("--sensor-label is for MRPT rawlogs; '" + input + "' is not a .rawlog file");
  if (rawlog) {
#ifdef BARYMAP_WITH_MRPT
    try {
      return openRawlog(input, args.get("--sensor-label"));
    } catch (const std::invalid_argument& e) {
      throw UsageError(e.what());  // the label: the message names the sensors there are
    }
#else
    throw std::runtime_error("'" + input +
                             "' is an MRPT rawlog, and this barymap was built without MRPT "
                             "(install libmrpt-dev, then rebuild)");
#endif
  }
  if (bag) {
#ifdef BARYMAP_WITH_ROSBAG
    try {
      return std::make_unique<rosbag::BagScanSource>(input, args.get("--topic"));
    } catch (const std::invalid_argument& e) {
      throw UsageError(e.what());  // the topic: the message names the ones that exist
    }
#else
    throw std::runtime_error("'" + input +
                             "' is a ROS bag, and this barymap was built without ROS bag support "
                             "(install librosbag-storage-dev and libsensor-msgs-dev, then rebuild)");
#endif
  }
  if (bag2) {
#ifdef BARYMAP_WITH_ROSBAG2
    try {
      return std::make_unique<rosbag2::BagScanSource>(input, args.get("--topic"));
    } catch (const std::invalid_argument& e) {
      throw UsageError(e.what());
    }
#else
    throw std::runtime_error("'" + input +
                             "' is a ROS 2 bag, and this barymap was built without ROS 2 bag support "
                             "(install libsqlite3-dev, libzstd-dev and liblz4-dev, then rebuild)");
#endif
  }
  return std::make_unique<frontend::FolderScanSource>(input, config.input.bin_fields);
}

// GNSS fixes from the CSV (--gnss) or a bag's NavSatFix topic (--gnss-topic).
io::GnssFile readFixes(const std::string& input, const Args& args, std::vector<std::string>& warnings) {
  if (args.has("--gnss")) return io::readGnssCsv(args.get("--gnss"), "time");
#ifdef BARYMAP_WITH_ROSBAG2
  if (isRos2Bag(input)) {
    try {
      rosbag2::BagFixes bag = rosbag2::readBagFixes(input, args.get("--gnss-topic"));
      warnings.insert(warnings.end(), bag.warnings.begin(), bag.warnings.end());
      return bag.file;
    } catch (const std::invalid_argument& e) {
      throw UsageError(e.what());
    }
  }
#endif
#ifdef BARYMAP_WITH_ROSBAG
  try {
    rosbag::BagFixes bag = rosbag::readBagFixes(input, args.get("--gnss-topic"));
    warnings.insert(warnings.end(), bag.warnings.begin(), bag.warnings.end());
    return bag.file;
  } catch (const std::invalid_argument& e) {
    throw UsageError(e.what());
  }
#else
  (void)input, (void)warnings;
  throw std::runtime_error("--gnss-topic needs ROS bag support, which this barymap was built without");
#endif
}

// The fixes of a GNSS file in the ENU frame at its first usable fix (`georef`), each skipped line
// reported on stderr and kept in `skipped`.
std::vector<frontend::TimedFix> enuFixes(const io::GnssFile& file, io::Georeference& georef,
                                         std::vector<std::string>& skipped) {
  skipped = file.skipped;
  for (const std::string& w : skipped) std::fprintf(stderr, "warning: skipped GNSS fix: %s\n", w.c_str());
  if (!file.fixes.empty()) georef = io::originAt(file.fixes.front());
  std::vector<frontend::TimedFix> fixes;
  for (const io::GeodeticFix& f : file.fixes) fixes.push_back({f.time, f.line, io::toEnuFix(f, georef)});
  return fixes;
}

// The configuration: defaults, then --preset, then --config, then --set (the later wins).
frontend::MappingConfig configFromArgs(const Args& args) {
  frontend::MappingConfig config;
  if (args.has("--preset")) {
    try {
      frontend::applyPreset(config, args.get("--preset"));
    } catch (const std::invalid_argument& e) {
      throw UsageError(std::string("--preset: ") + e.what());
    }
  }
  if (args.has("--config")) config = frontend::loadMappingConfig(args.get("--config"), config);
  // A bad --set is a usage error (exit 2); a bad --config file is bad input (exit 1).
  const auto sets = args.all.find("--set");
  for (const std::string& s : sets == args.all.end() ? std::vector<std::string>{} : sets->second) {
    try {
      frontend::applyOverride(config, s);
    } catch (const std::invalid_argument& e) {
      throw UsageError(e.what());
    }
  }
  return config;
}

// scale.workers bounds every part's threads, the back end's too (0: the available cores).
void useThreads(const frontend::ScaleConfig& scale) {
  if (scale.workers > 0) setMaxThreads(scale.workers);
}

// Progress on stderr at most every 2 s: "[TAG] done/total scans (..%), rate, ETA".
frontend::Progress progressPrinter(bool quiet, const Stopwatch& run_clock, const std::string& tag) {
  if (quiet) return {};
  auto since_print = std::make_shared<Stopwatch>();
  auto printed = std::make_shared<bool>(false);
  return [&run_clock, since_print, printed, tag](int done, int total) {
    if (done != total && *printed && since_print->elapsed() < 2.0) return;
    *printed = true;
    since_print->lap();
    const double elapsed = run_clock.elapsed();
    const double rate = done / std::max(elapsed, 1e-9);
    std::fprintf(stderr, "[%s] %d/%d scans (%.0f%%), %.1f scans/s, ETA %.0f s\n", tag.c_str(), done, total,
                 100.0 * done / total, rate, (total - done) / std::max(rate, 1e-9));
  };
}

const std::vector<std::string> kMapOutputs = {
    "map.pcd",    "map.ply",     "map.las",       "poses_kitti.txt",  "trajectory_tum.txt", "trajectory_utm.csv",
    "graph.g2o",  "preview.png", "map.simplemap", "config_used.yaml", "georef.yaml",        "report.json",
    "report.html"};

// Writes every output of a mapping run (map, poses, graph, report...) into `out`, prints the
// warnings and the summary, and returns the exit code (3 for a degraded or partial map).
// `georef`: the ENU origin when fixes were given (null without GNSS).
int finishRun(io::OutputFolder& out, frontend::MappingResult& result, const frontend::MappingConfig& config,
              const io::Georeference* georef, const std::vector<std::string>& gnss_skipped, const std::string& input,
              const std::string& out_dir, const Args& args, const Stopwatch& run_clock,
              const frontend::MapTaskFiles* tile_tasks = nullptr) {
  const bool quiet = args.has("--quiet");
  Stopwatch stage;
  std::vector<std::pair<std::string, double>> peak_after{{"mapping", peakMemoryMb()}};
  const frontend::AssembledMap map = frontend::assembleMap(result, config.map, config.scale.workers, tile_tasks);
  result.stage_seconds["map assembly"] += stage.lap();
  peak_after.emplace_back("map assembly", peakMemoryMb());
  frontend::MapOutputs written = frontend::writeMappingOutputs(out.staging(), result, map, config,
                                                               result.gnss_used ? georef : nullptr, args.has("--utm"));
#ifdef BARYMAP_WITH_MRPT
  if (args.has("--simplemap")) {
    writeSimpleMap(out.staged("map.simplemap"), result);
    written.files.push_back("map.simplemap");
  }
#endif
  if (args.has("--utm") && !result.gnss_used)
    result.warnings.push_back("--utm: the map is not georeferenced (too few GNSS fixes matched): no UTM outputs");
  io::writeFileAtomically(out.staged("config_used.yaml"), [&](std::ostream& os) { os << frontend::toYaml(config); });
  result.stage_seconds["write outputs"] += stage.lap();
  peak_after.emplace_back("write outputs", peakMemoryMb());
  const double total_seconds = run_clock.elapsed();

  if (result.gnss_used) io::writeGeoreference(out.staged("georef.yaml"), *georef);
  frontend::RunFacts facts;
  facts.input = input;
  facts.gnss_given = georef != nullptr;
  facts.georef = georef;
  facts.gnss_skipped = gnss_skipped;
  facts.map_points = map.size();
  facts.map_tiles = map.tiles();
  facts.map_tile_seconds = map.tileSeconds();
  facts.outputs = written;
  facts.total_seconds = total_seconds;
  facts.peak_memory_mb = peakMemoryMb();
  facts.peak_memory_mb_after = std::move(peak_after);
  if (config.map.report_html) {
    // Written before report.json, which comes last; it lists itself among the files.
    facts.outputs.files.push_back("report.html");
    const std::string html = frontend::mappingReportHtml(result, config, facts);
    io::writeFileAtomically(out.staged("report.html"), [&](std::ostream& os) { os << html; });
  }
  const std::string text = frontend::mappingReport(result, config, facts).dump();
  io::writeFileAtomically(out.staged("report.json"), [&](std::ostream& os) { os << text; });
  out.commit("report.json");

  const frontend::MappingStatus status =
      frontend::mappingStatus(result, config.registration, static_cast<int>(gnss_skipped.size()));
  const bool allow_degraded = args.has("--allow-degraded");
  for (const std::string& line : frontend::statusMessages(result, status, config, allow_degraded))
    std::fprintf(stderr, "%s\n", line.c_str());
  if (!quiet) {
    int accepted = 0;
    for (const auto& l : result.loops) accepted += l.accepted;
    std::printf("%zu scans (%d skipped), %zu keyframes, loops: %zu tried, %d accepted\n", result.scans.size(),
                result.skippedScans(), result.keyframe_scans.size(), result.loops.size(), accepted);
    std::printf("map: %zu points; %.1f s, %.1f scans/s, peak memory %.0f MB\n", static_cast<size_t>(map.size()),
                total_seconds, result.scans.size() / total_seconds, peakMemoryMb());
    std::string files;
    for (const std::string& f : facts.outputs.files) files += f + ", ";
    std::printf("wrote %s/{%sreport.json}\n", out_dir.c_str(), files.c_str());
  }
  return !frontend::trusted(status) && !allow_degraded ? 3 : 0;
}

int runMap(int argc, char** argv) {
  return runCommand("map", kHelp, argc, argv, [&]() -> int {
    const Stopwatch run_clock;
    Args args(
        argc, argv, 2,
        {"-o", "--output", "--config", "--preset", "--set", "--gnss", "--topic", "--gnss-topic", "--sensor-label"},
        {"--quiet", "--allow-degraded", "--utm", "--simplemap", "--help", "-h"});
#ifndef BARYMAP_WITH_MRPT
    if (args.has("--simplemap")) throw UsageError("--simplemap needs MRPT, which this barymap was built without");
#endif
    const bool with_gnss = args.has("--gnss") || args.has("--gnss-topic");
    if (args.has("--gnss") && args.has("--gnss-topic"))
      throw UsageError("--gnss and --gnss-topic: give one source of fixes");
    if (args.has("--utm") && !with_gnss)
      throw UsageError("--utm needs --gnss or --gnss-topic (UTM needs a georeferenced map)");
    if (args.positionals.size() != 1)
      throw UsageError("expected one input: a scan folder, a ROS 1 or ROS 2 bag or a .rawlog file");
    const std::string out_dir = args.has("-o") ? args.get("-o") : args.get("--output");
    if (out_dir.empty()) throw UsageError("an output folder is required (-o OUT_DIR)");
    const std::string scans_dir = args.positionals[0];
    std::error_code ec;
    if (std::filesystem::exists(out_dir) && std::filesystem::equivalent(out_dir, scans_dir, ec))
      throw UsageError("the output folder is the scan folder '" + scans_dir +
                       "': the next run would read map.pcd as a scan");
    const frontend::MappingConfig config = configFromArgs(args);
    useThreads(config.scale);
    const bool quiet = args.has("--quiet");

    const frontend::Progress progress = progressPrinter(quiet, run_clock, "map");
    std::vector<frontend::TimedFix> fixes;
    io::Georeference georef;
    std::vector<std::string> gnss_skipped;
    const std::unique_ptr<frontend::ScanSource> source = openInput(scans_dir, args, config);
    std::vector<std::string> input_warnings;
    if (with_gnss) fixes = enuFixes(readFixes(scans_dir, args, input_warnings), georef, gnss_skipped);
    // Taken before the work: a second run into the same folder is refused at once.
    io::OutputFolder out(out_dir, kMapOutputs);
    frontend::MappingResult result = frontend::runMapping(*source, config, progress, fixes);
    result.warnings.insert(result.warnings.begin(), input_warnings.begin(), input_warnings.end());
    return finishRun(out, result, config, with_gnss ? &georef : nullptr, gnss_skipped, scans_dir, out_dir, args,
                     run_clock);
  });
}

namespace {
const char* kChunkHelp =
    "usage: barymap map-chunk SCANS_DIR --range A:B -o FRAGMENT_DIR [options]\n"
    "       barymap map-chunk SCANS_DIR --plan --set scale.chunk_scans=N [options]\n"
    "\n"
    "Tracks scans A to B-1 of SCANS_DIR (0-based, in the order barymap map reads them) as one chunk\n"
    "of a chunked `barymap map` does (its odometry starts scale.chunk_overlap scans before A and\n"
    "runs on to the first keyframe at or after B) and writes a fragment: keyframe clouds, local\n"
    "poses, odometry edges, per-scan records, config_used.yaml and manifest.yaml (sizes and\n"
    "checksums, written last). `barymap merge` maps from the fragments of consecutive ranges.\n"
    "\n"
    "options:\n"
    "  --range A:B         the scans this fragment owns (B may be 'end')\n"
    "  --plan              print the ranges `barymap map` cuts the sequence into with\n"
    "                      scale.chunk_scans, one A:B per line (their fragments merge to its result)\n"
    "  -o, --output DIR    the fragment folder (created; replaced only once complete)\n"
    "  --config, --preset, --set   as for barymap map (every fragment of a map needs the same)\n"
    "  --gnss FILE         GNSS fixes (as for barymap map): those in the scans' time this fragment\n"
    "                      owns go with it; the merge georeferences the map and places each drive\n"
    "  --quiet             no progress on stderr\n";

const char* kMergeHelp =
    "usage: barymap merge FRAGMENT_DIR... -o OUT_DIR [--gnss FIXES.csv] [--allow-degraded] [--quiet]\n"
    "\n"
    "Joins the fragments of one sequence (barymap map-chunk, any order) where they meet, searches\n"
    "loops over the whole sequence, solves and writes every output of barymap map to OUT_DIR.\n"
    "Fragments of several scan folders are several drives (numbered in the order their first\n"
    "fragment is given): each is joined in its own frame, placed by the GNSS fixes its fragments\n"
    "carry (map-chunk --gnss) or by --transform, loops are searched between the drives too, and\n"
    "one map is solved; scans are named driveN/SCAN in the outputs.\n"
    "A fragment that is missing, incomplete or damaged, or made with another configuration is an\n"
    "error naming it. The configuration is the fragments'.\n"
    "\n"
    "options:\n"
    "  -o, --output DIR    output folder\n"
    "  --gnss FILE         fuse GNSS fixes (as for barymap map; one drive)\n"
    "  --transform FRAGMENT_DIR=X,Y,Z,ROLL,PITCH,YAW\n"
    "                      without GNSS: where the first scan of that fragment's drive is in the\n"
    "                      map (the first drive's first scan frame; metres, degrees, yaw-pitch-\n"
    "                      roll about z, y, x); repeat for each drive after the first\n"
    "  --utm               with --gnss, also trajectory_utm.csv\n"
    "  --allow-degraded    exit 0 even when the map is degraded or partial\n"
    "  --quiet             no summary on stdout\n"
    "  --verify-dir DIR    hand the loop candidates' verification and the map's tiles out: each\n"
    "                      round of the search is written to DIR/round-NNNN.jobs (DIR seen by\n"
    "                      every machine, as the fragments are) and waited for, part by part,\n"
    "                      from `barymap verify`, then the tiles to DIR/tiles.jobs, from\n"
    "                      `barymap assemble` (barymap-dask runs them as tasks); the same\n"
    "                      decisions and the same map as here\n"
    "  --verify-parts P    parts per round and of the tiles (default 1)\n"
    "  --verify-timeout S  seconds a round or the tiles wait for their parts before the merge\n"
    "                      fails (3600)\n";

const char* kVerifyHelp =
    "usage: barymap verify DIR/round-NNNN.jobs --part I\n"
    "\n"
    "Verifies part I of a round of a merge's loop candidates (merge --verify-dir: the jobs I,\n"
    "I + P, ... of its P parts) by registration, reading the keyframe clouds from the fragments,\n"
    "and writes DIR/round-NNNN.part-I.verdicts, whole or not at all. barymap-dask runs it.\n"
    "\n"
    "options:\n"
    "  --part I            the part (0 to P - 1)\n"
    "  --threads N         threads at most (default: the cores)\n";

const char* kAssembleHelp =
    "usage: barymap assemble DIR/tiles.jobs --part I\n"
    "\n"
    "Assembles part I of a merge's map tiles (merge --verify-dir: the tiles I, I + P, ... of its\n"
    "P parts), reading the keyframe clouds from the fragments, into DIR/tiles.part-I.voxels and\n"
    "DIR/tiles.part-I.index, each whole or not at all. barymap-dask runs it.\n"
    "\n"
    "options:\n"
    "  --part I            the part (0 to P - 1)\n"
    "  --threads N         threads at most (default: the cores)\n";

int parseScanIndex(const std::string& text, int n, const std::string& what) {
  if (text == "end") return n;
  size_t used = 0;
  int v = -1;
  try {
    v = std::stoi(text, &used);
  } catch (const std::exception&) {
    used = 0;
  }
  if (used != text.size() || v < 0) throw UsageError("--range: " + what + " '" + text + "' is not a scan index");
  return v;
}
}  // namespace

// FRAGMENT_DIR=X,Y,Z,ROLL,PITCH,YAW (metres, degrees) of --transform.
std::pair<std::string, Eigen::Isometry3d> parseTransform(const std::string& text) {
  const size_t eq = text.rfind('=');
  const std::string usage = "--transform '" + text + "': expected FRAGMENT_DIR=X,Y,Z,ROLL,PITCH,YAW";
  if (eq == std::string::npos || eq == 0) throw UsageError(usage);
  std::vector<double> v;
  std::stringstream ss(text.substr(eq + 1));
  for (std::string item; std::getline(ss, item, ',');) {
    size_t used = 0;
    double x = 0;
    try {
      x = std::stod(item, &used);
    } catch (const std::exception&) {
      used = 0;
    }
    if (used == 0 || used != item.size() || !std::isfinite(x))
      throw UsageError(usage + " ('" + item + "' is no number)");
    v.push_back(x);
  }
  if (v.size() != 6) throw UsageError(usage + " (" + std::to_string(v.size()) + " numbers)");
  const double deg = M_PI / 180.0;
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  T.linear() = (Eigen::AngleAxisd(v[5] * deg, Eigen::Vector3d::UnitZ()) *
                Eigen::AngleAxisd(v[4] * deg, Eigen::Vector3d::UnitY()) *
                Eigen::AngleAxisd(v[3] * deg, Eigen::Vector3d::UnitX()))
                   .toRotationMatrix();
  T.translation() = Eigen::Vector3d(v[0], v[1], v[2]);
  return {text.substr(0, eq), T};
}

int runMapChunk(int argc, char** argv) {
  return runCommand("map-chunk", kChunkHelp, argc, argv, [&]() -> int {
    const Stopwatch run_clock;
    Args args(argc, argv, 2, {"-o", "--output", "--config", "--preset", "--set", "--range", "--gnss"},
              {"--plan", "--quiet", "--help", "-h"});
    if (args.positionals.size() != 1) throw UsageError("expected one input: a scan folder");
    const std::string scans_dir = args.positionals[0];
    if (!std::filesystem::is_directory(scans_dir))
      throw UsageError("'" + scans_dir + "' is not a folder: fragments are made from a folder of scans");
    const frontend::MappingConfig config = configFromArgs(args);
    useThreads(config.scale);
    const frontend::FolderScanSource source(scans_dir, config.input.bin_fields);
    const int n = static_cast<int>(source.scans().files.size());
    if (args.has("--plan")) {
      if (config.scale.chunk_scans <= 0) throw UsageError("--plan needs scale.chunk_scans (--set scale.chunk_scans=N)");
      if (n == 0) throw std::runtime_error("no scans in '" + scans_dir + "'");
      for (const auto& [own, end] : frontend::chunkRanges(n, config.scale)) std::printf("%d:%d\n", own, end);
      return 0;
    }
    const std::string out_dir = args.has("-o") ? args.get("-o") : args.get("--output");
    if (out_dir.empty()) throw UsageError("a fragment folder is required (-o FRAGMENT_DIR)");
    if (!args.has("--range")) throw UsageError("--range A:B is required (the scans this fragment owns)");
    const std::string range = args.get("--range");
    const size_t colon = range.find(':');
    if (colon == std::string::npos) throw UsageError("--range '" + range + "' is not A:B");
    const int own = parseScanIndex(range.substr(0, colon), n, "start");
    const int end = parseScanIndex(range.substr(colon + 1), n, "end");
    if (own >= end || end > n)
      throw UsageError("--range " + range + ": not a range within the " + std::to_string(n) + " scans of '" +
                       scans_dir + "' (0:" + std::to_string(n) + ")");
    std::vector<io::GeodeticFix> fixes;
    if (args.has("--gnss")) {
      const io::GnssFile file = io::readGnssCsv(args.get("--gnss"), "time");
      for (const std::string& w : file.skipped) std::fprintf(stderr, "warning: skipped GNSS fix: %s\n", w.c_str());
      if (file.fixes.empty()) throw std::runtime_error("no usable GNSS fix in '" + args.get("--gnss") + "'");
      fixes = file.fixes;
    }
    frontend::writeFragment(source, config, own, end, out_dir,
                            progressPrinter(args.has("--quiet"), run_clock, "map-chunk"), fixes);
    if (!args.has("--quiet"))
      std::printf("wrote fragment %s (scans %d:%d of %d) in %.1f s\n", out_dir.c_str(), own, end, n,
                  run_clock.elapsed());
    return 0;
  });
}

int runVerify(int argc, char** argv) {
  return runCommand("verify", kVerifyHelp, argc, argv, [&]() -> int {
    Args args(argc, argv, 2, {"--part", "--threads"}, {"--help", "-h"});
    if (args.positionals.size() != 1) throw UsageError("expected one round file (DIR/round-NNNN.jobs)");
    if (!args.has("--part")) throw UsageError("--part is required");
    const int threads = static_cast<int>(args.getInt("--threads", 0, 0, 1024));
    if (threads > 0) setMaxThreads(threads);
    const std::string& path = args.positionals.front();
    const frontend::VerificationRound round = frontend::readVerificationRound(path);
    const int part = static_cast<int>(args.getInt("--part", 0, 0, round.parts - 1));
    frontend::verifyRoundPart(round, path, part, backend::maxThreads());
    return 0;
  });
}

int runAssemble(int argc, char** argv) {
  return runCommand("assemble", kAssembleHelp, argc, argv, [&]() -> int {
    Args args(argc, argv, 2, {"--part", "--threads"}, {"--help", "-h"});
    if (args.positionals.size() != 1) throw UsageError("expected one tiles file (DIR/tiles.jobs)");
    if (!args.has("--part")) throw UsageError("--part is required");
    const int threads = static_cast<int>(args.getInt("--threads", 0, 0, 1024));
    if (threads > 0) setMaxThreads(threads);
    const int part = static_cast<int>(args.getInt("--part", 0, 0, 1 << 20));
    try {
      frontend::assembleTilesPart(args.positionals.front(), part, backend::maxThreads());
    } catch (const std::invalid_argument& e) {
      throw UsageError(e.what());
    }
    return 0;
  });
}

int runMerge(int argc, char** argv) {
  return runCommand("merge", kMergeHelp, argc, argv, [&]() -> int {
    const Stopwatch run_clock;
    Args args(argc, argv, 2,
              {"-o", "--output", "--gnss", "--transform", "--verify-dir", "--verify-parts", "--verify-timeout"},
              {"--quiet", "--allow-degraded", "--utm", "--help", "-h"});
    if (args.positionals.empty()) throw UsageError("expected the fragment folders to merge");
    const std::string out_dir = args.has("-o") ? args.get("-o") : args.get("--output");
    if (out_dir.empty()) throw UsageError("an output folder is required (-o OUT_DIR)");
    frontend::MergeInputs inputs;
    std::vector<std::string> gnss_skipped;
    if (args.has("--gnss"))
      inputs.fixes = enuFixes(io::readGnssCsv(args.get("--gnss"), "time"), inputs.georef, gnss_skipped);
    const auto transforms = args.all.find("--transform");
    for (const std::string& t : transforms == args.all.end() ? std::vector<std::string>{} : transforms->second)
      if (!inputs.transforms.insert(parseTransform(t)).second) throw UsageError("--transform given twice: '" + t + "'");
    io::OutputFolder out(out_dir, kMapOutputs);
    frontend::MappingConfig config;
    std::optional<frontend::MapTaskFiles> tile_tasks;
    if (args.has("--verify-dir")) {
      const int parts = static_cast<int>(args.getInt("--verify-parts", 1, 1, 100000));
      const double timeout = args.getDouble("--verify-timeout", 3600, 1, 1e7);
      inputs.verifier = frontend::filesVerifier(config, args.get("--verify-dir"), parts, timeout);
      tile_tasks = frontend::MapTaskFiles{args.get("--verify-dir"), parts, timeout};
    }
    frontend::MappingResult result;
    try {
      result = frontend::mergeFragments(args.positionals, config, inputs);
    } catch (const std::invalid_argument& e) {
      throw UsageError(e.what());
    }
    std::string input;
    for (const std::string& p : args.positionals) input += (input.empty() ? "" : " ") + p;
    return finishRun(out, result, config, inputs.georeferenced ? &inputs.georef : nullptr, gnss_skipped, input, out_dir,
                     args, run_clock, tile_tasks ? &*tile_tasks : nullptr);
  });
}

}  // namespace barymap::app
