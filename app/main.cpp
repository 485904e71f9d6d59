// App: `barymap`, the command-line entry point. Dispatches to the subcommands; the mapping ones
// (map, map-chunk, merge, verify, assemble) are barymap-mapping's, beside this executable, so that the others start
// without loading PCL, MRPT and ROS.
#include "cli.hpp"

#include <unistd.h>

#include <cerrno>
#include <cstring>
#include <filesystem>
#include <iostream>

namespace {
const char* kUsage =
    "barymap: LiDAR mapping with a linear (barycentric) pose-graph back end\n"
    "\n"
    "usage: barymap <command> [options]\n"
    "\n"
    "commands:\n"
    "  map SCANS_DIR -o OUT_DIR     build an optimised map from a folder of scans\n"
    "  map-chunk SCANS_DIR --range A:B -o FRAG_DIR\n"
    "                               track one chunk of a sequence into a fragment\n"
    "  merge FRAG_DIR... -o OUT_DIR map from the fragments of a sequence\n"
    "  verify ROUND.jobs --part I   verify part of a merge's loop candidates (barymap-dask)\n"
    "  assemble TILES.jobs --part I assemble part of a merge's map tiles (barymap-dask)\n"
    "  simulate OUT_DIR             simulate a LiDAR sequence with ground truth and GNSS\n"
    "  optimize IN.g2o -o OUT.g2o   optimise a 3D pose graph (g2o or TORO)\n"
    "  eval EST GT                  ATE and RPE between two pose files (g2o, TUM, KITTI)\n"
    "  simulate-graph OUT.g2o       a synthetic pose graph with its ground truth\n"
    "\n"
    "`barymap <command> --help` describes a command's options; `barymap --version` the version.\n";

// This process becomes barymap-mapping with the same arguments (exit code, output and signals are
// then that program's).
int runMappingCommand(char** argv) {
  std::error_code ec;
  const std::filesystem::path self = std::filesystem::read_symlink("/proc/self/exe", ec);
  const std::filesystem::path helper = (ec ? std::filesystem::path(argv[0]) : self).parent_path() / "barymap-mapping";
  ::execv(helper.c_str(), argv);
  std::cerr << "barymap: cannot start " << helper.string() << " (the mapping commands): " << std::strerror(errno)
            << "\n";
  return 1;
}

}  // namespace

int main(int argc, char** argv) {
  if (argc < 2 || !std::strcmp(argv[1], "--help") || !std::strcmp(argv[1], "-h")) {
    std::cout << kUsage;
    return argc < 2 ? 2 : 0;
  }
  const std::string command = argv[1];
  if (command == "--version") {
    std::cout << "barymap " << BARYMAP_VERSION << "\n";
    return 0;
  }
  if (command == "map" || command == "map-chunk" || command == "merge" || command == "verify" || command == "assemble")
    return runMappingCommand(argv);
  if (command == "simulate") return barymap::app::runSimulate(argc, argv);
  if (command == "optimize") return barymap::app::runOptimize(argc, argv);
  if (command == "eval") return barymap::app::runEval(argc, argv);
  if (command == "simulate-graph") return barymap::app::runSimulateGraph(argc, argv);
  std::cerr
      << "barymap: unknown command '" << command << "'"
      << barymap::app::suggestion(command, {"map", "map-chunk", "merge", "verify", "assemble", "simulate", "optimize",
                                            "eval", "simulate-graph", "--version", "--help"})
      << "\ncommands: map, map-chunk, merge, simulate, optimize, eval, simulate-graph; `barymap --help` for more\n";
  return 2;
}
