// Front end: the one place where the mapping configuration is parsed (yaml-cpp).
#include <barymap/frontend/config.hpp>

#include <yaml-cpp/yaml.h>

#include <functional>
#include <map>
#include <sstream>
#include <stdexcept>
#include <type_traits>

namespace barymap::frontend {

namespace {

// A table of every key: "section.key" -> setter from a YAML scalar, and getter for printing.
struct Field {
  std::function<void(MappingConfig&, const YAML::Node&)> set;
  std::function<std::string(const MappingConfig&)> get;
};

template <class Section, class V>
Field field(Section MappingConfig::*section_ptr, V Section::*member) {
  return Field{
      [section_ptr, member](MappingConfig& c, const YAML::Node& n) { (c.*section_ptr).*member = n.as<V>(); },
      [section_ptr, member](const MappingConfig& c) {
        std::ostringstream os;
        const auto& v = (c.*section_ptr).*member;
        if constexpr (std::is_same_v<V, bool>) os << (v ? "true" : "false");
        else os << v;
        return os.str();
      }};
}

// A field of an enumerated type: parsed from its name once, here, and printed by name.
template <class Section, class E>
Field enumField(Section MappingConfig::*section_ptr, E Section::*member, E (*parse)(const std::string&),
                const char* (*name)(E)) {
  return Field{[section_ptr, member, parse](MappingConfig& c, const YAML::Node& n) {
                 (c.*section_ptr).*member = parse(n.as<std::string>());
               },
               [section_ptr, member, name](const MappingConfig& c) { return std::string(name((c.*section_ptr).*member)); }};
}

const std::vector<std::pair<std::string, Field>>& fields() {
  static const std::vector<std::pair<std::string, Field>> table = {
      {"input.min_range", field(&MappingConfig::input, &InputConfig::min_range)},
      {"input.max_range", field(&MappingConfig::input, &InputConfig::max_range)},
      {"preprocess.voxel_size", field(&MappingConfig::preprocess, &PreprocessConfig::voxel_size)},
      {"preprocess.outlier_removal", field(&MappingConfig::preprocess, &PreprocessConfig::outlier_removal)},
      {"preprocess.outlier_neighbors", field(&MappingConfig::preprocess, &PreprocessConfig::outlier_neighbors)},
      {"preprocess.outlier_stddev", field(&MappingConfig::preprocess, &PreprocessConfig::outlier_stddev)},
      {"preprocess.min_points", field(&MappingConfig::preprocess, &PreprocessConfig::min_points)},
      {"registration.method", enumField(&MappingConfig::registration, &RegistrationConfig::method,
                                        &parseRegistrationMethod, &toString)},
      {"registration.max_correspondence_coarse", field(&MappingConfig::registration, &RegistrationConfig::max_correspondence_coarse)},
      {"registration.max_correspondence_fine", field(&MappingConfig::registration, &RegistrationConfig::max_correspondence_fine)},
      {"registration.max_iterations", field(&MappingConfig::registration, &RegistrationConfig::max_iterations)},
      {"registration.transformation_epsilon", field(&MappingConfig::registration, &RegistrationConfig::transformation_epsilon)},
      {"registration.max_source_points", field(&MappingConfig::registration, &RegistrationConfig::max_source_points)},
      {"registration.submap_keyframes", field(&MappingConfig::registration, &RegistrationConfig::submap_keyframes)},
      {"registration.step_gate", field(&MappingConfig::registration, &RegistrationConfig::step_gate)},
      {"registration.retry_agreement", field(&MappingConfig::registration, &RegistrationConfig::retry_agreement)},
      {"registration.first_stage_factor", field(&MappingConfig::registration, &RegistrationConfig::first_stage_factor)},
      {"registration.covariance_neighbors", field(&MappingConfig::registration, &RegistrationConfig::covariance_neighbors)},
      {"registration.ndt_resolution", field(&MappingConfig::registration, &RegistrationConfig::ndt_resolution)},
      {"registration.ndt_step_size", field(&MappingConfig::registration, &RegistrationConfig::ndt_step_size)},
      {"keyframes.min_distance", field(&MappingConfig::keyframes, &KeyframeConfig::min_distance)},
      {"keyframes.min_rotation_deg", field(&MappingConfig::keyframes, &KeyframeConfig::min_rotation_deg)},
      {"loop_closure.enabled", field(&MappingConfig::loop_closure, &LoopClosureConfig::enabled)},
      {"loop_closure.search_radius", field(&MappingConfig::loop_closure, &LoopClosureConfig::search_radius)},
      {"loop_closure.min_travel_gap", field(&MappingConfig::loop_closure, &LoopClosureConfig::min_travel_gap)},
      {"loop_closure.max_candidates", field(&MappingConfig::loop_closure, &LoopClosureConfig::max_candidates)},
      {"loop_closure.submap_half_window", field(&MappingConfig::loop_closure, &LoopClosureConfig::submap_half_window)},
      {"loop_closure.max_fitness", field(&MappingConfig::loop_closure, &LoopClosureConfig::max_fitness)},
      {"loop_closure.min_inlier_ratio", field(&MappingConfig::loop_closure, &LoopClosureConfig::min_inlier_ratio)},
      {"loop_closure.max_offset", field(&MappingConfig::loop_closure, &LoopClosureConfig::max_offset)},
      {"loop_closure.max_source_points", field(&MappingConfig::loop_closure, &LoopClosureConfig::max_source_points)},
      {"loop_closure.min_target_points", field(&MappingConfig::loop_closure, &LoopClosureConfig::min_target_points)},
      {"loop_closure.every_keyframes", field(&MappingConfig::loop_closure, &LoopClosureConfig::every_keyframes)},
      {"loop_closure.reject_outliers", field(&MappingConfig::loop_closure, &LoopClosureConfig::reject_outliers)},
      {"loop_closure.recheck_after_optimise", field(&MappingConfig::loop_closure, &LoopClosureConfig::recheck_after_optimise)},
      {"loop_closure.recheck_passes", field(&MappingConfig::loop_closure, &LoopClosureConfig::recheck_passes)},
      {"loop_closure.recheck_margin", field(&MappingConfig::loop_closure, &LoopClosureConfig::recheck_margin)},
      {"variance.translation_scale", field(&MappingConfig::variance, &VarianceConfig::translation_scale)},
      {"variance.min_translation_variance", field(&MappingConfig::variance, &VarianceConfig::min_translation_variance)},
      {"variance.rotation_per_translation", field(&MappingConfig::variance, &VarianceConfig::rotation_per_translation)},
      {"variance.loop_variance_factor", field(&MappingConfig::variance, &VarianceConfig::loop_variance_factor)},
      {"variance.degraded_fitness", field(&MappingConfig::variance, &VarianceConfig::degraded_fitness)},
      {"backend.mode", enumField(&MappingConfig::backend, &BackendConfig::mode, &parseMode, &::barymap::toString)},
      {"backend.linear_solver", enumField(&MappingConfig::backend, &BackendConfig::linear_solver,
                                          &parseLinearSolverType, &::barymap::toString)},
      {"backend.refine_iterations", field(&MappingConfig::backend, &BackendConfig::refine_iterations)},
      {"backend.frame_prior_rounds", field(&MappingConfig::backend, &BackendConfig::frame_prior_rounds)},
      {"gnss.max_gap", field(&MappingConfig::gnss, &GnssConfig::max_gap)},
      {"gnss.lever_x", field(&MappingConfig::gnss, &GnssConfig::lever_x)},
      {"gnss.lever_y", field(&MappingConfig::gnss, &GnssConfig::lever_y)},
      {"gnss.lever_z", field(&MappingConfig::gnss, &GnssConfig::lever_z)},
      {"map.voxel_size", field(&MappingConfig::map, &MapConfig::voxel_size)},
      {"map.preview_size", field(&MappingConfig::map, &MapConfig::preview_size)},
  };
  return table;
}

const Field* find(const std::string& key) {
  for (const auto& [k, f] : fields())
    if (k == key) return &f;
  return nullptr;
}

void setKey(MappingConfig& c, const std::string& key, const YAML::Node& value, const std::string& where) {
  const Field* f = find(key);
  if (!f) throw std::invalid_argument(where + "unknown configuration key '" + key + "'");
  if (!value.IsScalar())
    throw std::invalid_argument(where + "configuration key '" + key + "' needs a single value");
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

SolveOptions solveOptions(const BackendConfig& backend) {
  SolveOptions options;
  options.mode = backend.mode;
  options.linear_solver = backend.linear_solver;
  options.refine_iterations = backend.refine_iterations;
  options.frame_prior_rounds = backend.frame_prior_rounds;
  return options;
}

MappingConfig loadMappingConfig(const std::string& path, MappingConfig config) {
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
    if (!section.second.IsMap())
      throw std::invalid_argument(path + ": section '" + name + "' must be a map of keys");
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
  auto positive = [](double v, const char* key) {
    if (!(v > 0)) throw std::invalid_argument("configuration key '" + std::string(key) + "' must be positive");
  };
  positive(c.input.max_range, "input.max_range");
  if (c.input.min_range < 0 || c.input.min_range >= c.input.max_range)
    throw std::invalid_argument("configuration key 'input.min_range' must be in [0, input.max_range)");
  positive(c.preprocess.voxel_size, "preprocess.voxel_size");
  positive(c.registration.max_correspondence_coarse, "registration.max_correspondence_coarse");
  positive(c.registration.max_correspondence_fine, "registration.max_correspondence_fine");
  positive(c.registration.max_iterations, "registration.max_iterations");
  positive(c.registration.max_source_points, "registration.max_source_points");
  positive(c.registration.submap_keyframes, "registration.submap_keyframes");
  positive(c.registration.step_gate, "registration.step_gate");
  positive(c.registration.covariance_neighbors, "registration.covariance_neighbors");
  positive(c.map.voxel_size, "map.voxel_size");
  positive(c.gnss.max_gap, "gnss.max_gap");
  positive(c.map.preview_size, "map.preview_size");
  positive(c.loop_closure.search_radius, "loop_closure.search_radius");
  positive(c.loop_closure.max_fitness, "loop_closure.max_fitness");
  positive(c.loop_closure.max_offset, "loop_closure.max_offset");
  positive(c.loop_closure.every_keyframes, "loop_closure.every_keyframes");
  positive(c.variance.translation_scale, "variance.translation_scale");
  positive(c.registration.retry_agreement, "registration.retry_agreement");
  positive(c.registration.first_stage_factor, "registration.first_stage_factor");
  positive(c.registration.ndt_resolution, "registration.ndt_resolution");
  positive(c.registration.ndt_step_size, "registration.ndt_step_size");
  positive(c.preprocess.min_points, "preprocess.min_points");
  positive(c.loop_closure.max_source_points, "loop_closure.max_source_points");
  positive(c.loop_closure.min_target_points, "loop_closure.min_target_points");
  positive(c.loop_closure.recheck_passes, "loop_closure.recheck_passes");
  positive(c.variance.degraded_fitness, "variance.degraded_fitness");
  if (!(c.loop_closure.min_inlier_ratio >= 0 && c.loop_closure.min_inlier_ratio <= 1))
    throw std::invalid_argument("configuration key 'loop_closure.min_inlier_ratio' must be in [0, 1]");
  if (!(c.loop_closure.recheck_margin >= 0))
    throw std::invalid_argument("configuration key 'loop_closure.recheck_margin' must not be negative");
  if (c.backend.refine_iterations < 0)
    throw std::invalid_argument("configuration key 'backend.refine_iterations' must not be negative");
  if (c.backend.frame_prior_rounds < 1 || c.backend.frame_prior_rounds > 1000)
    throw std::invalid_argument("configuration key 'backend.frame_prior_rounds' must be between 1 and 1000");
}

std::string toYaml(const MappingConfig& c) {
  std::ostringstream os;
  std::string section;
  for (const auto& [key, f] : fields()) {
    const auto dot = key.find('.');
    const std::string s = key.substr(0, dot);
    if (s != section) os << s << ":\n", section = s;
    os << "  " << key.substr(dot + 1) << ": " << f.get(c) << "\n";
  }
  return os.str();
}

}  // namespace barymap::frontend
