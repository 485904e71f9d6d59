// Front end: fragments written and merged (see fragment.hpp). A fragment folder holds
//   manifest.yaml     written last: what it is, the scan list's and configuration's checksums,
//                     the scans it owns, and the size and FNV-1a 64 checksum of every other file
//   track.bin         the scan list, the per-scan records, keyframes (scan, local pose, path
//                     length), odometry edges with information, attached scans (binary, exact)
//   clouds.bin        per keyframe its map-resolution cloud and its registration cloud with
//                     covariances, in the keyframe's frame
//   graph.g2o         the local keyframe graph, for inspection (not read back)
//   config_used.yaml  the configuration it was tracked with
//   gnss.bin          (map-chunk --gnss) the GNSS fixes in the time it owns, geodetic, exact
#include <barymap/frontend/fragment.hpp>

#include <barymap/backend/timing.hpp>
#include <barymap/frontend/keyframe_graph.hpp>
#include <barymap/io/graph_io.hpp>
#include <barymap/io/output_folder.hpp>

#include <yaml-cpp/yaml.h>

#include "chunks.hpp"
#include "spill_file.hpp"

#include <algorithm>
#include <cinttypes>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <stdexcept>
#include <type_traits>

namespace barymap::frontend {

namespace {

namespace fs = std::filesystem;

// 2: a step's matches, ambiguity and speed jump.
constexpr const char* kFormat = "barymap-fragment 2";
constexpr char kTrackMagic[8] = {'B', 'M', 'T', 'R', 'A', 'C', 'K', '2'};
constexpr char kCloudMagic[8] = {'B', 'M', 'C', 'L', 'O', 'U', 'D', '1'};
constexpr char kGnssMagic[8] = {'B', 'M', 'G', 'N', 'S', 'S', 'F', '1'};

std::uint64_t fnv1a(const char* data, size_t size, std::uint64_t h = 1469598103934665603ull) {
  for (size_t i = 0; i < size; ++i) h = (h ^ static_cast<unsigned char>(data[i])) * 1099511628211ull;
  return h;
}

std::string hex(std::uint64_t v) {
  char buf[17];
  std::snprintf(buf, sizeof buf, "%016" PRIx64, v);
  return buf;
}

std::uint64_t fileChecksum(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  std::vector<char> buf(1 << 20);
  std::uint64_t h = 1469598103934665603ull;
  while (in) {
    in.read(buf.data(), static_cast<std::streamsize>(buf.size()));
    h = fnv1a(buf.data(), static_cast<size_t>(in.gcount()), h);
  }
  return h;
}

// What must agree between the fragments of one map: the configuration apart from how the
// sequence was cut (scale.*), and the scan list.
std::string odometryConfigText(MappingConfig config) {
  config.scale = ScaleConfig{};
  return toYaml(config);
}

std::uint64_t scanListChecksum(const std::vector<ScanFile>& files) {
  std::uint64_t h = 1469598103934665603ull;
  for (const ScanFile& f : files) {
    h = fnv1a(f.name.data(), f.name.size() + 1, h);  // with the terminating zero as separator
    h = fnv1a(reinterpret_cast<const char*>(&f.time), sizeof f.time, h);
  }
  return h;
}

// Little binary streams: fixed-size values as they are in memory (the fragment is read on a
// machine of the same byte order; the manifest's checksums catch anything else), strings and
// vectors with a 64-bit length.
class Writer {
 public:
  explicit Writer(std::ostream& os) : os_(os) {}
  template <class T>
  void put(const T& v) {
    if constexpr (std::is_base_of_v<Eigen::EigenBase<T>, T>) {
      os_.write(reinterpret_cast<const char*>(v.data()), sizeof(typename T::Scalar) * T::SizeAtCompileTime);
    } else {
      static_assert(std::is_trivially_copyable_v<T>);
      os_.write(reinterpret_cast<const char*>(&v), sizeof v);
    }
  }
  void put(const std::string& s) {
    put<std::uint64_t>(s.size());
    os_.write(s.data(), static_cast<std::streamsize>(s.size()));
  }
  void put(const Eigen::Isometry3d& T) { put(Eigen::Matrix4d(T.matrix())); }

