// App: `barymap optimize`: read a graph, solve it, write it and a report.
#include "cli.hpp"

#include <barymap/backend/gnss.hpp>
#include <barymap/backend/outliers.hpp>
#include <barymap/backend/solve.hpp>
#include <barymap/io/atomic_file.hpp>
#include <barymap/io/gnss_io.hpp>
#include <barymap/io/graph_io.hpp>
#include <barymap/io/report.hpp>

#include <chrono>
#include <cstdio>
#include <filesystem>
#include <iostream>

namespace barymap::app {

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
    "  --refine N           up to N Gauss-Newton iterations on SE(3) after the linear solve\n"
    "  --prior-rounds N     linear mode: solve stage 2 N times, its frame prior re-centred on\n"
    "                       the last frames (default 1; each round one more triangular solve,\n"
    "                       ~10 % of the default's time on sphere2500, closer to the optimum)\n"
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
    "  --quiet              print errors only\n";

Eigen::Vector3d parseVector3(const std::string& text, const char* option) {
  Eigen::Vector3d v;
  char extra;
  if (std::sscanf(text.c_str(), "%lf,%lf,%lf%c", &v.x(), &v.y(), &v.z(), &extra) != 3 || !v.allFinite())
    throw UsageError(std::string(option) + " expects three numbers a,b,c, got '" + text + "'");
  return v;
}

double secondsSince(std::chrono::steady_clock::time_point t0) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
}
}  // namespace

