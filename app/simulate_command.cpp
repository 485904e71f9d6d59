// App: `barymap simulate`: a synthetic LiDAR sequence with ground truth, times and GNSS.
#include "cli.hpp"

#include <barymap/sim/lidar_sim.hpp>

#include <cstdio>
#include <iostream>

namespace barymap::app {

namespace {
const char* kHelp =
    "usage: barymap simulate OUT_DIR [options]\n"
    "\n"
    "Ray-casts a rotating multi-beam LiDAR in a procedural world and writes\n"
    "OUT_DIR/scans/NNNNNN.pcd (sensor frame), ground_truth_kitti.txt (scan -> world, world = the\n"
    "first scan's frame), times.txt and gnss.csv (time,lat,lon,alt,sigma_h,sigma_v).\n"
    "Deterministic for a seed.\n"
    "\n"
    "Routes: `block` (default) drives a rounded rectangle around a town block (buildings, parked\n"
    "boxes, poles, clutter) several laps at 10 scans/s; `drive` is a vehicle on a circuit of long\n"
    "roads (--length x --width m) with guard rails, poles and trees, buildings only near the\n"
    "corners, starting from rest (or at --start-speed, as a recording cut from a longer one) and\n"
    "slowing for the corners; with --spacing it keeps one scan\n"
    "every that many metres (+-30 %, irregular in time), and the drive revisits its start once the\n"
    "scans cover more than the circuit.\n"
    "\n"
    "options (defaults in brackets):\n"
    "  --route block|drive  the route and its world [block]\n"
    "  --scans N            number of scans [150]\n"
    "  --seed S             random seed [42]\n"
    "  --beams B            laser beams [32]\n"
    "  --fov-min DEG        lowest beam elevation [-25]\n"
    "  --fov-max DEG        highest beam elevation [3]\n"
    "  --azimuth-res DEG    horizontal resolution [0.4]\n"
    "  --max-range M        maximum range [80]\n"
    "  --range-noise M      Gaussian range noise [0.02]\n"
    "  --range-noise-per-m M  more range noise per metre of range [0]\n"
    "  --dropout F          fraction of returns lost [0]\n"
    "  --blocked-sector DEG azimuth sector behind the sensor without returns [0]\n"
    "  --laps N             laps of the route (block, or drive without --spacing) [2]\n"
    "  --drive K            another drive of the same town (block): starts elsewhere, every other\n"
    "                       one the other way round, its own noise, K hours later [0]\n"
    "  --speed M/S          cruise speed (drive) [15]\n"
    "  --start-speed M/S    speed at the first scan (drive; 0: from rest) [0]\n"
    "  --spacing M          one scan every M metres (drive; 0: 10 scans/s) [0]\n"
    "  --stop S             stop once for S seconds, a third of the way (drive) [0]\n"
    "  --length M, --width M  size of the drive circuit [400, 150]\n"
    "  --sweep S            the sensor moves during its sweep of S seconds, points carry\n"
    "                       their time (PCD field t) (drive) [0]\n"
    "  --roadside F         density of roadside bushes and fences (drive; 0: a bare road\n"
    "                       with only rails, poles and trees) [1]\n"
    "  --gnss-sigma-h M     horizontal GNSS noise [0.5]\n"
    "  --gnss-sigma-v M     vertical GNSS noise [1.0]\n"
    "  --quiet              no progress on stderr\n";
}

int runSimulate(int argc, char** argv) {
  return runCommand("simulate", kHelp, argc, argv, [&]() -> int {
    Args args(argc, argv, 2,
              {"--scans",
               "--seed",
               "--beams",
               "--fov-min",
               "--fov-max",
               "--azimuth-res",
               "--max-range",
               "--range-noise",
               "--laps",
               "--gnss-sigma-h",
               "--gnss-sigma-v",
               "--route",
               "--range-noise-per-m",
               "--dropout",
               "--blocked-sector",
               "--speed",
               "--spacing",
               "--stop",
               "--length",
               "--width",
               "--roadside",
               "--sweep",
               "--drive",
               "--start-speed"},
              {"--quiet", "--help", "-h"});
    if (args.positionals.size() != 1) throw UsageError("expected one output folder");
    sim::LidarSimOptions o;
    o.scans = static_cast<int>(args.getInt("--scans", o.scans, 2, 1000000));
    o.seed = static_cast<std::uint32_t>(args.getInt("--seed", o.seed, 0, 4294967295LL));
    o.beams = static_cast<int>(args.getInt("--beams", o.beams, 1, 1024));
    o.vertical_fov_min_deg = args.getDouble("--fov-min", o.vertical_fov_min_deg, -90.0, 90.0);
    o.vertical_fov_max_deg = args.getDouble("--fov-max", o.vertical_fov_max_deg, -90.0, 90.0);
    o.azimuth_resolution_deg = args.getDouble("--azimuth-res", o.azimuth_resolution_deg, 0.01, 90.0);
    o.max_range = args.getDouble("--max-range", o.max_range, 1.0, 10000.0);
    o.range_noise = args.getDouble("--range-noise", o.range_noise, 0.0, 10.0);
    o.laps = static_cast<int>(args.getInt("--laps", o.laps, 1, 1000));
    o.drive = static_cast<std::uint32_t>(args.getInt("--drive", 0, 0, 1000));
    const std::string route = args.get("--route", "block");
    if (route != "block" && route != "drive") throw UsageError("--route must be block or drive, got '" + route + "'");
    o.route = route == "drive" ? sim::SimRoute::Drive : sim::SimRoute::Block;
    if (o.drive > 0 && o.route != sim::SimRoute::Block) throw UsageError("--drive is for the block route");
    o.range_noise_per_m = args.getDouble("--range-noise-per-m", o.range_noise_per_m, 0.0, 1.0);
    o.dropout = args.getDouble("--dropout", o.dropout, 0.0, 0.99);
    o.blocked_sector_deg = args.getDouble("--blocked-sector", o.blocked_sector_deg, 0.0, 270.0);
    o.speed = args.getDouble("--speed", o.speed, 0.1, 100.0);
    o.start_speed = args.getDouble("--start-speed", o.start_speed, 0.0, 100.0);
    if (o.start_speed > 0 && o.route != sim::SimRoute::Drive) throw UsageError("--start-speed is for the drive route");
    o.scan_spacing = args.getDouble("--spacing", o.scan_spacing, 0.0, 1000.0);
    o.stop_seconds = args.getDouble("--stop", o.stop_seconds, 0.0, 3600.0);
    o.drive_length = args.getDouble("--length", o.drive_length, 50.0, 1e5);
    o.drive_width = args.getDouble("--width", o.drive_width, 50.0, 1e5);
    o.roadside = args.getDouble("--roadside", o.roadside, 0.0, 10.0);
    o.sweep_seconds = args.getDouble("--sweep", o.sweep_seconds, 0.0, 1.0);
    o.gnss_sigma_h = args.getDouble("--gnss-sigma-h", o.gnss_sigma_h, 1e-3, 1000.0);
    o.gnss_sigma_v = args.getDouble("--gnss-sigma-v", o.gnss_sigma_v, 1e-3, 1000.0);
    if (o.vertical_fov_max_deg <= o.vertical_fov_min_deg) throw UsageError("--fov-max must be above --fov-min");
    const bool quiet = args.has("--quiet");
    const sim::LidarSimSequence seq = sim::simulateLidarSequence(args.positionals[0], o, [&](int done, int total) {
      if (!quiet && (done % 25 == 0 || done == total)) std::fprintf(stderr, "[simulate] %d/%d scans\n", done, total);
    });
    std::printf("wrote %d scans to %s/scans (path %.1f m), ground_truth_kitti.txt, times.txt, gnss.csv\n", o.scans,
                args.positionals[0].c_str(), seq.path_length);
    return 0;
  });
}

}  // namespace barymap::app