 private:
  std::ostream& os_;
};

class Reader {
 public:
  Reader(const std::string& path, const char (&magic)[8]) : path_(path), in_(path, std::ios::binary) {
    char m[8];
    if (!in_.read(m, 8) || std::memcmp(m, magic, 8) != 0) fail("not a fragment file of this version");
  }
  template <class T>
  T get() {
    T v;
    if constexpr (std::is_base_of_v<Eigen::EigenBase<T>, T>) {
      if (!in_.read(reinterpret_cast<char*>(v.data()), sizeof(typename T::Scalar) * T::SizeAtCompileTime))
        fail("ends early");
      if (!v.allFinite()) fail("holds a value that is not finite");
    } else {
      static_assert(std::is_trivially_copyable_v<T>);
      if (!in_.read(reinterpret_cast<char*>(&v), sizeof v)) fail("ends early");
    }
    return v;
  }
  std::string getString() {
    const auto n = get<std::uint64_t>();
    if (n > (1u << 30)) fail("holds an impossible string length");
    std::string s(n, '\0');
    if (!in_.read(s.data(), static_cast<std::streamsize>(n))) fail("ends early");
    return s;
  }
  Eigen::Isometry3d getPose() {
    Eigen::Isometry3d T;
    T.matrix() = get<Eigen::Matrix4d>();
    return T;
  }
  size_t getCount(size_t limit) {
    const auto n = get<std::uint64_t>();
    if (n > limit) fail("holds a count of " + std::to_string(n) + " where at most " + std::to_string(limit) + " fit");
    return static_cast<size_t>(n);
  }
  [[noreturn]] void fail(const std::string& why) const { throw std::runtime_error(path_ + ": " + why); }

