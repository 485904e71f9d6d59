// App: `barymap simulate-graph`: a synthetic pose graph with its ground truth.
#include "cli.hpp"

#include <barymap/io/atomic_file.hpp>
#include <barymap/io/gnss_io.hpp>
#include <barymap/io/graph_io.hpp>
#include <barymap/sim/gnss_drive_sim.hpp>
#include <barymap/sim/pose_graph_sim.hpp>

#include <cstdio>
#include <iostream>

namespace barymap::app {

using namespace barymap::backend;

namespace {
const char* kHelp =
    "usage: barymap simulate-graph OUT.g2o [options]\n"
    "\n"
    "Writes a synthetic 3D pose graph: poses along a multi-lap path, odometry edges and loop\n"
    "edges between nearby poses of different laps, each measurement the true relative pose with\n"
    "Gaussian noise. Vertices are at dead reckoning. Deterministic for a seed.\n"
    "\n"
    "options:\n"
    "  --truth FILE          also write the ground-truth poses (g2o vertices and the same edges)\n"
    "  --poses N             number of poses (default 2000)\n"
    "  --laps N              laps of the path (default 3)\n"
    "  --radius M            lap radius in metres (default: grows with the poses, ~1 m steps)\n"
    "  --sigma-t M           translation noise per axis, metres (default 0.05)\n"
    "  --sigma-r RAD         rotation noise per axis, radians (default 0.01)\n"
    "  --seed S              random seed (default 42)\n"
    "  --drive FIXES.csv     instead: a 2 km drive with ~2 % odometry drift (no loops) and GNSS\n"
    "                        fixes every 10 m (sigma 1.5 m / 3 m) written to FIXES.csv\n"
    "                        (vertex,lat,lon,alt,sigma_h,sigma_v); --truth is then in ENU\n";
}

int runSimulateGraph(int argc, char** argv) {
  return runCommand("simulate-graph", kHelp, argc, argv, [&]() -> int {
    Args args(argc, argv, 2,
              {"--truth", "--poses", "--laps", "--radius", "--sigma-t", "--sigma-r", "--seed", "--drive"},
              {"--help", "-h"});
    if (args.positionals.size() != 1) throw UsageError("expected one output file");
    if (args.has("--drive")) {
      sim::GnssDriveOptions d;
      d.seed = static_cast<std::uint32_t>(args.getInt("--seed", 42, 0, 4294967295LL));
      const sim::GnssDrive drive = sim::simulateGnssDrive(d);
      io::writeGraph(args.positionals[0], drive.graph, io::GraphFormat::G2o);
      if (args.has("--truth")) {
        PoseGraph truth = drive.graph;
        truth.setPoses(drive.truth_enu);
        io::writeGraph(args.get("--truth"), truth, io::GraphFormat::G2o);
      }
      const io::Georeference georef{22.3364, 114.2655, 20.0};
      io::writeFileAtomically(args.get("--drive"), [&](std::ostream& os) {
        os << "vertex,lat,lon,alt,sigma_h,sigma_v\n";
        char buf[160];
        for (const GnssFix& f : drive.fixes) {
          double lat, lon, alt;
          georef.toGeodetic(f.enu, lat, lon, alt);
          std::snprintf(buf, sizeof buf, "%d,%.9f,%.9f,%.3f,%.2f,%.2f\n", f.node, lat, lon, alt, f.sigma_h, f.sigma_v);
          os << buf;
        }
      });
      std::printf("wrote %s: a %d-pose drive; %zu fixes in %s (ENU origin %.4f, %.4f, %.1f)\n",
                  args.positionals[0].c_str(), drive.graph.numNodes(), drive.fixes.size(), args.get("--drive").c_str(),
                  georef.lat0, georef.lon0, georef.alt0);
      return 0;
    }
    sim::PoseGraphSimOptions o;
    o.num_poses = static_cast<int>(args.getInt("--poses", 2000, 2, 10000000));
    o.laps = static_cast<int>(args.getInt("--laps", 3, 1, 1000));
    o.lap_radius =
        args.has("--radius") ? args.getDouble("--radius", 0.0, 1e-3, 1e6) : o.num_poses / (2.0 * M_PI * o.laps);
    o.loop_radius = std::max(2.0, 0.05 * o.lap_radius);
    o.sigma_translation = args.getDouble("--sigma-t", 0.05, 0.0, 100.0);
    o.sigma_rotation = args.getDouble("--sigma-r", 0.01, 0.0, 3.0);
    o.seed = static_cast<std::uint32_t>(args.getInt("--seed", 42, 0, 4294967295LL));
    sim::SimulatedPoseGraph simulated = sim::simulatePoseGraph(o);
    io::writeGraph(args.positionals[0], simulated.graph, io::GraphFormat::G2o);
    if (args.has("--truth")) {
      PoseGraph truth = simulated.graph;
      truth.setPoses(simulated.truth);
      io::writeGraph(args.get("--truth"), truth, io::GraphFormat::G2o);
    }
    std::printf("wrote %s: %d poses, %d odometry and %d loop edges\n", args.positionals[0].c_str(), o.num_poses,
                simulated.odometry_edges, simulated.loop_edges);
    return 0;
  });
}

}  // namespace barymap::app
