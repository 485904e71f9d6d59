// I/O: solve reports.
#include <barymap/io/report.hpp>

namespace barymap::io {

using namespace barymap::backend;

Json solveReport(const PoseGraph& graph, const SolveOptions& options, const SolveResult& result) {
  Json j = Json::object();
  j["mode"] = toString(options.mode);
  j["status"] = toString(result.status);
  j["message"] = result.message;
  j["nodes"] = graph.numNodes();
  j["edges"] = graph.numEdges();
  j["anchor_id"] = graph.nodes().empty() ? std::int64_t{0} : graph.nodes()[options.anchor_index].id;
  j["rho"] = result.rho;
  j["objective_before"] = result.objective_initial;
  j["objective_linear"] = result.objective_linear;
  j["objective_after"] = result.objective_final;
  j["refine_iterations_requested"] = options.refine_iterations;
  if (options.mode == Mode::Linear) j["frame_prior_rounds"] = options.frame_prior_rounds;
  j["refine_iterations"] = result.refine_iterations_done;
  j["refine_converged"] = result.refine_converged;
  Json& stages = j["stages"];
  stages = Json::object();
  for (const StageTime& s : result.stages) stages[s.name] = s.seconds;
  return j;
}

}  // namespace barymap::io
