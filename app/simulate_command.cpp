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
    "Ray-casts a rotating multi-beam LiDAR in a procedural town (ground, buildings, parked boxes,\n"
    "poles, clutter) along a rounded-rectangle route driven several laps, and writes\n"
    "OUT_DIR/scans/NNNNNN.pcd (sensor frame), ground_truth_kitti.txt (scan -> world, world = the\n"
    "first scan's frame), times.txt and gnss.csv (time,lat,lon,alt,sigma_h,sigma_v).\n"
    "Deterministic for a seed.\n"
    "\n"
    "options (defaults in brackets):\n"
    "  --scans N            number of scans [150]\n"
    "  --seed S             random seed [42]\n"
    "  --beams B            laser beams [32]\n"
    "  --fov-min DEG        lowest beam elevation [-25]\n"
    "  --fov-max DEG        highest beam elevation [3]\n"
    "  --azimuth-res DEG    horizontal resolution [0.4]\n"
    "  --max-range M        maximum range [80]\n"
    "  --range-noise M      Gaussian range noise [0.02]\n"
    "  --laps N             laps of the route [2]\n"
    "  --gnss-sigma-h M     horizontal GNSS noise [0.5]\n"
    "  --gnss-sigma-v M     vertical GNSS noise [1.0]\n"
    "  --quiet              no progress on stderr\n";
}

int runSimulate(int argc, char** argv) {
  return runCommand("simulate", kHelp, argc, argv, [&]() -> int {
    Args args(argc, argv, 2,
              {"--scans", "--seed", "--beams", "--fov-min", "--fov-max", "--azimuth-res", "--max-range",
               "--range-noise", "--laps", "--gnss-sigma-h", "--gnss-sigma-v"},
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
