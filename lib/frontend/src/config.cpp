// Front end: the one place where the mapping configuration is parsed (yaml-cpp).
#include <barymap/frontend/config.hpp>
#include <barymap/io/json.hpp>
#include <barymap/io/suggest.hpp>

#include <yaml-cpp/yaml.h>

#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <functional>
#include <map>
#include <sstream>
#include <stdexcept>
#include <type_traits>

namespace barymap::frontend {

using namespace barymap::backend;

namespace {

// A table of every key: "section.key" -> setter from a YAML scalar, getter for printing, and the
// check of its range (every number has one, so that nothing absurd reaches the pipeline).
struct Field {
  std::function<void(MappingConfig&, const YAML::Node&)> set;
  std::function<std::string(const MappingConfig&)> get;
  std::function<std::string(const MappingConfig&)> problem = [](const MappingConfig&) { return std::string(); };
};

using io::roundTripText;

template <class Section, class V>
Field field(Section MappingConfig::*section_ptr, V Section::*member) {
  return Field{[section_ptr, member](MappingConfig& c, const YAML::Node& n) {
                 // A quoted value is a string, whatever it spells.
                 if (n.Tag() == "!") throw YAML::TypedBadConversion<V>(n.Mark());
                 (c.*section_ptr).*member = n.as<V>();
               },
               [section_ptr, member](const MappingConfig& c) {
                 const auto& v = (c.*section_ptr).*member;
                 if constexpr (std::is_same_v<V, bool>)
                   return std::string(v ? "true" : "false");
                 else if constexpr (std::is_floating_point_v<V>)
                   return roundTripText(v);
                 else
                   return std::to_string(v);
               }};
}

// A number within [lo, hi] (finite).
template <class Section, class V>
Field field(Section MappingConfig::*section_ptr, V Section::*member, double lo, double hi) {
  Field f = field(section_ptr, member);
  f.problem = [section_ptr, member, lo, hi](const MappingConfig& c) {
    const double v = static_cast<double>((c.*section_ptr).*member);
    if (v >= lo && v <= hi) return std::string();
    return "must be from " + roundTripText(lo) + " to " + roundTripText(hi) + ", got " + roundTripText(v);
  };
  return f;
}

// A field of an enumerated type: parsed from its name once, here, and printed by name.
template <class Section, class E>
Field enumField(Section MappingConfig::*section_ptr, E Section::*member, E (*parse)(const std::string&),
                const char* (*name)(E)) {
  return Field{
      [section_ptr, member, parse](MappingConfig& c, const YAML::Node& n) {
        (c.*section_ptr).*member = parse(n.as<std::string>());
      },
      [section_ptr, member, name](const MappingConfig& c) { return std::string(name((c.*section_ptr).*member)); }};
}

// Every key, its place in MappingConfig and its range: the one table the YAML reader, --set and
// toYaml() use.
const std::vector<std::pair<std::string, Field>> kFields = {
    {"input.min_range", field(&MappingConfig::input, &InputConfig::min_range, 0, 1e4)},
    {"input.max_range", field(&MappingConfig::input, &InputConfig::max_range, 1e-3, 1e4)},
    {"input.bin_fields", field(&MappingConfig::input, &InputConfig::bin_fields, 4, 5)},
    {"preprocess.voxel_size", field(&MappingConfig::preprocess, &PreprocessConfig::voxel_size, 1e-3, 100)},
    {"preprocess.outlier_removal", field(&MappingConfig::preprocess, &PreprocessConfig::outlier_removal)},
    {"preprocess.outlier_neighbors", field(&MappingConfig::preprocess, &PreprocessConfig::outlier_neighbors, 1, 1000)},
    {"preprocess.outlier_stddev", field(&MappingConfig::preprocess, &PreprocessConfig::outlier_stddev, 1e-2, 100)},
    {"preprocess.min_points", field(&MappingConfig::preprocess, &PreprocessConfig::min_points, 1, 1e7)},
    {"preprocess.deskew", field(&MappingConfig::preprocess, &PreprocessConfig::deskew)},
    {"registration.method",
     enumField(&MappingConfig::registration, &RegistrationConfig::method, &parseRegistrationMethod, &toString)},
    {"registration.max_correspondence_coarse",
     field(&MappingConfig::registration, &RegistrationConfig::max_correspondence_coarse, 1e-3, 1e3)},
    {"registration.max_correspondence_fine",
     field(&MappingConfig::registration, &RegistrationConfig::max_correspondence_fine, 1e-3, 1e3)},
    {"registration.max_iterations", field(&MappingConfig::registration, &RegistrationConfig::max_iterations, 1, 1e4)},
    {"registration.transformation_epsilon",
     field(&MappingConfig::registration, &RegistrationConfig::transformation_epsilon, 0, 1)},
    {"registration.max_source_points",
     field(&MappingConfig::registration, &RegistrationConfig::max_source_points, 10, 1e7)},
    {"registration.refine_source_points",
     field(&MappingConfig::registration, &RegistrationConfig::refine_source_points, 0, 1e7)},
    {"registration.submap_keyframes",
     field(&MappingConfig::registration, &RegistrationConfig::submap_keyframes, 1, 1000)},
    {"registration.max_correspondence_wide",
     field(&MappingConfig::registration, &RegistrationConfig::max_correspondence_wide, 1e-3, 1e3)},
    {"registration.step_gate", field(&MappingConfig::registration, &RegistrationConfig::step_gate, 1e-3, 1e4)},
    {"registration.retry_agreement",
     field(&MappingConfig::registration, &RegistrationConfig::retry_agreement, 1e-3, 1)},
    {"registration.min_inlier_ratio", field(&MappingConfig::registration, &RegistrationConfig::min_inlier_ratio, 0, 1)},
    {"registration.min_inlier_share", field(&MappingConfig::registration, &RegistrationConfig::min_inlier_share, 0, 1)},
    {"registration.min_constraint", field(&MappingConfig::registration, &RegistrationConfig::min_constraint, 0, 1)},
    {"registration.max_degraded_share",
     field(&MappingConfig::registration, &RegistrationConfig::max_degraded_share, 0, 1)},
    {"registration.lost_window", field(&MappingConfig::registration, &RegistrationConfig::lost_window, 0, 1000000)},
    {"registration.covariance_neighbors",
     field(&MappingConfig::registration, &RegistrationConfig::covariance_neighbors, 3, 1000)},
    {"registration.ndt_resolution",
     field(&MappingConfig::registration, &RegistrationConfig::ndt_resolution, 1e-3, 100)},
    {"registration.ndt_step_size", field(&MappingConfig::registration, &RegistrationConfig::ndt_step_size, 1e-4, 100)},
    {"motion.max_speed", field(&MappingConfig::motion, &MotionConfig::max_speed, 1e-3, 1e4)},
    {"motion.max_acceleration", field(&MappingConfig::motion, &MotionConfig::max_acceleration, 1e-3, 1e4)},
    {"motion.max_angular_rate_deg", field(&MappingConfig::motion, &MotionConfig::max_angular_rate_deg, 1e-3, 1e5)},
    {"motion.prior_horizon", field(&MappingConfig::motion, &MotionConfig::prior_horizon, 1e-3, 1e4)},
    {"keyframes.min_distance", field(&MappingConfig::keyframes, &KeyframeConfig::min_distance, 0, 1e4)},
    {"keyframes.min_rotation_deg", field(&MappingConfig::keyframes, &KeyframeConfig::min_rotation_deg, 0, 360)},
    {"loop_closure.enabled", field(&MappingConfig::loop_closure, &LoopClosureConfig::enabled)},
    {"loop_closure.search_radius", field(&MappingConfig::loop_closure, &LoopClosureConfig::search_radius, 1e-3, 1e5)},
    {"loop_closure.radius_per_travel",
     field(&MappingConfig::loop_closure, &LoopClosureConfig::radius_per_travel, 0, 1)},
    {"loop_closure.min_travel_gap", field(&MappingConfig::loop_closure, &LoopClosureConfig::min_travel_gap, 0, 1e7)},
    {"loop_closure.max_candidates", field(&MappingConfig::loop_closure, &LoopClosureConfig::max_candidates, 0, 1000)},
    {"loop_closure.submap_half_window",
     field(&MappingConfig::loop_closure, &LoopClosureConfig::submap_half_window, 0, 1000)},
    {"loop_closure.max_fitness", field(&MappingConfig::loop_closure, &LoopClosureConfig::max_fitness, 1e-9, 1e4)},
    {"loop_closure.min_inlier_ratio", field(&MappingConfig::loop_closure, &LoopClosureConfig::min_inlier_ratio, 0, 1)},
    {"loop_closure.max_offset", field(&MappingConfig::loop_closure, &LoopClosureConfig::max_offset, 1e-3, 1e5)},
    {"loop_closure.max_source_points",
     field(&MappingConfig::loop_closure, &LoopClosureConfig::max_source_points, 10, 1e7)},
    {"loop_closure.min_target_points",
     field(&MappingConfig::loop_closure, &LoopClosureConfig::min_target_points, 1, 1e7)},
    {"loop_closure.every_keyframes", field(&MappingConfig::loop_closure, &LoopClosureConfig::every_keyframes, 1, 1e6)},
    {"loop_closure.reject_outliers", field(&MappingConfig::loop_closure, &LoopClosureConfig::reject_outliers)},
    {"loop_closure.recheck_after_optimise",
     field(&MappingConfig::loop_closure, &LoopClosureConfig::recheck_after_optimise)},
    {"loop_closure.recheck_passes", field(&MappingConfig::loop_closure, &LoopClosureConfig::recheck_passes, 1, 100)},
    {"loop_closure.recheck_margin", field(&MappingConfig::loop_closure, &LoopClosureConfig::recheck_margin, 0, 1e5)},
    {"loop_closure.batch_queries", field(&MappingConfig::loop_closure, &LoopClosureConfig::batch_queries, 1, 1e6)},
    {"variance.translation_scale", field(&MappingConfig::variance, &VarianceConfig::translation_scale, 1e-9, 1e9)},
    {"variance.min_translation_variance",
     field(&MappingConfig::variance, &VarianceConfig::min_translation_variance, 1e-12, 1e6)},
    {"variance.rotation_per_translation",
     field(&MappingConfig::variance, &VarianceConfig::rotation_per_translation, 1e-9, 1e9)},
    {"variance.loop_variance_factor",
     field(&MappingConfig::variance, &VarianceConfig::loop_variance_factor, 1e-6, 1e6)},
    {"variance.degraded_fitness", field(&MappingConfig::variance, &VarianceConfig::degraded_fitness, 1e-9, 1e6)},
    {"backend.mode",
     enumField(&MappingConfig::backend, &BackendConfig::mode, &parseMode, &::barymap::backend::toString)},
    {"backend.linear_solver", enumField(&MappingConfig::backend, &BackendConfig::linear_solver, &parseLinearSolverType,
                                        &::barymap::backend::toString)},
    {"backend.refine_iterations", field(&MappingConfig::backend, &BackendConfig::refine_iterations, 0, 1000)},
    {"backend.frame_prior_rounds", field(&MappingConfig::backend, &BackendConfig::frame_prior_rounds, 1, 1000)},
    {"gnss.max_gap", field(&MappingConfig::gnss, &GnssConfig::max_gap, 1e-6, 1e6)},
    {"gnss.lever_x", field(&MappingConfig::gnss, &GnssConfig::lever_x, -1e3, 1e3)},
    {"gnss.lever_y", field(&MappingConfig::gnss, &GnssConfig::lever_y, -1e3, 1e3)},
    {"gnss.lever_z", field(&MappingConfig::gnss, &GnssConfig::lever_z, -1e3, 1e3)},
    {"map.voxel_size", field(&MappingConfig::map, &MapConfig::voxel_size, 1e-3, 100)},
    {"map.tile_size", field(&MappingConfig::map, &MapConfig::tile_size, 0, 1e6)},
    {"map.tile_memory_mb", field(&MappingConfig::map, &MapConfig::tile_memory_mb, 1, 1e6)},
    {"map.preview_size", field(&MappingConfig::map, &MapConfig::preview_size, 16, 4096)},
    {"map.report_html", field(&MappingConfig::map, &MapConfig::report_html)},
    {"map.format",
     Field{[](MappingConfig& c, const YAML::Node& n) { c.map.format = parseMapFormats(n.as<std::string>()); },
           [](const MappingConfig& c) { return toString(c.map.format); }}},
    {"scale.chunk_scans", field(&MappingConfig::scale, &ScaleConfig::chunk_scans, 0, 1e9)},
    {"scale.chunk_overlap", field(&MappingConfig::scale, &ScaleConfig::chunk_overlap, 1, 1e6)},
    {"scale.workers", field(&MappingConfig::scale, &ScaleConfig::workers, 0, 1024)},
    {"scale.spill_map_clouds", field(&MappingConfig::scale, &ScaleConfig::spill_map_clouds)},
    {"scale.spill_registration_clouds", field(&MappingConfig::scale, &ScaleConfig::spill_registration_clouds)},
};

const Field* find(const std::string& key) {
  for (const auto& [k, f] : kFields)
    if (k == key) return &f;
  return nullptr;
}

void setKey(MappingConfig& c, const std::string& key, const YAML::Node& value, const std::string& where) {
  const Field* f = find(key);
  if (!f) {
    std::vector<std::string> keys;
    for (const auto& entry : kFields) keys.push_back(entry.first);
    throw std::invalid_argument(where + "unknown configuration key '" + key + "'" + io::suggestion(key, keys));
  }
  if (!value.IsScalar()) throw std::invalid_argument(where + "configuration key '" + key + "' needs a single value");
  try {
    f->set(c, value);
  } catch (const std::invalid_argument& e) {  // an enumerated value that is not one of its names
    throw std::invalid_argument(where + "configuration key '" + key + "': " + e.what());
  } catch (const YAML::Exception&) {
    throw std::invalid_argument(where + "configuration key '" + key + "' has a value of the wrong type: '" +
                                value.Scalar() + "'");
  }
}

}  // namespace

const char* toString(RegistrationMethod method) {
  switch (method) {
    case RegistrationMethod::Gicp: return "gicp";
    case RegistrationMethod::Icp: return "icp";
    case RegistrationMethod::Plane: return "plane";
    case RegistrationMethod::Ndt: return "ndt";
  }
  return "gicp";
}

RegistrationMethod parseRegistrationMethod(const std::string& text) {
  if (text == "gicp") return RegistrationMethod::Gicp;
  if (text == "icp") return RegistrationMethod::Icp;
  if (text == "plane") return RegistrationMethod::Plane;
  if (text == "ndt") return RegistrationMethod::Ndt;
  throw std::invalid_argument("must be gicp, icp, plane or ndt, got '" + text + "'");
}

MapFormats parseMapFormats(const std::string& text) {
  MapFormats f{false, false, false};
  std::string word;
  int count = 0;
  const auto take = [&]() {
    const auto first = word.find_first_not_of(' '), last = word.find_last_not_of(' ');
    const std::string w = first == std::string::npos ? "" : word.substr(first, last - first + 1);
    bool* slot = w == "pcd" ? &f.pcd : w == "ply" ? &f.ply : w == "las" ? &f.las : nullptr;
    if (!slot)
      throw std::invalid_argument("must be pcd, ply or las (several: comma-separated), got '" + text + "'" +
                                  io::suggestion(w, {"pcd", "ply", "las"}));
    if (*slot) throw std::invalid_argument("names " + w + " twice in '" + text + "'");
    *slot = true;
    ++count;
    word.clear();
  };
  for (char ch : text) {
    if (ch == ',')
      take();
    else
      word += ch;
  }
  take();
  return f;
}

std::string toString(const MapFormats& f) {
  std::string s;
  for (const auto& [on, name] : {std::pair<bool, const char*>{f.pcd, "pcd"}, {f.ply, "ply"}, {f.las, "las"}})
    if (on) s += (s.empty() ? "" : ",") + std::string(name);
  return s;
}

namespace {
// Physical bounds of each carrier, not fits to a sequence (docs/design.md, "Presets").
const std::vector<std::pair<std::string, std::vector<std::string>>>& presets() {
  static const std::vector<std::pair<std::string, std::vector<std::string>>> table = {
      {"vehicle",
       {"motion.max_speed=40", "motion.max_acceleration=6", "motion.max_angular_rate_deg=60", "motion.prior_horizon=2",
        "keyframes.min_distance=1"}},
      {"handheld", {"motion.max_speed=3", "motion.max_acceleration=6", "motion.max_angular_rate_deg=180"}},
  };
  return table;
}
}  // namespace

std::vector<std::string> presetNames() {
  std::vector<std::string> names;
  for (const auto& [name, overrides] : presets()) names.push_back(name);
  return names;
}

std::vector<std::string> presetOverrides(const std::string& name) {
  for (const auto& [preset, overrides] : presets())
    if (preset == name) return overrides;
  throw std::invalid_argument("unknown preset '" + name + "' (expected vehicle or handheld)" +
                              io::suggestion(name, presetNames()));
}

void applyPreset(MappingConfig& config, const std::string& name) {
  for (const std::string& assignment : presetOverrides(name)) applyOverride(config, assignment);
}

SolveOptions solveOptions(const BackendConfig& backend) {
  SolveOptions options;
  options.mode = backend.mode;
  options.linear_solver = backend.linear_solver;
  options.refine_iterations = backend.refine_iterations;
  options.frame_prior_rounds = backend.frame_prior_rounds;
  return options;
}

MappingConfig loadMappingConfig(const std::string& path, MappingConfig config) {
  std::error_code ec;
  if (!std::filesystem::exists(path, ec))
    throw std::invalid_argument("configuration file '" + path + "' does not exist");
  if (std::filesystem::is_directory(path, ec))
    throw std::invalid_argument("configuration file '" + path + "' is a folder");
  YAML::Node root;
  try {
    root = YAML::LoadFile(path);
  } catch (const YAML::BadFile&) {
    throw std::invalid_argument("cannot read configuration file '" + path + "'");
  } catch (const YAML::ParserException& e) {
    throw std::invalid_argument(path + ": YAML syntax error: " + e.what());
  }
  if (root.IsNull()) return config;
  if (!root.IsMap()) throw std::invalid_argument(path + ": expected sections (a YAML map)");
  for (const auto& section : root) {
    const std::string name = section.first.as<std::string>();
    if (!section.second.IsMap()) throw std::invalid_argument(path + ": section '" + name + "' must be a map of keys");
    for (const auto& kv : section.second)
      setKey(config, name + "." + kv.first.as<std::string>(), kv.second, path + ": ");
  }
  validate(config);
  return config;
}

void applyOverride(MappingConfig& config, const std::string& assignment) {
  const auto eq = assignment.find('=');
  if (eq == std::string::npos || eq == 0)
    throw std::invalid_argument("--set expects section.key=value, got '" + assignment + "'");
  setKey(config, assignment.substr(0, eq), YAML::Load(assignment.substr(eq + 1)), "--set: ");
  validate(config);
}

void validate(const MappingConfig& c) {
  for (const auto& [key, f] : kFields) {
    const std::string problem = f.problem(c);
    if (!problem.empty()) throw std::invalid_argument("configuration key '" + key + "' " + problem);
  }
  if (c.input.min_range >= c.input.max_range)
    throw std::invalid_argument("configuration key 'input.min_range' must be below input.max_range");
  if (c.registration.max_correspondence_fine > c.registration.max_correspondence_coarse)
    throw std::invalid_argument(
        "configuration key 'registration.max_correspondence_fine' must not exceed max_correspondence_coarse");
  if (c.registration.max_correspondence_coarse > c.registration.max_correspondence_wide)
    throw std::invalid_argument(
        "configuration key 'registration.max_correspondence_coarse' must not exceed max_correspondence_wide");
  if (c.scale.chunk_scans != 0 && c.scale.chunk_scans < 2 * c.scale.chunk_overlap)
    throw std::invalid_argument(
        "configuration key 'scale.chunk_scans' must be 0 (no chunks) or at least twice "
        "scale.chunk_overlap, got " +
        std::to_string(c.scale.chunk_scans));
}

std::string toYaml(const MappingConfig& c) {
  std::ostringstream os;
  std::string section;
  for (const auto& [key, f] : kFields) {
    const auto dot = key.find('.');
    const std::string s = key.substr(0, dot);
    if (s != section) os << s << ":\n", section = s;
    os << "  " << key.substr(dot + 1) << ": " << f.get(c) << "\n";
  }
  return os.str();
}

}  // namespace barymap::frontend