 private:
  std::string path_;
  std::ifstream in_;
};

void putCloud(Writer& w, const Cloud& cloud) {
  w.put<std::uint64_t>(cloud.size());
  for (const PointT& p : cloud.points) {
    w.put(p.x), w.put(p.y), w.put(p.z), w.put(p.intensity);
  }
}

Cloud::Ptr getCloud(Reader& r) {
  const size_t n = r.getCount(size_t(1) << 32);
  Cloud::Ptr cloud(new Cloud);
  cloud->resize(n);
  for (PointT& p : cloud->points) {
    p.x = r.get<float>(), p.y = r.get<float>(), p.z = r.get<float>(), p.intensity = r.get<float>();
  }
  return cloud;
}

void putStep(Writer& w, const OdometryStep& s) {
  w.put(s.T_world_scan);
  w.put(s.fitness), w.put(s.inlier_ratio), w.put(s.prior_radius), w.put(s.weakest_constraint);
  w.put<std::int32_t>(s.starts), w.put<std::int32_t>(static_cast<int>(s.decision));
  w.put<std::uint8_t>(s.degraded), w.put<std::uint8_t>(s.degenerate);
  w.put<std::uint8_t>(s.ambiguous), w.put<std::uint8_t>(s.speed_jump), w.put<std::int32_t>(s.matches);
  w.put(s.weak_direction);
}

OdometryStep getStep(Reader& r) {
  OdometryStep s;
  s.T_world_scan = r.getPose();
  s.fitness = r.get<double>(), s.inlier_ratio = r.get<double>(), s.prior_radius = r.get<double>();
  s.weakest_constraint = r.get<double>();
  s.starts = r.get<std::int32_t>();
  const int decision = r.get<std::int32_t>();
  if (decision < 0 || decision > static_cast<int>(StepDecision::Prior)) r.fail("holds an unknown step decision");
  s.decision = static_cast<StepDecision>(decision);
  s.degraded = r.get<std::uint8_t>() != 0, s.degenerate = r.get<std::uint8_t>() != 0;
  s.ambiguous = r.get<std::uint8_t>() != 0, s.speed_jump = r.get<std::uint8_t>() != 0;
  s.matches = r.get<std::int32_t>();
  s.weak_direction = r.get<Eigen::Vector3d>();
  return s;
}

const std::vector<std::string> kFiles = {"track.bin", "clouds.bin", "graph.g2o", "config_used.yaml"};

// One fragment read back: its track, what it was made from, and which scans it owns.
struct Fragment {
  std::string dir;
  std::string scan_list, config;  // checksums
  Chunk chunk;
  ChunkTrack track;
  ScanList list;
  std::string config_text;    // config_used.yaml
  MappingConfig config_used;  // parsed
  std::string input;          // the scans it was made from
  bool has_gnss = false;
  std::vector<io::GeodeticFix> fixes;  // gnss.bin
};

// Verifies one file of a fragment against its manifest entry.
void checkFile(const std::string& name, const fs::path& p, const YAML::Node& entry) {
  const std::string file = p.filename().string();
  if (!entry) throw std::runtime_error(name + ": manifest.yaml does not list " + file);
  if (!fs::is_regular_file(p)) throw std::runtime_error(name + ": " + file + " is missing");
  const auto bytes = entry["bytes"].as<std::uint64_t>();
  if (fs::file_size(p) != bytes)
    throw std::runtime_error(name + ": " + file + " is " + std::to_string(fs::file_size(p)) +
                             " bytes, the manifest says " + std::to_string(bytes) + " (truncated or replaced)");
  if (hex(fileChecksum(p.string())) != entry["fnv1a64"].as<std::string>())
    throw std::runtime_error(name + ": " + file + " does not match its checksum in the manifest (damaged or replaced)");
}

Fragment readFragment(const std::string& dir) {
  Fragment f;
  f.dir = dir;
  const std::string name = "fragment '" + dir + "'";
  if (!fs::is_directory(dir))
    throw std::runtime_error(name + (fs::exists(dir) ? " is not a folder" : " does not exist"));
  const fs::path manifest_path = fs::path(dir) / "manifest.yaml";
  if (!fs::is_regular_file(manifest_path))
    throw std::runtime_error(name + " has no manifest.yaml: not a fragment, or one that was never finished");
  YAML::Node m;
  try {
    m = YAML::LoadFile(manifest_path.string());
  } catch (const YAML::Exception& e) {
    throw std::runtime_error(name + ": manifest.yaml is not readable YAML (" + std::string(e.what()) + ")");
  }
  if (!m["format"] || m["format"].as<std::string>() != kFormat)
    throw std::runtime_error(name + ": manifest.yaml is not a '" + kFormat + "' manifest");
  for (const std::string& file : kFiles) checkFile(name, fs::path(dir) / file, m["files"][file]);
  f.has_gnss = static_cast<bool>(m["files"]["gnss.bin"]);
  if (f.has_gnss) {
    const fs::path p = fs::path(dir) / "gnss.bin";
    checkFile(name, p, m["files"]["gnss.bin"]);
    Reader g(p.string(), kGnssMagic);
    f.fixes.resize(g.getCount(size_t(1) << 28));
    for (io::GeodeticFix& x : f.fixes) {
      x.time = g.get<double>(), x.lat = g.get<double>(), x.lon = g.get<double>(), x.alt = g.get<double>();
      x.has_altitude = g.get<std::uint8_t>() != 0;
      x.sigma_h = g.get<double>(), x.sigma_v = g.get<double>();
      x.line = g.get<std::int32_t>();
    }
  }
  f.input = m["input"] ? m["input"].as<std::string>() : dir;
  f.scan_list = m["scan_list"].as<std::string>();
  f.config = m["config"].as<std::string>();
  {
    std::ifstream in(fs::path(dir) / "config_used.yaml");
    std::stringstream ss;
    ss << in.rdbuf();
    f.config_text = ss.str();
  }

  Reader r((fs::path(dir) / "track.bin").string(), kTrackMagic);
  const size_t n = r.getCount(size_t(1) << 28);
  f.list.files.resize(n);
  for (ScanFile& s : f.list.files) s.path = r.getString(), s.name = r.getString(), s.time = r.get<double>();
  f.list.time_source = r.getString();
  f.list.warnings.resize(r.getCount(n + 1000));
  for (std::string& w : f.list.warnings) w = r.getString();
  f.list.skipped_entries.resize(r.getCount(size_t(1) << 28));
  for (auto& [a, b] : f.list.skipped_entries) a = r.getString(), b = r.getString();
  f.chunk.begin = r.get<std::int32_t>(), f.chunk.own = r.get<std::int32_t>(), f.chunk.end = r.get<std::int32_t>();
  if (!(0 <= f.chunk.begin && f.chunk.begin <= f.chunk.own && f.chunk.own < f.chunk.end &&
        f.chunk.end <= static_cast<int>(n)))
    r.fail("holds an impossible scan range");
  ChunkTrack& t = f.track;
  t.count.readable = r.get<std::int32_t>();
  t.count.first_error = r.getString();
  t.count.last = r.get<std::int32_t>();
  t.ended = r.get<std::uint8_t>() != 0;
  if (t.count.last >= static_cast<int>(n)) r.fail("holds an impossible last scan");
  MappingResult& part = t.part;
  part.deskewed_scans = r.get<std::int32_t>();
  for (size_t k = r.getCount(1000); k > 0; --k) {
    const std::string stage = r.getString();
    part.stage_seconds[stage] = r.get<double>();
  }
  part.skipped.assign(n, false);
  part.skip_reasons.assign(n, "");
  part.degraded.assign(n, false);
  part.registrations.assign(n, {});
  for (int i = f.chunk.own; i <= t.count.last; ++i) {
    part.skipped[i] = r.get<std::uint8_t>() != 0;
    part.skip_reasons[i] = r.getString();
    part.degraded[i] = r.get<std::uint8_t>() != 0;
    part.registrations[i] = getStep(r);
  }
  t.keyframes.resize(r.getCount(n));
  for (Keyframe& kf : t.keyframes) {
    kf.scan = r.get<std::int32_t>();
    kf.T_world = r.getPose();
    kf.travelled = r.get<double>();
    if (kf.scan < f.chunk.begin || kf.scan > t.count.last) r.fail("holds a keyframe outside its scans");
  }
  const int kfs = static_cast<int>(t.keyframes.size());
  t.edges.resize(r.getCount(n));
  for (KeyframeEdge& e : t.edges) {
    e.kf_a = r.get<std::int32_t>(), e.kf_b = r.get<std::int32_t>();
    e.T_a_b = r.getPose();
    e.information = r.get<Matrix6d>();
    if (e.kf_a < 0 || e.kf_b < 0 || e.kf_a >= kfs || e.kf_b >= kfs) r.fail("holds an edge between unknown keyframes");
  }
  for (size_t k = r.getCount(n); k > 0; --k) {
    const int scan = r.get<std::int32_t>();
    ScanAttachment a;
    a.keyframe = r.get<std::int32_t>();
    a.T_kf_scan = r.getPose();
    if (a.keyframe < 0 || a.keyframe >= kfs) r.fail("holds a scan attached to an unknown keyframe");
    t.attached[scan] = a;
  }

  // Spilled as they are read (as the run that made them did), so a merge holds no more of them.
  f.config_used = loadMappingConfig((fs::path(dir) / "config_used.yaml").string());
  const ScaleConfig& scale = f.config_used.scale;
  if (scale.spill_map_clouds) part.keyframe_map_clouds.spill();
  const auto spill = scale.spill_registration_clouds
                         ? std::make_shared<detail::SpillFile>("scale.spill_registration_clouds")
                         : nullptr;
  Reader c((fs::path(dir) / "clouds.bin").string(), kCloudMagic);
  if (c.getCount(n) != t.keyframes.size()) c.fail("holds another number of keyframes than track.bin");
  for (Keyframe& kf : t.keyframes) {
    part.keyframe_map_clouds.push_back(getCloud(c));
    kf.registration_cloud.points = getCloud(c);
    auto covariances = std::make_shared<Covariances>(kf.registration_cloud.points->size());
    for (Eigen::Matrix3d& C : *covariances) C = c.get<Eigen::Matrix3d>();
    kf.registration_cloud.covariances = covariances;
    if (spill) kf.spillCloud(spill);
  }
  return f;
}

}  // namespace

void writeFragment(const ScanSource& source, const MappingConfig& config, int own, int end, const std::string& dir,
                   const Progress& progress, const std::vector<io::GeodeticFix>& fixes) {
  validate(config);
  const ScanList& list = source.scans();
  const int n = static_cast<int>(list.files.size());
  if (n == 0) throw std::runtime_error("no scans in " + source.description());
  if (!(0 <= own && own < end && end <= n))
    throw std::invalid_argument("scan range " + std::to_string(own) + ":" + std::to_string(end) +
                                " is not within the " + std::to_string(n) + " scans of " + source.description() +
                                " (0:" + std::to_string(n) + ")");
  if (!source.randomAccess())
    throw std::invalid_argument(source.description() + " is read in order: fragments need a folder of scans");
  // Taken before the work: a second writer into the same folder is refused at once.
  io::OutputFolder out(dir, {"manifest.yaml", "track.bin", "clouds.bin", "graph.g2o", "config_used.yaml", "gnss.bin"});
  const Chunk chunk{std::max(0, own - config.scale.chunk_overlap), own, end};
  int done = 0;
  ChunkTrack t = detail::trackChunk(source, config, chunk, [&]() {
    if (progress) progress(++done, end - own);
  });

  {
    std::ofstream os(out.staged("track.bin"), std::ios::binary);
    Writer w(os);
    os.write(kTrackMagic, 8);
    w.put<std::uint64_t>(n);
    for (const ScanFile& s : list.files) w.put(s.path), w.put(s.name), w.put(s.time);
    w.put(list.time_source);
    w.put<std::uint64_t>(list.warnings.size());
    for (const std::string& s : list.warnings) w.put(s);
    w.put<std::uint64_t>(list.skipped_entries.size());
    for (const auto& [a, b] : list.skipped_entries) w.put(a), w.put(b);
    w.put<std::int32_t>(chunk.begin), w.put<std::int32_t>(chunk.own), w.put<std::int32_t>(chunk.end);
    w.put<std::int32_t>(t.count.readable);
    w.put(t.count.first_error);
    w.put<std::int32_t>(t.count.last);
    w.put<std::uint8_t>(t.ended);
    w.put<std::int32_t>(t.part.deskewed_scans);
    w.put<std::uint64_t>(t.part.stage_seconds.size());
    for (const auto& [stage, seconds] : t.part.stage_seconds) w.put(stage), w.put(seconds);
    for (int i = own; i <= t.count.last; ++i) {
      w.put<std::uint8_t>(t.part.skipped[i]);
      w.put(t.part.skip_reasons[i]);
      w.put<std::uint8_t>(t.part.degraded[i]);
      putStep(w, t.part.registrations[i]);
    }
    w.put<std::uint64_t>(t.keyframes.size());
    for (const Keyframe& kf : t.keyframes) w.put<std::int32_t>(kf.scan), w.put(kf.T_world), w.put(kf.travelled);
    w.put<std::uint64_t>(t.edges.size());
    for (const KeyframeEdge& e : t.edges)
      w.put<std::int32_t>(e.kf_a), w.put<std::int32_t>(e.kf_b), w.put(e.T_a_b), w.put(e.information);
    w.put<std::uint64_t>(t.attached.size());
    for (const auto& [scan, a] : t.attached)
      w.put<std::int32_t>(scan), w.put<std::int32_t>(a.keyframe), w.put(a.T_kf_scan);
    if (!os.flush()) throw std::runtime_error("cannot write " + out.staged("track.bin"));
  }
  {
    std::ofstream os(out.staged("clouds.bin"), std::ios::binary);
    Writer w(os);
    os.write(kCloudMagic, 8);
    w.put<std::uint64_t>(t.keyframes.size());
    for (size_t k = 0; k < t.keyframes.size(); ++k) {
      putCloud(w, *t.part.keyframe_map_clouds[k]);
      const RegistrationCloud cloud = t.keyframes[k].cloud();
      putCloud(w, *cloud.points);
      for (const Eigen::Matrix3d& C : *cloud.covariances) w.put(C);
    }
    if (!os.flush()) throw std::runtime_error("cannot write " + out.staged("clouds.bin"));
  }
  io::writeGraph(out.staged("graph.g2o"), keyframePoseGraph(t.keyframes, t.edges, {}), io::GraphFormat::G2o);
  std::vector<std::string> files = kFiles;
  if (!fixes.empty()) {
    // The fixes in the time this fragment owns (the first and last fragments own all before and
    // after), so that the fragments of a drive hold each fix once.
    const double from = own == 0 ? -HUGE_VAL : list.files[own].time;
    const double to = end == n ? HUGE_VAL : list.files[end].time;
    std::vector<io::GeodeticFix> owned;
    for (const io::GeodeticFix& x : fixes)
      if (x.time >= from && x.time < to) owned.push_back(x);
    std::ofstream os(out.staged("gnss.bin"), std::ios::binary);
    Writer w(os);
    os.write(kGnssMagic, 8);
    w.put<std::uint64_t>(owned.size());
    for (const io::GeodeticFix& x : owned) {
      w.put(x.time), w.put(x.lat), w.put(x.lon), w.put(x.alt), w.put<std::uint8_t>(x.has_altitude);
      w.put(x.sigma_h), w.put(x.sigma_v), w.put<std::int32_t>(x.line);
    }
    if (!os.flush()) throw std::runtime_error("cannot write " + out.staged("gnss.bin"));
    files.push_back("gnss.bin");
  }
  {
    std::ofstream os(out.staged("config_used.yaml"));
    os << toYaml(config);
    if (!os.flush()) throw std::runtime_error("cannot write " + out.staged("config_used.yaml"));
  }
  YAML::Emitter m;
  m << YAML::BeginMap;
  m << YAML::Key << "format" << YAML::Value << kFormat;
  m << YAML::Key << "input" << YAML::Value << source.description();
  m << YAML::Key << "scans" << YAML::Value << n;
  m << YAML::Key << "scan_list" << YAML::Value << hex(scanListChecksum(list.files));
  m << YAML::Key << "config" << YAML::Value
    << hex(fnv1a(odometryConfigText(config).data(), odometryConfigText(config).size()));
  m << YAML::Key << "owns" << YAML::Value << YAML::Flow << YAML::BeginSeq << own << end << YAML::EndSeq;
  m << YAML::Key << "tracked" << YAML::Value << YAML::Flow << YAML::BeginSeq << chunk.begin << t.count.last
    << YAML::EndSeq;
  m << YAML::Key << "keyframes" << YAML::Value << t.keyframes.size();
  m << YAML::Key << "readable_scans" << YAML::Value << t.count.readable;
  m << YAML::Key << "files" << YAML::Value << YAML::BeginMap;
  for (const std::string& file : files) {
    const std::string p = out.staged(file);
    m << YAML::Key << file << YAML::Value << YAML::Flow << YAML::BeginMap;
    m << YAML::Key << "bytes" << YAML::Value << static_cast<std::uint64_t>(fs::file_size(p));
    m << YAML::Key << "fnv1a64" << YAML::Value << hex(fileChecksum(p));
    m << YAML::EndMap;
  }
  m << YAML::EndMap << YAML::EndMap;
  {
    std::ofstream os(out.staged("manifest.yaml"));
    os << m.c_str() << "\n";
    if (!os.flush()) throw std::runtime_error("cannot write " + out.staged("manifest.yaml"));
  }
  out.commit("manifest.yaml");
}

namespace {

// The fragments of one drive in scan order, checked to own consecutive ranges covering it.
void checkCoverage(const std::vector<Fragment>& fragments, const std::string& drive) {
  const int n = static_cast<int>(fragments.front().list.files.size());
  int expected = 0;
  for (const Fragment& f : fragments) {
    if (f.chunk.own > expected)
      throw std::runtime_error("no fragment owns scans " + std::to_string(expected) + ":" +
                               std::to_string(f.chunk.own) + " (of 0:" + std::to_string(n) + drive +
                               "): a fragment is missing");
    if (f.chunk.own < expected)
      throw std::runtime_error("fragment '" + f.dir + "' owns scans " + std::to_string(f.chunk.own) + ":" +
                               std::to_string(f.chunk.end) + ", which overlap the fragment before it (up to " +
                               std::to_string(expected) + "): a fragment given twice, or cut otherwise");
    expected = f.chunk.end;
  }
  if (expected != n)
    throw std::runtime_error("no fragment owns scans " + std::to_string(expected) + ":" + std::to_string(n) +
                             " (of 0:" + std::to_string(n) + drive + "): a fragment is missing");
}

}  // namespace

MappingResult mergeFragments(const std::vector<std::string>& dirs, MappingConfig& config, MergeInputs& inputs) {
  if (dirs.empty()) throw std::invalid_argument("no fragments to merge");
  // Drives in the order their first fragment is given; a drive's fragments in scan order.
  std::vector<std::vector<Fragment>> drives;
  for (const std::string& d : dirs) {
    Fragment f = readFragment(d);
    const Fragment& first = drives.empty() ? f : drives.front().front();
    if (f.config != first.config) {
      // Name the first setting that differs.
      std::istringstream a(first.config_text), b(f.config_text);
      std::string la, lb;
      while (std::getline(a, la) && std::getline(b, lb) && la == lb) {
      }
      throw std::runtime_error("fragment '" + f.dir + "' was made with another configuration than '" + first.dir +
                               "' (first difference: '" + lb + "' against '" + la + "')");
    }
    auto same = std::find_if(drives.begin(), drives.end(),
                             [&](const std::vector<Fragment>& v) { return v.front().scan_list == f.scan_list; });
    if (same != drives.end()) {
      same->push_back(std::move(f));
    } else {
      drives.emplace_back();
      drives.back().push_back(std::move(f));
    }
  }
  const bool several = drives.size() > 1;
  for (size_t d = 0; d < drives.size(); ++d) {
    std::sort(drives[d].begin(), drives[d].end(),
              [](const Fragment& a, const Fragment& b) { return a.chunk.own < b.chunk.own; });
    checkCoverage(drives[d], several ? ", drive " + std::to_string(d + 1) + " (" + drives[d].front().input + ")" : "");
  }
  config = drives.front().front().config_used;

  // GNSS: from the file (one drive), else from the fragments, in ENU at the first drive's first fix.
  const bool carried = std::any_of(drives.begin(), drives.end(), [](const std::vector<Fragment>& v) {
    return std::any_of(v.begin(), v.end(), [](const Fragment& f) { return f.has_gnss; });
  });
  if (!inputs.fixes.empty() && several)
    throw std::invalid_argument("--gnss gives the fixes of one drive, and the fragments are of " +
                                std::to_string(drives.size()) +
                                " drives: give each drive its fixes with map-chunk --gnss");
  std::vector<TimedFix> fixes = inputs.fixes;
  if (fixes.empty() && carried) {
    std::vector<io::GeodeticFix> first;
    for (const Fragment& f : drives.front()) first.insert(first.end(), f.fixes.begin(), f.fixes.end());
    if (first.empty()) throw std::runtime_error("drive 1 (" + drives.front().front().input + ") carries no GNSS fixes");
    inputs.georef = io::originAt(
        *std::min_element(first.begin(), first.end(), [](const auto& a, const auto& b) { return a.time < b.time; }));
    inputs.georeferenced = true;
    for (size_t d = 0; d < drives.size(); ++d)
      for (const Fragment& f : drives[d])
        for (const io::GeodeticFix& x : f.fixes)
          fixes.push_back({x.time, x.line, io::toEnuFix(x, inputs.georef), static_cast<int>(d)});
  }
  if (!inputs.fixes.empty()) inputs.georeferenced = true;

  MappingResult out;
  out.chunk_workers = 0;  // tracked elsewhere
  if (!several) {
    const Fragment& first = drives.front().front();
    out.scans = first.list.files;
    out.warnings = first.list.warnings;
    out.skipped_entries = first.list.skipped_entries;
    std::vector<ChunkTrack> tracks;
    for (Fragment& f : drives.front()) tracks.push_back(std::move(f.track));
    drives.clear();
    return detail::mapTracks(tracks, std::move(out), config, fixes, "the fragments");
  }
  // Several drives: placed by GNSS when the fragments carry it, else by a given transform each
  // (the first drive's frame is the map's unless it is given one too).
  std::vector<detail::DrivePlacement> placements(drives.size());
  for (const auto& [dir, T] : inputs.transforms) {
    size_t d = 0;
    while (d < drives.size() &&
           std::none_of(drives[d].begin(), drives[d].end(), [&](const Fragment& f) { return f.dir == dir; }))
      ++d;
    if (d == drives.size())
      throw std::invalid_argument("--transform names '" + dir + "', which is not a fragment given");
    if (placements[d].given) throw std::invalid_argument("--transform given twice for drive " + std::to_string(d + 1));
    if (carried) throw std::invalid_argument("--transform: the fragments carry GNSS fixes, which place every drive");
    placements[d] = {true, T};
  }
  std::vector<std::vector<ChunkTrack>> tracks(drives.size());
  for (size_t d = 0; d < drives.size(); ++d) {
    const Fragment& first = drives[d].front();
    if (!carried && !placements[d].given && d > 0)
      throw std::invalid_argument("drive " + std::to_string(d + 1) + " (" + first.input + ", fragment '" + first.dir +
                                  "') has no GNSS fixes and no --transform: nothing places it beside drive 1");
    if (carried && std::none_of(drives[d].begin(), drives[d].end(), [](const Fragment& f) { return f.has_gnss; }))
      throw std::runtime_error("drive " + std::to_string(d + 1) + " (" + first.input +
                               ") carries no GNSS fixes, and the other drives are placed by theirs: make its "
                               "fragments with map-chunk --gnss");
    if (!carried && d == 0) placements[0].given = true;  // the map's frame, unless given one
    DriveSpan span;
    span.input = first.input;
    span.first_scan = static_cast<int>(out.scans.size());
    span.scans = static_cast<int>(first.list.files.size());
    out.drives.push_back(span);
    const std::string prefix = "drive" + std::to_string(d + 1) + "/";
    for (ScanFile file : first.list.files) {
      file.name = prefix + file.name;
      out.scans.push_back(file);
    }
    for (const std::string& w : first.list.warnings) out.warnings.push_back(prefix + w);
    for (const auto& [entry, why] : first.list.skipped_entries) out.skipped_entries.emplace_back(prefix + entry, why);
    for (Fragment& f : drives[d]) tracks[d].push_back(std::move(f.track));
  }
  drives.clear();
  return detail::mapDrives(tracks, placements, std::move(out), config, fixes);
}

}  // namespace barymap::frontend
