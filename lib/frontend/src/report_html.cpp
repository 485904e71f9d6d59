// Front end: report.html, the run's report for a person (see report.hpp). One self-contained file:
// inline CSS and SVG drawn here, a few lines of script that only check the page; nothing fetched.
#include <barymap/frontend/report.hpp>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <sstream>

namespace barymap::frontend {

namespace {

constexpr size_t kMaxPlotted = 4000;  // points per curve; longer runs are decimated (and say so)

// Every how many-th point is drawn for n.
size_t strideFor(size_t n) { return std::max<size_t>(1, (n + kMaxPlotted - 1) / kMaxPlotted); }

std::string escape(const std::string& text) {
  std::string out;
  for (char c : text) {
    if (c == '<')
      out += "&lt;";
    else if (c == '>')
      out += "&gt;";
    else if (c == '&')
      out += "&amp;";
    else if (c == '"')
      out += "&quot;";
    else
      out += c;
  }
  return out;
}

std::string num(double v, int digits = 4) {
  if (!std::isfinite(v)) return "nan";
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.*g", digits, v);
  return buf;
}

// How a scan's pose was decided, for colours and legends.
const char* kind(const ScanRecord& s) {
  if (s.skipped) return "skipped";
  if (s.step.degraded) return "degraded";
  if (s.step.degenerate) return "degenerate";
  if (s.step.decision == StepDecision::Retry) return "retry";
  return "scan";
}

const char* colour(const std::string& kind) {
  if (kind == "degraded") return "#d62728";
  if (kind == "degenerate") return "#9467bd";
  if (kind == "retry") return "#ff7f0e";
  if (kind == "skipped") return "#7f7f7f";
  return "#1f77b4";
}

// Scan index ranges "a-b" as pairs.
std::vector<std::pair<int, int>> parseRanges(const std::vector<std::string>& ranges) {
  std::vector<std::pair<int, int>> out;
  for (const std::string& r : ranges) {
    const size_t dash = r.find('-');
    const int a = std::stoi(r.substr(0, dash));
    out.emplace_back(a, dash == std::string::npos ? a : std::stoi(r.substr(dash + 1)));
  }
  return out;
}

// The status in words, with what the user can do about it.
std::string statusSection(const MappingResult& r, const MappingStatus& status, const MappingConfig& config) {
  std::ostringstream h;
  const std::string word = toString(status);
  h << "<section id=\"status\" class=\"status " << word << "\"><h2>Status: " << word << "</h2><p>";
  if (status.degraded) {
    h << status.degraded_scans << " of " << status.registered << " registered scans ("
      << num(100 * status.degraded_share, 3) << " %, the limit is "
      << num(100 * config.registration.max_degraded_share, 3)
      << " %) were degraded or degenerate: their poses come from the motion prior along at least one direction, so "
         "the map is not to be trusted there.";
    if (!status.lost.empty()) {
      h << " The track is lost at scans <span id=\"lost-ranges\">";
      for (size_t k = 0; k < status.lost.size(); ++k) h << (k ? ", " : "") << status.lost[k];
      h << "</span>: most of " << config.registration.lost_window
        << " consecutive scans there were not registered, matched two places alike or jumped in speed.";
    }
  } else if (status.partial)
    h << status.skipped_inputs << " input(s) were skipped: the map is built, but not from everything given.";
  else
    h << "Every scan was registered; " << status.degraded_scans << " degenerate or degraded ("
      << num(100 * status.degraded_share, 3) << " %, limit " << num(100 * config.registration.max_degraded_share, 3)
      << " %).";
  h << "</p>";
  if (!status.ranges.empty()) {
    h << "<p>Scans degraded or degenerate: <span id=\"degraded-ranges\">";
    for (size_t k = 0; k < status.ranges.size(); ++k) h << (k ? ", " : "") << status.ranges[k];
    h << "</span> (no start registered " << status.unregistered << ", two places matched alike " << status.ambiguous
      << ", speed jumped and back " << status.speed_jumps << ", a direction open " << status.open_direction << ").</p>";
  }
  if (!r.warnings.empty()) {
    h << "<ul class=\"warnings\">";
    for (const std::string& w : r.warnings) h << "<li>" << escape(w) << "</li>";
    h << "</ul>";
  }
  h << "</section>\n";
  return h.str();
}

// The trajectory from above, each step coloured by how it was decided, and the loops.
std::string mapSection(const MappingResult& r) {
  double xmin = 1e300, xmax = -1e300, ymin = 1e300, ymax = -1e300;
  std::vector<Eigen::Vector3d> drawn;
  for (const ScanRecord& s : r.scans) drawn.push_back(s.T_world.translation());
  for (const auto& f : r.gnss_residuals) drawn.push_back(f.enu);
  for (const Eigen::Vector3d& p : drawn)
    xmin = std::min(xmin, p.x()), xmax = std::max(xmax, p.x()), ymin = std::min(ymin, p.y()),
    ymax = std::max(ymax, p.y());
  // The drawing keeps the trajectory's aspect: 800 px along its longer side.
  const double span = std::max({xmax - xmin, ymax - ymin, 1.0}), size = 800.0, pad = 20.0;
  const double width = (xmax - xmin) / span * size + 2 * pad, height = (ymax - ymin) / span * size + 2 * pad;
  const auto sx = [&](const Eigen::Vector3d& p) { return num(pad + (p.x() - xmin) / span * size, 6); };
  const auto sy = [&](const Eigen::Vector3d& p) { return num(pad + (ymax - p.y()) / span * size, 6); };
  const auto px = [&](const Eigen::Vector3d& p) { return sx(p) + "," + sy(p); };
  std::ostringstream h;
  h << "<section id=\"map\"><h2>Trajectory from above</h2><p class=\"legend\">";
  for (const char* k : {"scan", "retry", "degenerate", "degraded", "skipped"})
    h << "<span style=\"color:" << colour(k) << "\">&#9632; " << k << "</span> ";
  h << "<span style=\"color:#2ca02c\">&#9473; accepted loop</span> <span style=\"color:#aaa\">&#9476; rejected "
       "loop</span> ("
    << num(span, 4) << " m across)</p>\n";
  h << "<svg viewBox=\"0 0 " << num(width, 6) << " " << num(height, 6) << "\" width=\"" << num(width, 6)
    << "\" id=\"trajectory\" data-steps=\"" << r.scans.size() << "\">\n";
  // Runs of equally decided steps, one polyline each (a 10,000-scan run stays a few hundred).
  const size_t n = r.scans.size(), stride = strideFor(n);
  for (size_t i = 1; i < n;) {
    const std::string kd = kind(r.scans[i]);
    size_t e = i;
    while (e + 1 < n && kind(r.scans[e + 1]) == kd) ++e;
    h << "<polyline class=\"step " << kd << "\" data-steps=\"" << e - i + 1 << "\" fill=\"none\" stroke=\""
      << colour(kd) << "\" stroke-width=\"2\" points=\"" << px(r.scans[i - 1].T_world.translation());
    for (size_t k = i; k <= e; k += stride) h << " " << px(r.scans[k].T_world.translation());
    if ((e - i) % stride != 0) h << " " << px(r.scans[e].T_world.translation());
    h << "\"><title>scans " << i << "-" << e << ": " << kd << "</title></polyline>\n";
    i = e + 1;
  }
  for (const LoopAttempt& l : r.loops) {
    if (l.query_scan >= static_cast<int>(r.scans.size()) || l.candidate_scan >= static_cast<int>(r.scans.size()))
      continue;
    const Eigen::Vector3d a = r.scans[l.query_scan].T_world.translation(),
                          b = r.scans[l.candidate_scan].T_world.translation();
    h << "<line class=\"loop " << (l.accepted ? "accepted" : "rejected") << "\" x1=\"" << sx(a) << "\" y1=\"" << sy(a)
      << "\" x2=\"" << sx(b) << "\" y2=\"" << sy(b) << "\" stroke=\"" << (l.accepted ? "#2ca02c" : "#bbb")
      << "\" stroke-width=\"" << (l.accepted ? 2 : 1) << "\"" << (l.accepted ? "" : " stroke-dasharray=\"4 3\"")
      << "><title>scan " << l.query_scan << " - scan " << l.candidate_scan << ": "
      << (l.accepted ? "accepted" : escape(l.reason)) << "</title></line>\n";
  }
  for (const auto& f : r.gnss_residuals)
    h << "<circle class=\"fix\" cx=\"" << sx(f.enu) << "\" cy=\"" << sy(f.enu)
      << "\" r=\"3\" fill=\"none\" stroke=\"#e377c2\"><title>GNSS fix at scan " << f.scan << ": " << num(f.residual, 3)
      << " m from the solved antenna</title></circle>\n";
  h << "</svg>";
  if (!r.gnss_residuals.empty()) {
    std::vector<double> residuals;
    for (const auto& f : r.gnss_residuals) residuals.push_back(f.residual);
    std::sort(residuals.begin(), residuals.end());
    h << "<p><span style=\"color:#e377c2\">&#9675; GNSS fix</span>: " << residuals.size()
      << " fused; distance of the solved antenna from its fix: median " << num(residuals[residuals.size() / 2], 3)
      << " m, largest " << num(residuals.back(), 3) << " m.</p>";
  }
  h << "</section>\n";
  return h.str();
}

// One plot over the scan index, degraded ranges shaded.
std::string plot(const std::string& id, const std::string& title, const std::vector<double>& values,
                 const std::vector<std::pair<int, int>>& degraded) {
  const double w = 800, hgt = 140, left = 60, top = 10;
  double lo = 1e300, hi = -1e300;
  for (double v : values)
    if (std::isfinite(v)) lo = std::min(lo, v), hi = std::max(hi, v);
  if (lo > hi) lo = 0, hi = 1;
  if (hi - lo < 1e-12) hi = lo + 1;
  const size_t n = values.size();
  const auto x = [&](double i) { return left + (n > 1 ? i / (n - 1) : 0.0) * w; };
  const auto y = [&](double v) { return top + (hi - v) / (hi - lo) * hgt; };
  std::ostringstream h;
  h << "<figure><figcaption>" << title << "</figcaption><svg class=\"plot\" id=\"" << id << "\" viewBox=\"0 0 "
    << w + left + 10 << " " << hgt + top + 25 << "\" width=\"" << w + left + 10 << "\">";
  for (const auto& [a, b] : degraded)
    h << "<rect class=\"degraded\" data-range=\""
      << (a == b ? std::to_string(a) : std::to_string(a) + "-" + std::to_string(b)) << "\" x=\"" << num(x(a - 0.5), 6)
      << "\" y=\"" << top << "\" width=\"" << num(std::max(x(b + 0.5) - x(a - 0.5), 1.0), 6) << "\" height=\"" << hgt
      << "\" fill=\"#d62728\" fill-opacity=\"0.15\"><title>scans " << a << "-" << b
      << " degraded or degenerate</title></rect>";
  h << "<line x1=\"" << left << "\" y1=\"" << top + hgt << "\" x2=\"" << left + w << "\" y2=\"" << top + hgt
    << "\" stroke=\"#888\"/><text x=\"" << left - 4 << "\" y=\"" << top + 8 << "\" text-anchor=\"end\">" << num(hi, 3)
    << "</text><text x=\"" << left - 4 << "\" y=\"" << top + hgt << "\" text-anchor=\"end\">" << num(lo, 3)
    << "</text><text x=\"" << left << "\" y=\"" << top + hgt + 18 << "\">0</text><text x=\"" << left + w << "\" y=\""
    << top + hgt + 18 << "\" text-anchor=\"end\">scan " << (n ? n - 1 : 0) << "</text>";
  const size_t stride = strideFor(n);
  h << "<polyline class=\"curve\" data-points=\"" << (n + stride - 1) / stride
    << "\" fill=\"none\" stroke=\"#1f77b4\" stroke-width=\"1.2\" points=\"";
  for (size_t i = 0; i < n; i += stride)
    if (std::isfinite(values[i])) h << num(x(static_cast<double>(i)), 6) << "," << num(y(values[i]), 6) << " ";
  h << "\"/></svg></figure>\n";
  return h.str();
}

std::string plotsSection(const MappingResult& r, const MappingStatus& status) {
  const size_t n = r.scans.size();
  std::vector<double> fitness(n), inliers(n), weakest(n), prior(n), step(n, NAN), speed(n, NAN);
  for (size_t i = 0; i < n; ++i) {
    const ScanRecord& s = r.scans[i];
    const double skip = s.skipped || s.step.decision == StepDecision::First ? NAN : 1.0;  // nothing registered
    fitness[i] = s.step.fitness * skip, inliers[i] = s.step.inlier_ratio * skip;
    weakest[i] = s.step.weakest_constraint * skip, prior[i] = s.step.prior_radius * skip;
    if (i > 0) {
      step[i] = (s.T_world.translation() - r.scans[i - 1].T_world.translation()).norm();
      const double dt = s.file.time - r.scans[i - 1].file.time;
      speed[i] = dt > 0 ? step[i] / dt : NAN;
    }
  }
  const auto degraded = parseRanges(status.ranges);
  std::ostringstream h;
  h << "<section id=\"plots\"><h2>Per scan</h2>";
  if (n > kMaxPlotted)
    h << "<p>" << n << " scans: one in " << strideFor(n) << " is plotted (report.json has them all).</p>";
  h << plot("fitness", "registration fitness (mean squared distance of matched points, m&#178;)", fitness, degraded)
    << plot("inlier-ratio", "inlier ratio (share of the scan's points matched)", inliers, degraded)
    << plot("weakest-constraint", "weakest constraint (1/3: every direction fixed alike; 0: one open)", weakest,
            degraded)
    << plot("prior-radius", "motion prior's uncertainty (m)", prior, degraded)
    << plot("step-length", "step length (m, optimised poses)", step, degraded)
    << plot("speed", "speed (m/s, optimised poses)", speed, degraded) << "</section>\n";
  return h.str();
}

std::string loopsSection(const MappingResult& r) {
  std::ostringstream h;
  int accepted = 0;
  for (const LoopAttempt& l : r.loops) accepted += l.accepted;
  h << "<section id=\"loops\"><h2>Loops: " << r.loops.size() << " tried, " << accepted
    << " accepted</h2><table><tr><th>query scan</th><th>candidate scan</th><th>distance m</th><th>fitness</th>"
       "<th>inlier ratio</th><th>verdict</th></tr>";
  for (const LoopAttempt& l : r.loops)
    h << "<tr class=\"" << (l.accepted ? "accepted" : "rejected") << "\"><td>" << l.query_scan << "</td><td>"
      << l.candidate_scan << "</td><td>" << num(l.distance) << "</td><td>" << num(l.fitness) << "</td><td>"
      << num(l.inlier_ratio) << "</td><td>" << (l.accepted ? "accepted" : escape(l.reason)) << "</td></tr>";
  h << "</table>";
  if (!r.outlier_loop_reasons.empty()) {
    h << "<p>Left out of the last solve as outliers:</p><ul>";
    for (const std::string& s : r.outlier_loop_reasons) h << "<li>" << escape(s) << "</li>";
    h << "</ul>";
  }
  h << "</section>\n";
  return h.str();
}

std::string runSection(const MappingResult& r, const MappingConfig& config, const RunFacts& facts) {
  std::ostringstream h;
  h << "<section id=\"run\"><h2>The run</h2><p>Input: " << escape(facts.input) << "; " << r.scans.size() << " scans, "
    << r.keyframe_scans.size() << " keyframes, " << r.chunks << " chunk(s); " << facts.map_points << " map points; "
    << num(facts.total_seconds, 4) << " s, peak memory " << num(facts.peak_memory_mb, 4) << " MB";
  const char* sep = " (by the end of ";
  for (const auto& [phase, mb] : facts.peak_memory_mb_after)
    h << sep << escape(phase) << ": " << num(mb, 4), sep = ", ";
  if (!facts.peak_memory_mb_after.empty()) h << ")";
  h << "; world frame: " << (r.gnss_used ? "ENU (georef.yaml)" : "the first scan's") << ".</p>";
  if (!r.chunk_spans.empty()) {
    h << "<table id=\"chunks\"><tr><th>scans</th><th>from</th><th>joined to the one before at scan</th></tr>";
    for (const auto& c : r.chunk_spans)
      h << "<tr><td>" << c.first_scan << "-" << c.last_scan << "</td><td>" << escape(c.source) << "</td><td>"
        << (c.joined_at >= 0 ? std::to_string(c.joined_at) : "(first)") << "</td></tr>";
    h << "</table>";
  }
  if (!r.drives.empty()) {
    h << "<table><tr><th>drive</th><th>input</th><th>first scan</th><th>scans</th><th>placed by</th>"
         "<th>loops to others</th></tr>";
    for (size_t d = 0; d < r.drives.size(); ++d)
      h << "<tr><td>" << d + 1 << "</td><td>" << escape(r.drives[d].input) << "</td><td>" << r.drives[d].first_scan
        << "</td><td>" << r.drives[d].scans << "</td><td>" << r.drives[d].placed_by << "</td><td>"
        << r.drives[d].loops_to_others << "</td></tr>";
    h << "</table>";
  }
  h << "<table><tr><th>stage</th><th>seconds</th></tr>";
  for (const auto& [stage, seconds] : r.stage_seconds)
    h << "<tr><td>" << escape(stage) << "</td><td>" << num(seconds) << "</td></tr>";
  h << "</table>";
  // The configuration: what differs from the defaults first, then all of it.
  std::istringstream used(toYaml(config)), defaults(toYaml(MappingConfig{}));
  std::string a, b, section, changed, all;
  while (std::getline(used, a)) {
    if (!std::getline(defaults, b)) b.clear();
    if (!a.empty() && a[0] != ' ') section = a;
    if (a != b && a[0] == ' ') changed += escape(section) + escape(a) + "\n";
    all += escape(a) + "\n";
  }
  h << "<h3>Configuration: differences from the defaults</h3><pre id=\"config-changes\">"
    << (changed.empty() ? "(none)\n" : changed) << "</pre><details><summary>All of it</summary><pre>" << all
    << "</pre></details></section>\n";
  return h.str();
}

// Checks, in the browser, that the page holds what it says: the steps drawn against the scans.
const char* kSelfCheck =
    "<script>\n"
    "(function () {\n"
    "  var drawn = 1;\n"
    "  document.querySelectorAll('#trajectory polyline.step').forEach(function (p) {\n"
    "    drawn += Number(p.dataset.steps);\n"
    "  });\n"
    "  var shaded = document.querySelectorAll('#fitness rect.degraded').length;\n"
    "  document.getElementById('self-check').textContent = 'scans drawn ' + drawn + ' of ' +\n"
    "      document.getElementById('trajectory').dataset.steps + ', shaded ranges ' + shaded + ', curves ' +\n"
    "      document.querySelectorAll('polyline.curve').length + '; the page parsed in ' +\n"
    "      Math.round(performance.now()) + ' ms';\n"
    "})();\n"
    "</script>\n";

}  // namespace

std::string mappingReportHtml(const MappingResult& result, const MappingConfig& config, const RunFacts& facts) {
  const MappingStatus status = mappingStatus(result, config.registration, static_cast<int>(facts.gnss_skipped.size()));
  std::ostringstream h;
  h << "<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\"><title>barymap report: " << escape(facts.input)
    << "</title>\n<style>body{font-family:sans-serif;margin:1.5em;max-width:900px;color:#222}"
       ".status{padding:.5em 1em;border-radius:6px}.status.ok{background:#e6f4ea}.status.partial{background:#fff4d6}"
       ".status.degraded{background:#fde7e7}table{border-collapse:collapse;font-size:90%}td,th{border:1px solid "
       "#ccc;padding:2px 6px}tr.rejected{color:#777}figure{margin:.5em 0}figcaption{font-size:90%}svg text{font-size:"
       "11px;fill:#555}pre{background:#f6f6f6;padding:.5em;overflow:auto}.check{font-size:80%;color:#888}</style></"
       "head><body>\n"
    << "<h1>barymap run report</h1><p class=\"check\">Page check: <span id=\"self-check\">(did not run)</span></p>\n"
    << statusSection(result, status, config) << mapSection(result) << plotsSection(result, status)
    << loopsSection(result) << runSection(result, config, facts) << kSelfCheck << "</body></html>\n";
  return h.str();
}

}  // namespace barymap::frontend