int runOptimize(int argc, char** argv) {
  return runCommand("optimize", kHelp, argc, argv, [&]() -> int {
    Args args(argc, argv, 2, {"-o", "--output", "--mode", "--refine", "--prior-rounds", "--anchor", "--report", "--gnss", "--gnss-origin", "--lever-arm"},
              {"--quiet", "--reject-outliers", "--utm", "--help", "-h"});
    if (args.positionals.size() != 1) throw UsageError("expected exactly one input graph");
    const std::string output = args.has("-o") ? args.get("-o") : args.get("--output");
    if (output.empty()) throw UsageError("an output file is required (-o OUT.g2o)");
    const bool quiet = args.has("--quiet");
    SolveOptions options;
    try {
      options.mode = parseMode(args.get("--mode", "linear"));
    } catch (const std::invalid_argument& e) {
      throw UsageError(e.what());
    }
    const long long refine = args.getInt("--refine", 0);
    if (refine < 0) throw UsageError("--refine must be 0 or more");
    options.refine_iterations = static_cast<int>(refine);
    const long long rounds = args.getInt("--prior-rounds", 1);
    if (rounds < 1 || rounds > 1000) throw UsageError("--prior-rounds must be between 1 and 1000");
    options.frame_prior_rounds = static_cast<int>(rounds);

    const auto t_parse = std::chrono::steady_clock::now();
    io::LoadedGraph loaded = io::readGraph(args.positionals[0]);
    const double parse_seconds = secondsSince(t_parse);
    PoseGraph& graph = loaded.graph;
    if (args.has("--anchor")) {
      const long long id = args.getInt("--anchor", 0);
      if (!graph.hasId(id)) {
        std::cerr << "barymap optimize: --anchor " << id << " is not a vertex of "
                  << args.positionals[0] << "\n";
        return 2;
      }
      options.anchor_index = graph.indexOf(id);
    }
    if (!quiet) {
      std::printf("read %s: %d vertices, %d edges (%.3f s)\n", args.positionals[0].c_str(),
                  graph.numNodes(), graph.numEdges(), parse_seconds);
      const size_t shown = std::min<size_t>(loaded.warnings.size(), 10);
      for (size_t k = 0; k < shown; ++k) std::printf("warning: %s\n", loaded.warnings[k].c_str());
      if (loaded.warnings.size() > shown)
        std::printf("warning: ... and %zu more (%d information matrices repaired, %d quaternions "
                    "normalised)\n",
                    loaded.warnings.size() - shown, loaded.repaired_information,
                    loaded.normalised_quaternions);
    }

    const auto t_solve = std::chrono::steady_clock::now();
    OutlierReport outliers;
    const bool reject = args.has("--reject-outliers");
    if (reject) {
      outliers = findOutlierEdges(graph);
      if (!quiet) std::printf("outlier rejection: %d of %d edges rejected (%.4f s)\n", outliers.rejected,
                              graph.numEdges(), outliers.seconds);
    }
    const PoseGraph all_edges = reject ? graph : PoseGraph{};
    if (reject) graph = withoutRejectedEdges(all_edges, outliers);
    // GNSS: fixes to ENU at the origin, by vertex id; bad lines and unknown ids are skipped.
    std::vector<GnssFix> fixes;
    std::vector<std::string> gnss_skipped;
    io::Georeference georef;
    GnssOptions gnss_options;
    if (args.has("--lever-arm")) gnss_options.lever_arm = parseVector3(args.get("--lever-arm"), "--lever-arm");
    if (args.has("--gnss")) {
      const io::GnssFile file = io::readGnssCsv(args.get("--gnss"), "vertex");
      gnss_skipped = file.skipped;
      std::vector<io::GeodeticFix> usable;
      for (const io::GeodeticFix& f : file.fixes) {
        if (!graph.hasId(f.vertex))
          gnss_skipped.push_back(args.get("--gnss") + ":" + std::to_string(f.line) + ": unknown vertex id " + std::to_string(f.vertex));
        else
          usable.push_back(f);
      }
      if (!usable.empty()) {
        if (args.has("--gnss-origin")) {
          const Eigen::Vector3d o = parseVector3(args.get("--gnss-origin"), "--gnss-origin");
          georef.lat0 = o.x(), georef.lon0 = o.y(), georef.alt0 = o.z();
        } else {
          georef = io::originAt(usable[0]);
        }
      }
      for (const io::GeodeticFix& f : usable) {
        GnssFix fix = io::toEnuFix(f, georef);
        fix.node = graph.indexOf(f.vertex);
        fixes.push_back(fix);
      }
      for (const std::string& w : gnss_skipped) std::fprintf(stderr, "warning: skipped GNSS fix: %s\n", w.c_str());
      if (static_cast<int>(fixes.size()) < gnss_options.min_fixes) {
        std::fprintf(stderr, "warning: only %zu usable GNSS fixes (at least %d needed): solving without GNSS\n",
                     fixes.size(), gnss_options.min_fixes);
        fixes.clear();
      }
    }
    const bool with_gnss = !fixes.empty();
    const SolveResult result = with_gnss ? solveWithGnss(graph, fixes, options, gnss_options) : solve(graph, options);
    const double solve_seconds = secondsSince(t_solve);
    if (result.status == SolveStatus::Failed) {
      std::cerr << "barymap optimize: " << args.positionals[0] << ": " << result.message << "\n";
      return 1;
    }
    if (!quiet) {
      std::printf("mode %s, anchor id %lld\n", toString(options.mode),
                  static_cast<long long>(graph.nodes()[options.anchor_index].id));
      for (const StageTime& s : result.stages)
        std::printf("  %-40s %9.4f s\n", s.name.c_str(), s.seconds);
      std::printf("solve: %.4f s\n", solve_seconds);
      std::printf("objective 0.5*chi2 (Logmap): before %.10g, after %.10g\n",
                  result.objective_initial, result.objective_final);
      if (options.refine_iterations > 0)
        std::printf("refine: %d iterations, %s (linear stage gave %.10g)\n",
                    result.refine_iterations_done,
                    result.refine_converged ? "converged" : "not converged",
                    result.objective_linear);
      std::printf("rho %.10g\n", result.rho);
      if (!result.message.empty()) std::printf("note: %s\n", result.message.c_str());
    }

    graph.setPoses(result.T_world_node);
    io::writeGraph(output, graph, io::formatForPath(output));
    if (with_gnss) {
      const std::filesystem::path out_dir = std::filesystem::path(output).parent_path();
      io::writeGeoreference((out_dir / "georef.yaml").string(), georef);
      if (args.has("--utm")) {
        io::writeFileAtomically(output + ".utm.csv", [&](std::ostream& os) {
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
      if (!quiet) std::printf("GNSS: %zu fixes used, %zu skipped; world frame: ENU at %.8f, %.8f, %.3f\n", fixes.size(),
                              gnss_skipped.size(), georef.lat0, georef.lon0, georef.alt0);
    }
    if (args.has("--report")) {
      io::Json report = io::solveReport(graph, options, result);
      report["input"] = args.positionals[0];
      report["output"] = output;
      report["parse_seconds"] = parse_seconds;
      report["solve_seconds"] = solve_seconds;
      report["warnings"] = static_cast<int>(loaded.warnings.size());
      if (args.has("--gnss")) {
        io::Json& g = report["gnss"];
        g["used"] = static_cast<std::int64_t>(fixes.size());
        g["skipped"] = static_cast<std::int64_t>(gnss_skipped.size());
        io::Json& lines = g["skipped_lines"];
        lines = io::Json::array();
        for (const std::string& w : gnss_skipped) lines.push(w);
        if (with_gnss) {
          g["origin"]["lat"] = georef.lat0;
          g["origin"]["lon"] = georef.lon0;
          g["origin"]["alt"] = georef.alt0;
          g["frame"] = "ENU";
        }
      }
      if (reject) {
        io::Json& r = report["outlier_rejection"];
        r["seconds"] = outliers.seconds;
        r["rejected"] = outliers.rejected;
        io::Json& list = r["rejected_edges"];
        list = io::Json::array();
        for (int e = 0; e < all_edges.numEdges(); ++e) {
          if (!outliers.verdicts[e].rejected) continue;
          io::Json item;
          item["from"] = all_edges.nodes()[all_edges.edges()[e].from].id;
          item["to"] = all_edges.nodes()[all_edges.edges()[e].to].id;
          item["reason"] = outliers.verdicts[e].reason;
          list.push(item);
        }
      }
      const std::string text = report.dump();
      io::writeFileAtomically(args.get("--report"), [&](std::ostream& os) { os << text; });
    }
    if (!quiet) std::printf("wrote %s\n", output.c_str());
    return 0;
  });
}

}  // namespace barymap::app
