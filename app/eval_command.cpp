// App: `barymap eval`: ATE and RPE of an estimate against ground truth.
#include "cli.hpp"

#include <barymap/backend/metrics.hpp>
#include <barymap/io/trajectory_io.hpp>

#include <cstdio>
#include <iostream>

namespace barymap::app {

namespace {
const char* kHelp =
    "usage: barymap eval EST GT [--no-align]\n"
    "\n"
    "Prints the absolute trajectory error (RMSE of positions after SE(3) alignment of EST onto\n"
    "GT) and the relative pose error between consecutive poses. Files may be g2o (vertices are\n"
    "matched by id), TUM (matched by timestamp) or KITTI (matched by line).\n"
    "\n"
    "options:\n"
    "  --no-align   compare the positions as they are (no alignment)\n";
}

int runEval(int argc, char** argv) {
  return runCommand("eval", kHelp, argc, argv, [&]() -> int {
    Args args(argc, argv, 2, {}, {"--no-align", "--help", "-h"});
    if (args.positionals.size() != 2) throw UsageError("expected two pose files: EST GT");
    const io::Trajectory est = io::readTrajectory(args.positionals[0]);
    const io::Trajectory gt = io::readTrajectory(args.positionals[1]);
    std::vector<Eigen::Isometry3d> a, b;
    io::matchTrajectories(est, gt, a, b);
    const AbsoluteError ate = absoluteTrajectoryError(a, b, !args.has("--no-align"));
    const RelativeError rpe = relativePoseError(a, b, 1);
    std::printf("poses matched: %d\n", ate.count);
    std::printf("ATE rmse: %.6f m (max %.6f m)%s\n", ate.rmse, ate.max,
                args.has("--no-align") ? ", no alignment" : ", SE(3)-aligned");
    std::printf("RPE (consecutive): translation rmse %.6f m, rotation rmse %.6f deg\n",
                rpe.translation_rmse, rpe.rotation_rmse_deg);
    return 0;
  });
}

}  // namespace barymap::app
