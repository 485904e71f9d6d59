// App: `barymap optimize`: read a graph, solve it, write it and a report.
#include "cli.hpp"

#include <barymap/backend/cores.hpp>
#include <barymap/backend/optimize.hpp>
#include <barymap/io/atomic_file.hpp>
#include <barymap/io/gnss_io.hpp>
#include <barymap/io/graph_io.hpp>
#include <barymap/io/report.hpp>

#include <cstdio>
#include <filesystem>
#include <iostream>
#include <optional>
#include <utility>

namespace barymap::app {

using namespace barymap::backend;

namespace {
const char* kHelp =
    "usage: barymap optimize IN -o OUT [options]\n"
    "\n"
    "Optimises a 3D pose graph (g2o VERTEX_SE3:QUAT/EDGE_SE3:QUAT or TORO VERTEX3/EDGE3).\n"
    "OUT is written in g2o, or TORO when it ends in .graph or .toro, with the input's ids;\n"
    "the anchor keeps its input pose.\n"
    "\n"
    "options:\n"
    "  -o, --output FILE    output graph (required)\n"
    "  --mode MODE          linear (default: accurate, three linear solves) or paper (the\n"
    "                       paper's one-shot solve, rho and SVD frames, as published)\n"
    "  --linear-solver S    sparse Cholesky: auto (default: block, CHOLMOD in paper mode),\n"
    "                       block or cholmod\n"
    "  --refine N           up to N Gauss-Newton iterations on SE(3) after the linear solve\n"
    "  --prior-rounds N     linear mode: solve stage 2 N times, its frame prior re-centred on\n"
    "                       the last frames (default 1; each round one more triangular solve,\n"
    "                       closer to the optimum where loops are sparse)\n"
    "  --anchor ID          vertex held fixed (default: the first vertex in the file)\n"
    "  --report FILE        write a JSON report (times, objectives, rho, counts)\n"
    "  --gnss FILE          fuse GNSS fixes: CSV with header vertex,lat,lon,alt,sigma_h,sigma_v\n"
    "                       (alt may be empty); OUT is then in the local ENU frame at the origin,\n"
    "                       recorded in georef.yaml next to OUT\n"
    "  --gnss-origin LAT,LON,ALT  ENU origin (default: the first usable fix)\n"
    "  --lever-arm X,Y,Z    antenna position in the vertex frame, metres (default 0,0,0)\n"
    "  --utm                with --gnss, also write OUT.utm.csv (vertex,zone,hemisphere,easting,\n"
    "                       northing,alt)\n"
    "  --reject-outliers    drop edges that disagree with other paths between their nodes\n"
    "                       (parallel edges, 2- and 3-edge paths; IQR / chi-square); OUT keeps the\n"
    "                       accepted edges only, the report lists the rejected ones\n"
    "  --threads N          threads at most (default: the available cores; 1: serial, the same\n"
    "                       result)\n"
    "  --quiet              print errors only\n";

Eigen::Vector3d parseVector3(const std::string& text, const char* option) {
  Eigen::Vector3d v;
  char extra;
  if (std::sscanf(text.c_str(), "%lf,%lf,%lf%c", &v.x(), &v.y(), &v.z(), &extra) != 3 || !v.allFinite())
    throw UsageError(std::string(option) + " expects three numbers a,b,c, got '" + text + "'");
  return v;
}

struct Options {
  std::string input, output, report;
  OptimizeOptions optimize;
  bool quiet = false;
  bool utm = false;
  std::string gnss_file;
  std::optional<Eigen::Vector3d> gnss_origin;
  std::optional<long long> anchor_id;
};

Options parseOptions(int argc, char** argv) {
  Args args(argc, argv, 2,
            {"-o", "--output", "--mode", "--linear-solver", "--refine", "--prior-rounds", "--anchor", "--report",
             "--gnss", "--gnss-origin", "--lever-arm", "--threads"},
            {"--quiet", "--reject-outliers", "--utm", "--help", "-h"});
  if (args.positionals.size() != 1) throw UsageError("expected exactly one input graph");
  Options o;
  o.input = args.positionals[0];
  o.output = args.has("-o") ? args.get("-o") : args.get("--output");
  if (o.output.empty()) throw UsageError("an output file is required (-o OUT.g2o)");
  o.quiet = args.has("--quiet");
  o.utm = args.has("--utm");
  o.report = args.get("--report");
  namespace fs = std::filesystem;
  std::error_code ec;
  auto same = [&](const std::string& a, const std::string& b) {
    return fs::weakly_canonical(a, ec) == fs::weakly_canonical(b, ec);
  };
  if (!o.report.empty() && same(o.report, o.output))
    throw UsageError("--report and -o name the same file '" + o.output + "'");
  if (!o.report.empty() && same(o.report, o.input))
    throw UsageError("--report names the input graph '" + o.input + "'");
  SolveOptions& solve = o.optimize.solve;
  try {
    solve.mode = parseMode(args.get("--mode", "linear"));
    solve.linear_solver = parseLinearSolverType(args.get("--linear-solver", "auto"));
  } catch (const std::invalid_argument& e) {
    throw UsageError(e.what());
  }
  solve.refine_iterations = static_cast<int>(args.getInt("--refine", 0, 0, 1000));
  solve.frame_prior_rounds = static_cast<int>(args.getInt("--prior-rounds", 1, 1, 1000));
  if (args.has("--anchor")) o.anchor_id = args.getInt("--anchor", 0);
  if (args.has("--threads")) setMaxThreads(static_cast<int>(args.getInt("--threads", 0, 1, 1024)));
  o.optimize.reject_outliers = args.has("--reject-outliers");
  if (args.has("--lever-arm")) o.optimize.gnss.lever_arm = parseVector3(args.get("--lever-arm"), "--lever-arm");
  o.gnss_file = args.get("--gnss");
  if (args.has("--gnss-origin")) {
    o.gnss_origin = parseVector3(args.get("--gnss-origin"), "--gnss-origin");
    const std::string why = io::geodeticProblem(o.gnss_origin->x(), o.gnss_origin->y(), o.gnss_origin->z());
    if (!why.empty()) throw UsageError("--gnss-origin " + args.get("--gnss-origin") + ": " + why);
  }
  return o;
}

// GNSS fixes by vertex id, in ENU at the origin (the given one, or the first usable fix). Bad
// lines and unknown ids are skipped and listed.
struct Fixes {
  std::vector<GnssFix> enu;
  std::vector<std::string> skipped;
  io::Georeference georef;
};

Fixes readFixes(const Options& o, const PoseGraph& graph) {
  Fixes out;
  const io::GnssFile file = io::readGnssCsv(o.gnss_file, "vertex");
  out.skipped = file.skipped;
  std::vector<io::GeodeticFix> usable;
  for (const io::GeodeticFix& f : file.fixes) {
    if (!graph.hasId(f.vertex))
      out.skipped.push_back(o.gnss_file + ":" + std::to_string(f.line) + ": unknown vertex id " +
                            std::to_string(f.vertex));
    else
      usable.push_back(f);
  }
  if (o.gnss_origin) {
    out.georef.lat0 = o.gnss_origin->x(), out.georef.lon0 = o.gnss_origin->y(), out.georef.alt0 = o.gnss_origin->z();
  } else if (!usable.empty()) {
    out.georef = io::originAt(usable[0]);
  }
  for (const io::GeodeticFix& f : usable) {
    GnssFix fix = io::toEnuFix(f, out.georef);
    fix.node = graph.indexOf(f.vertex);
    out.enu.push_back(fix);
  }
  return out;
}

void printSolve(const Options& o, const PoseGraph& graph, const SolveResult& result, double solve_seconds) {
  const SolveOptions& options = o.optimize.solve;
  std::printf("mode %s, anchor id %lld\n", toString(options.mode),
              static_cast<long long>(graph.nodes()[options.anchor_index].id));
  for (const StageTime& s : result.stages) std::printf("  %-40s %9.4f s\n", s.name.c_str(), s.seconds);
  std::printf("solve: %.4f s\n", solve_seconds);
  std::printf("objective 0.5*chi2 (Logmap): before %.10g, after %.10g\n", result.objective_initial,
              result.objective_final);
  if (options.refine_iterations > 0)
    std::printf("refine: %d iterations, %s (linear stage gave %.10g)\n", result.refine_iterations_done,
                result.refine_converged ? "converged" : "not converged", result.objective_linear);
  std::printf("rho %.10g\n", result.rho);
}

void writeUtm(const std::string& path, const PoseGraph& graph, const io::Georeference& georef) {
  io::writeFileAtomically(path, [&](std::ostream& os) {
    os << "vertex,zone,hemisphere,easting,northing,alt\n";
    char buf[160];
    for (const Node& node : graph.nodes()) {
      int zone;
      bool north;
      double e, n, lat, lon, alt;
      georef.toUtm(node.T_world_node.translation(), zone, north, e, n);
      georef.toGeodetic(node.T_world_node.translation(), lat, lon, alt);
      std::snprintf(buf, sizeof buf, "%lld,%d,%s,%.4f,%.4f,%.4f\n", static_cast<long long>(node.id), zone,
                    north ? "N" : "S", e, n, alt);
      os << buf;
    }
  });
}

io::Json report(const Options& o, const io::LoadedGraph& loaded, const PoseGraph& input, const Fixes& fixes,
                const OptimizeResult& result, double parse_seconds, double solve_seconds) {
  io::Json report = io::solveReport(result.graph, o.optimize.solve, result.solve);
  report["input"] = o.input;
  report["output"] = o.output;
  report["parse_seconds"] = parse_seconds;
  report["solve_seconds"] = solve_seconds;
  report["dense_kernels"] = backend::denseKernelsName();
  report["warnings"] = static_cast<int>(loaded.warnings.size());
  if (!o.gnss_file.empty()) {
    io::Json& g = report["gnss"];
    g["used"] = static_cast<std::int64_t>(result.gnss_used ? fixes.enu.size() : 0);
    g["skipped"] = static_cast<std::int64_t>(fixes.skipped.size());
    io::Json& lines = g["skipped_lines"];
    lines = io::Json::array();
    for (const std::string& w : fixes.skipped) lines.push(w);
    if (result.gnss_used) {
      g["origin"]["lat"] = fixes.georef.lat0;
      g["origin"]["lon"] = fixes.georef.lon0;
      g["origin"]["alt"] = fixes.georef.alt0;
      g["frame"] = "ENU";
    }
  }
  if (o.optimize.reject_outliers) {
    io::Json& r = report["outlier_rejection"];
    r["seconds"] = result.outliers.seconds;
    r["rejected"] = result.outliers.rejected;
    io::Json& list = r["rejected_edges"];
    list = io::Json::array();
    for (int e = 0; e < input.numEdges(); ++e) {
      if (!result.outliers.verdicts[e].rejected) continue;
      io::Json item;
      item["from"] = input.nodes()[input.edges()[e].from].id;
      item["to"] = input.nodes()[input.edges()[e].to].id;
      item["reason"] = result.outliers.verdicts[e].reason;
      list.push(item);
    }
  }
  return report;
}

}  // namespace

int runOptimize(int argc, char** argv) {
  return runCommand("optimize", kHelp, argc, argv, [&]() -> int {
    Options o = parseOptions(argc, argv);
    Stopwatch watch;
    io::LoadedGraph loaded = io::readGraph(o.input);
    const double parse_seconds = watch.lap();
    const PoseGraph& graph = loaded.graph;
    if (!o.anchor_id && loaded.fixed_id) o.anchor_id = loaded.fixed_id;  // g2o's FIX names the held vertex
    if (o.anchor_id) {
      if (!graph.hasId(*o.anchor_id))
        throw UsageError("--anchor " + std::to_string(*o.anchor_id) + " is not a vertex of " + o.input);
      o.optimize.solve.anchor_index = graph.indexOf(*o.anchor_id);
    }
    if (!o.quiet) {
      std::printf("read %s: %d vertices, %d edges (%.3f s)\n", o.input.c_str(), graph.numNodes(), graph.numEdges(),
                  parse_seconds);
      const size_t shown = std::min<size_t>(loaded.warnings.size(), 10);
      for (size_t k = 0; k < shown; ++k) std::printf("warning: %s\n", loaded.warnings[k].c_str());
      if (loaded.warnings.size() > shown)
        std::printf(
            "warning: ... and %zu more (%d information matrices repaired, %d quaternions "
            "normalised)\n",
            loaded.warnings.size() - shown, loaded.repaired_information, loaded.normalised_quaternions);
    }
    watch.lap();
    const Fixes fixes = o.gnss_file.empty() ? Fixes{} : readFixes(o, graph);
    for (const std::string& w : fixes.skipped) std::fprintf(stderr, "warning: skipped GNSS fix: %s\n", w.c_str());
    // Only outlier rejection reads the input after the solve (its rejected edges); else it is
    // moved into the result, not copied.
    OptimizeResult result = o.optimize.reject_outliers ? optimize(graph, fixes.enu, o.optimize)
                                                       : optimize(std::move(loaded.graph), fixes.enu, o.optimize);
    const double solve_seconds = watch.lap();
    for (const std::string& w : result.warnings) std::fprintf(stderr, "warning: %s\n", w.c_str());
    if (result.solve.status == SolveStatus::Failed) {
      std::cerr << "barymap optimize: " << o.input << ": " << result.solve.message << "\n";
      return 1;
    }
    if (o.optimize.reject_outliers && !o.quiet)
      std::printf("outlier rejection: %d of %d edges rejected (%.4f s)\n", result.outliers.rejected, graph.numEdges(),
                  result.outliers.seconds);
    if (!o.quiet) printSolve(o, result.graph, result.solve, solve_seconds);
    if (!result.solve.message.empty()) std::fprintf(stderr, "warning: %s\n", result.solve.message.c_str());

    result.graph.setPoses(result.solve.T_world_node);
    io::writeGraph(o.output, result.graph, io::formatForPath(o.output));
    if (result.gnss_used) {
      const std::filesystem::path out_dir = std::filesystem::path(o.output).parent_path();
      io::writeGeoreference((out_dir / "georef.yaml").string(), fixes.georef);
      if (o.utm) writeUtm(o.output + ".utm.csv", result.graph, fixes.georef);
      if (!o.quiet)
        std::printf("GNSS: %zu fixes used, %zu skipped; world frame: ENU at %.8f, %.8f, %.3f\n", fixes.enu.size(),
                    fixes.skipped.size(), fixes.georef.lat0, fixes.georef.lon0, fixes.georef.alt0);
    }
    if (!o.report.empty()) {
      const std::string text = report(o, loaded, graph, fixes, result, parse_seconds, solve_seconds).dump();
      io::writeFileAtomically(o.report, [&](std::ostream& os) { os << text; });
    }
    if (!o.quiet) std::printf("wrote %s\n", o.output.c_str());
    return 0;
  });
}

}  // namespace barymap::app
