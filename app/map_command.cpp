// App: `barymap map`: a folder of scans to an optimised map.
#include "cli.hpp"

#include <barymap/backend/timing.hpp>
#include <barymap/frontend/map_export.hpp>
#include <barymap/io/atomic_file.hpp>
#include <barymap/io/gnss_io.hpp>
#include <barymap/io/output_folder.hpp>
#include <barymap/io/report.hpp>
#ifdef BARYMAP_WITH_ROSBAG
#include <barymap/rosbag/bag_source.hpp>
#endif
#ifdef BARYMAP_WITH_MRPT
#include <barymap/mrpt/rawlog_source.hpp>
#endif

#include <sys/resource.h>

#include <algorithm>
#include <cctype>
#include <cstdio>
#include <filesystem>
#include <iostream>
#include <memory>

namespace barymap::app {

namespace {
const char* kHelp =
    "usage: barymap map SCANS_DIR|DRIVE.bag|DATASET.rawlog -o OUT_DIR [options]\n"
    "\n"
    "Registers the scans of SCANS_DIR (*.pcd, *.ply, KITTI *.bin, natural order), the\n"
    "sensor_msgs/PointCloud2 messages of a ROS 1 bag or the 3D observations of an MRPT rawlog\n"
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
    "  --topic TOPIC       the bag's PointCloud2 topic (needed when it has several)\n"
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
    "not depend on the number of workers (a folder only: bags and rawlogs are read in one pass).\n";

double peakMemoryMb() {
  rusage usage{};
  getrusage(RUSAGE_SELF, &usage);
  return usage.ru_maxrss / 1024.0;
}
}  // namespace

bool hasExtension(const std::string& path, const char* ext) {
  std::string e = std::filesystem::path(path).extension().string();
  std::transform(e.begin(), e.end(), e.begin(), [](unsigned char c) { return std::tolower(c); });
  return e == ext;
}

// The scans to map: a folder, a ROS 1 bag's PointCloud2 topic or an MRPT rawlog's 3D sensor.
std::unique_ptr<frontend::ScanSource> openInput(const std::string& input, const Args& args,
                                                const frontend::MappingConfig& config) {
  const bool file = !std::filesystem::is_directory(input);
  const bool bag = file && hasExtension(input, ".bag");
  const bool rawlog = file && hasExtension(input, ".rawlog");
  if (!bag && args.has("--topic")) throw UsageError("--topic is for ROS bags; '" + input + "' is not a .bag file");
  if (!bag && args.has("--gnss-topic")) throw UsageError("--gnss-topic is for ROS bags; '" + input + "' is not a .bag file");
  if (!rawlog && args.has("--sensor-label"))
    throw UsageError("--sensor-label is for MRPT rawlogs; '" + input + "' is not a .rawlog file");
  if (rawlog) {
#ifdef BARYMAP_WITH_MRPT
    try {
      return std::make_unique<mrpt::RawlogScanSource>(input, args.get("--sensor-label"));
    } catch (const std::invalid_argument& e) {
      throw UsageError(e.what());  // the label: the message names the sensors there are
    }
#else
    throw std::runtime_error("'" + input + "' is an MRPT rawlog, and this barymap was built without MRPT "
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
    throw std::runtime_error("'" + input + "' is a ROS bag, and this barymap was built without ROS bag support "
                             "(install librosbag-storage-dev and libsensor-msgs-dev, then rebuild)");
#endif
  }
  return std::make_unique<frontend::FolderScanSource>(input, config.input.bin_fields);
}

// GNSS fixes from the CSV (--gnss) or a bag's NavSatFix topic (--gnss-topic).
io::GnssFile readFixes(const std::string& input, const Args& args, std::vector<std::string>& warnings) {
  if (args.has("--gnss")) return io::readGnssCsv(args.get("--gnss"), "time");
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

int runMap(int argc, char** argv) {
  return runCommand("map", kHelp, argc, argv, [&]() -> int {
    const Stopwatch run_clock;
    Args args(argc, argv, 2, {"-o", "--output", "--config", "--preset", "--set", "--gnss", "--topic", "--gnss-topic",
               "--sensor-label"},
              {"--quiet", "--allow-degraded", "--utm", "--simplemap", "--help", "-h"});
#ifndef BARYMAP_WITH_MRPT
    if (args.has("--simplemap")) throw UsageError("--simplemap needs MRPT, which this barymap was built without");
#endif
    const bool with_gnss = args.has("--gnss") || args.has("--gnss-topic");
    if (args.has("--gnss") && args.has("--gnss-topic")) throw UsageError("--gnss and --gnss-topic: give one source of fixes");
    if (args.has("--utm") && !with_gnss) throw UsageError("--utm needs --gnss or --gnss-topic (UTM needs a georeferenced map)");
    if (args.positionals.size() != 1) throw UsageError("expected one input: a scan folder, a .bag or a .rawlog file");
    const std::string out_dir = args.has("-o") ? args.get("-o") : args.get("--output");
    if (out_dir.empty()) throw UsageError("an output folder is required (-o OUT_DIR)");
    const std::string scans_dir = args.positionals[0];
    std::error_code ec;
    if (std::filesystem::exists(out_dir) && std::filesystem::equivalent(out_dir, scans_dir, ec))
      throw UsageError("the output folder is the scan folder '" + scans_dir + "': the next run would read map.pcd as a scan");
    frontend::MappingConfig config;
    // Defaults, then the preset, then the file, then --set: the later wins.
    if (args.has("--preset")) {
      try {
        frontend::applyPreset(config, args.get("--preset"));
      } catch (const std::invalid_argument& e) {
        throw UsageError(std::string("--preset: ") + e.what());
      }
    }
    if (args.has("--config")) config = frontend::loadMappingConfig(args.get("--config"), config);
    // A bad --set is a usage error (exit 2); a bad --config file is bad input (exit 1).
    for (const std::string& s : args.all["--set"]) {
      try {
        frontend::applyOverride(config, s);
      } catch (const std::invalid_argument& e) {
        throw UsageError(e.what());
      }
    }
    const bool quiet = args.has("--quiet");

    Stopwatch since_print;
    bool printed = false;
    const frontend::Progress progress = [&](int done, int total) {
      if (quiet) return;
      if (done != total && printed && since_print.elapsed() < 2.0) return;
      printed = true;
      since_print.lap();
      const double elapsed = run_clock.elapsed();
      const double rate = done / std::max(elapsed, 1e-9);
      std::fprintf(stderr, "[map] %d/%d scans (%.0f%%), %.1f scans/s, ETA %.0f s\n", done, total,
                   100.0 * done / total, rate, (total - done) / std::max(rate, 1e-9));
    };
    std::vector<frontend::TimedFix> fixes;
    io::Georeference georef;
    std::vector<std::string> gnss_skipped;
    const std::unique_ptr<frontend::ScanSource> source = openInput(scans_dir, args, config);
    std::vector<std::string> input_warnings;
    if (with_gnss) {
      const io::GnssFile file = readFixes(scans_dir, args, input_warnings);
      gnss_skipped = file.skipped;
      for (const std::string& w : gnss_skipped) std::fprintf(stderr, "warning: skipped GNSS fix: %s\n", w.c_str());
      if (!file.fixes.empty()) georef = io::originAt(file.fixes.front());
      for (const io::GeodeticFix& f : file.fixes) fixes.push_back({f.time, f.line, io::toEnuFix(f, georef)});
    }
    // Taken before the work: a second run into the same folder is refused at once.
    io::OutputFolder out(out_dir, {"map.pcd", "map.ply", "map.las", "poses_kitti.txt", "trajectory_tum.txt",
                                   "trajectory_utm.csv", "graph.g2o", "preview.png", "map.simplemap", "config_used.yaml",
                                   "georef.yaml", "report.json"});
    frontend::MappingResult result = frontend::runMapping(*source, config, progress, fixes);
    result.warnings.insert(result.warnings.begin(), input_warnings.begin(), input_warnings.end());
    Stopwatch stage;
    frontend::Cloud::Ptr map = frontend::assembleMap(result, config.map.voxel_size);
    result.stage_seconds["map assembly"] += stage.lap();
    frontend::MapOutputs written = frontend::writeMappingOutputs(
        out.staging(), result, *map, config, result.gnss_used ? &georef : nullptr, args.has("--utm"));
#ifdef BARYMAP_WITH_MRPT
    if (args.has("--simplemap")) {
      mrpt::writeSimpleMap(out.staged("map.simplemap"), result);
      written.files.push_back("map.simplemap");
    }
#endif
    if (args.has("--utm") && !result.gnss_used)
      result.warnings.push_back("--utm: the map is not georeferenced (too few GNSS fixes matched): no UTM outputs");
    io::writeFileAtomically(out.staged("config_used.yaml"), [&](std::ostream& os) { os << frontend::toYaml(config); });
    result.stage_seconds["write outputs"] += stage.lap();
    const double total_seconds = run_clock.elapsed();

    if (result.gnss_used) io::writeGeoreference(out.staged("georef.yaml"), georef);
    io::Json report = frontend::mappingReport(result, config.registration.max_degraded_share);
    frontend::MappingStatus status = frontend::mappingStatus(result, config.registration.max_degraded_share);
    // Skipped GNSS lines are skipped input too.
    status.skipped_inputs += static_cast<int>(gnss_skipped.size());
    status.partial = status.skipped_inputs > 0;
    report["status"] = frontend::toString(status);
    if (with_gnss) {
      report["gnss_lines_skipped"] = static_cast<std::int64_t>(gnss_skipped.size());
      if (result.gnss_used) {
        report["georef"]["lat"] = georef.lat0;
        report["georef"]["lon"] = georef.lon0;
        report["georef"]["alt"] = georef.alt0;
      }
    }
    report["input"] = scans_dir;
    report["map_points"] = static_cast<std::int64_t>(map->size());
    report["map_files"] = io::Json::array();
    for (const std::string& f : written.files) report["map_files"].push(f);
    if (config.map.format.las) {
      report["las"]["crs"] = written.las_crs;
      report["las"]["intensity_scale"] = written.las_intensity_scale;
    }
    report["total_seconds"] = total_seconds;
    report["scans_per_second"] = result.scans.size() / total_seconds;
    report["peak_memory_mb"] = peakMemoryMb();
    const std::string text = report.dump();
    io::writeFileAtomically(out.staged("report.json"), [&](std::ostream& os) { os << text; });
    out.commit("report.json");

    int skipped = 0, accepted = 0, tried = static_cast<int>(result.loops.size());
    for (bool s : result.skipped) skipped += s;
    for (const auto& l : result.loops) accepted += l.accepted;
    for (const std::string& w : result.warnings) std::fprintf(stderr, "warning: %s\n", w.c_str());
    for (size_t k = 0; k < result.scans.size(); ++k)
      if (result.skipped[k])
        std::fprintf(stderr, "warning: skipped %s: %s\n", result.scans[k].name.c_str(), result.skip_reasons[k].c_str());
    // The registration summary, always: a degraded run must not pass unnoticed.
    std::string ranges;
    for (size_t k = 0; k < status.ranges.size() && k < 8; ++k) ranges += (k ? ", " : "") + status.ranges[k];
    if (status.ranges.size() > 8) ranges += ", ...";
    if (status.degraded_scans > 0)
      std::fprintf(stderr, "%s: %d of %zu registered scans degraded or degenerate (%.1f%%, limit %.1f%%): scans %s\n",
                   status.degraded ? "error" : "warning", status.degraded_scans,
                   result.scans.size() - static_cast<size_t>(skipped), 100.0 * status.degraded_share,
                   100.0 * config.registration.max_degraded_share, ranges.c_str());
    const bool trusted = !status.degraded && !status.partial;
    if (!trusted)
      std::fprintf(stderr, "error: the map is %s (report.json: \"status\": \"%s\"%s)%s\n", frontend::toString(status),
                   frontend::toString(status),
                   status.partial ? (", " + std::to_string(status.skipped_inputs) + " inputs skipped").c_str() : "",
                   args.has("--allow-degraded") ? "" : "; exit code 3 (--allow-degraded for 0)");
    if (!quiet) {
      std::printf("%zu scans (%d skipped), %zu keyframes, loops: %d tried, %d accepted\n", result.scans.size(),
                  skipped, result.keyframe_scans.size(), tried, accepted);
      std::printf("map: %zu points; %.1f s, %.1f scans/s, peak memory %.0f MB\n", map->size(), total_seconds,
                  result.scans.size() / total_seconds, peakMemoryMb());
      std::string files;
      for (const std::string& f : written.files) files += f + ", ";
      std::printf("wrote %s/{%sreport.json}\n", out_dir.c_str(), files.c_str());
    }
    return !trusted && !args.has("--allow-degraded") ? 3 : 0;
  });
}

}  // namespace barymap::app
