// A downstream program: builds a square loop, solves it with the installed library (solve(), and
// optimize() as the README shows it), and checks the answer against the truth. Exit code 0 only
// when the poses are recovered.
#include <barymap/backend/optimize.hpp>
#include <barymap/frontend/config.hpp>
#include <barymap/frontend/keyframe_graph.hpp>
#include <barymap/io/json.hpp>

#include <cmath>
#include <cstdio>

int main() {
  barymap::backend::PoseGraph graph;
  std::vector<Eigen::Isometry3d> truth;
  for (int k = 0; k < 8; ++k) {
    Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
    T.linear() = Eigen::AngleAxisd(M_PI / 4 * k, Eigen::Vector3d::UnitZ()).toRotationMatrix();
    T.translation() = Eigen::Vector3d(std::cos(M_PI / 4 * k), std::sin(M_PI / 4 * k), 0.1 * k);
    truth.push_back(T);
    graph.addNode(100 + k, Eigen::Isometry3d::Identity());
  }
  for (int k = 0; k < 8; ++k) {
    const int j = (k + 1) % 8;
    graph.addEdge(100 + k, 100 + j, truth[k].inverse() * truth[j], barymap::backend::Matrix6d::Identity());
  }
  graph.mutableNodes()[0].T_world_node = truth[0];
  const barymap::backend::SolveResult result = barymap::backend::solve(graph);
  double worst = 0.0;
  for (int k = 0; k < 8; ++k)
    worst = std::max(worst, (result.T_world_node[k].translation() - truth[k].translation()).norm());
  // The README's library example: optimize() with refinement and outlier rejection.
  barymap::backend::OptimizeOptions options;
  options.solve.refine_iterations = 5;
  options.reject_outliers = true;
  barymap::backend::OptimizeResult r = barymap::backend::optimize(graph, {}, options);
  if (r.solve.status == barymap::backend::SolveStatus::Failed) return 1;
  r.graph.setPoses(r.solve.T_world_node);
  for (int k = 0; k < 8; ++k)
    worst = std::max(worst, (r.graph.nodes()[k].T_world_node.translation() - truth[k].translation()).norm());
  // The front end from the package: the installed default configuration is the built-in one, and
  // a keyframe decision works.
  const barymap::frontend::MappingConfig installed = barymap::frontend::loadMappingConfig(BARYMAP_DEFAULT_CONFIG);
  if (barymap::frontend::toYaml(installed) != barymap::frontend::toYaml(barymap::frontend::MappingConfig{})) return 1;
  Eigen::Isometry3d step = Eigen::Isometry3d::Identity();
  step.translation().x() = 1.0;
  if (!barymap::frontend::isNewKeyframe(step, installed.keyframes)) return 1;
  barymap::io::Json report;
  report["worst_position_error"] = worst;
  std::printf("%s", report.dump().c_str());
  // Code written against the names before barymap::backend still builds (with a warning).
#pragma GCC diagnostic push
#pragma GCC diagnostic ignored "-Wdeprecated-declarations"
  const barymap::SolveResult old_names = barymap::solve(graph);
#pragma GCC diagnostic pop
  if (old_names.T_world_node.size() != result.T_world_node.size()) return 1;
  return result.status == barymap::backend::SolveStatus::Ok && worst < 1e-8 ? 0 : 1;
}
