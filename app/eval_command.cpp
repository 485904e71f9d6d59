// App: `barymap eval`: ATE and RPE of an estimate against ground truth.
#include "cli.hpp"

#include <barymap/backend/metrics.hpp>
#include <barymap/io/trajectory_io.hpp>

#include <cstdio>
#include <iostream>

namespace barymap::app {

using namespace barymap::backend;

namespace {
const char* kHelp =
    "usage: barymap eval EST GT [--align se3|sim3|none]\n"
    "\n"
    "Prints the absolute trajectory error (RMSE of positions after aligning EST onto GT) and the\n"
    "relative pose error between consecutive poses. Files may be g2o (vertices are matched by id),\n"
    "TUM (matched by timestamp) or KITTI (matched by line: equal lengths needed).\n"
    "\n"
    "options:\n"
    "  --align se3    rotation and translation (default)\n"
    "  --align sim3   and a scale, for estimates whose scale is unknown or drifts (printed)\n"
    "  --align none   compare the positions as they are; --no-align is the same\n";
}

int runEval(int argc, char** argv) {
  return runCommand("eval", kHelp, argc, argv, [&]() -> int {
    Args args(argc, argv, 2, {"--align"}, {"--no-align", "--help", "-h"});
    if (args.positionals.size() != 2) throw UsageError("expected two pose files: EST GT");
    const std::string align = args.has("--no-align") ? "none" : args.get("--align", "se3");
    if (args.has("--no-align") && args.has("--align") && args.get("--align") != "none")
      throw UsageError("--no-align and --align " + args.get("--align") + " contradict each other");
    const Alignment alignment = choice<Alignment>(
        "--align", align, {{"se3", Alignment::Rigid}, {"sim3", Alignment::Similarity}, {"none", Alignment::None}});
    const io::Trajectory est = io::readTrajectory(args.positionals[0]);
    const io::Trajectory gt = io::readTrajectory(args.positionals[1]);
    std::vector<Eigen::Isometry3d> a, b;
    io::matchTrajectories(est, gt, a, b);
    const AbsoluteError ate = absoluteTrajectoryError(a, b, alignment);
    const RelativeError rpe = relativePoseError(a, b, 1);
    std::printf("poses matched: %d\n", ate.count);
    if (alignment == Alignment::Similarity)
      std::printf("ATE rmse: %.6f m (max %.6f m), Sim(3)-aligned, scale %.6f\n", ate.rmse, ate.max, ate.scale);
    else
      std::printf("ATE rmse: %.6f m (max %.6f m)%s\n", ate.rmse, ate.max,
                  alignment == Alignment::None ? ", no alignment" : ", SE(3)-aligned");
    std::printf("RPE (consecutive): translation rmse %.6f m, rotation rmse %.6f deg\n", rpe.translation_rmse,
                rpe.rotation_rmse_deg);
    return 0;
  });
}

}  // namespace barymap::app
