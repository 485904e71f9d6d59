// Front end: fragments written and read back (see fragment.hpp; merge.cpp merges them). A
// fragment folder holds
//   manifest.yaml     written last: what it is, the scan list's and configuration's checksums,
//                     the scans it owns, and the size and XXH64 checksum of every other file
//   track.bin         the scan list, the per-scan records, keyframes (scan, local pose, path
//                     length), odometry edges with information, attached scans, the loops
//                     between its keyframes and the attempts of their search (binary, exact)
//   clouds.bin        per keyframe its map-resolution cloud and its registration cloud with
//                     covariances, in the keyframe's frame
//   graph.g2o         the local keyframe graph, for inspection (not read back)
//   config_used.yaml  the configuration it was tracked with
//   gnss.bin          (map-chunk --gnss) the GNSS fixes in the time it owns, geodetic, exact
#include <barymap/frontend/fragment.hpp>

#include <barymap/backend/timing.hpp>
#include <barymap/frontend/keyframe_graph.hpp>
#include <barymap/io/atomic_file.hpp>
#include <barymap/io/graph_io.hpp>
#include <barymap/io/output_folder.hpp>

#include <yaml-cpp/yaml.h>

#include "checksum.hpp"
#include "chunks.hpp"
#include "fragment_files.hpp"
#include "fragment_records.hpp"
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

using namespace detail;

namespace {

namespace fs = std::filesystem;

// The format's number: the files and their order. The records' layout (fragment_records.hpp) is
// checked on its own, so a changed record cannot be misread as this one.
constexpr int kFormatVersion = 5;
constexpr const char* kFormatPrefix = "barymap-fragment ";
constexpr char kTrackMagic[8] = {'B', 'M', 'T', 'R', 'A', 'C', 'K', '3'};
constexpr char kCloudMagic[8] = {'B', 'M', 'C', 'L', 'O', 'U', 'D', '1'};
constexpr char kGnssMagic[8] = {'B', 'M', 'G', 'N', 'S', 'S', 'F', '1'};

std::uint64_t checksum(const std::string& text) {
  Xxh64 h;
  h.update(text.data(), text.size());
  return h.digest();
}

std::string hex(std::uint64_t v) {
  char buf[17];
  std::snprintf(buf, sizeof buf, "%016" PRIx64, v);
  return buf;
}

std::uint64_t fileChecksum(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  std::vector<char> buf(1 << 20);
  Xxh64 h;
  while (in) {
    in.read(buf.data(), static_cast<std::streamsize>(buf.size()));
    h.update(buf.data(), static_cast<size_t>(in.gcount()));
  }
  return h.digest();
}

// What must agree between the fragments of one map: the configuration apart from how the
// sequence was cut (scale.*), and the scan list.
std::string odometryConfigText(MappingConfig config) {
  config.scale = ScaleConfig{};
  return toYaml(config);
}

std::uint64_t scanListChecksum(const std::vector<ScanFile>& files) {
  Xxh64 h;
  for (const ScanFile& f : files) {
    h.update(f.name.data(), f.name.size() + 1);  // with the terminating zero as separator
    h.update(reinterpret_cast<const char*>(&f.time), sizeof f.time);
  }
  return h.digest();
}

void putCloud(Writer& w, const Cloud& cloud) {
  w.put<std::uint64_t>(cloud.size());
  for (const PointT& p : cloud.points) w(p.x, p.y, p.z, p.intensity);
}

Cloud::Ptr getCloud(Reader& r) {
  Cloud::Ptr cloud(new Cloud);
  cloud->resize(r.count(size_t(1) << 32));
  for (PointT& p : cloud->points) r(p.x, p.y, p.z, p.intensity);
  return cloud;
}

const std::vector<std::string> kFiles = {"track.bin", "clouds.bin", "graph.g2o", "config_used.yaml"};

std::string formatName() { return kFormatPrefix + std::to_string(kFormatVersion); }
std::string layoutChecksum() {
  const std::string layout = fragmentLayout();
  return hex(checksum(layout));
}

// Verifies one file of a fragment against its manifest entry.
void checkFile(const std::string& name, const fs::path& p, const YAML::Node& entry) {
  const std::string file = p.filename().string();
  if (!entry) throw std::runtime_error(name + ": manifest.yaml does not list " + file);
  if (!fs::is_regular_file(p)) throw std::runtime_error(name + ": " + file + " is missing");
  const auto bytes = entry["bytes"].as<std::uint64_t>();
  if (fs::file_size(p) != bytes)
    throw std::runtime_error(name + ": " + file + " is " + std::to_string(fs::file_size(p)) +
                             " bytes, the manifest says " + std::to_string(bytes) + " (truncated or replaced)");
  if (!entry["xxh64"] || hex(fileChecksum(p.string())) != entry["xxh64"].as<std::string>())
    throw std::runtime_error(name + ": " + file + " does not match its checksum in the manifest (damaged or replaced)");
}

// The manifest, checked to be of this format and layout, and the files it lists.
YAML::Node readManifest(const std::string& dir, const std::string& name) {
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
  const std::string format = m["format"] ? m["format"].as<std::string>() : "";
  if (format.rfind(kFormatPrefix, 0) == 0 && format != formatName())
    throw std::runtime_error(name + " is in fragment format " + format.substr(std::strlen(kFormatPrefix)) +
                             ", made by another version of barymap; this one reads format " +
                             std::to_string(kFormatVersion) + ": make it again with this barymap's map-chunk");
  if (format != formatName())
    throw std::runtime_error(name + ": manifest.yaml is not a '" + formatName() + "' manifest");
  if (!m["layout"] || m["layout"].as<std::string>() != layoutChecksum())
    throw std::runtime_error(name + "'s records are laid out as another build of barymap lays them out (layout " +
                             (m["layout"] ? m["layout"].as<std::string>() : std::string("none")) + ", this one " +
                             layoutChecksum() + "): make it again with this barymap's map-chunk");
  for (const std::string& file : kFiles) checkFile(name, fs::path(dir) / file, m["files"][file]);
  return m;
}

// The track's records, checked against each other: what a damaged but well-formed file would
// break.
void checkTrack(const Reader& r, const TrackHeader& h, const ChunkTrack& t) {
  const int n = static_cast<int>(h.list.files.size());
  if (!(0 <= h.chunk.begin && h.chunk.begin <= h.chunk.own && h.chunk.own < h.chunk.end && h.chunk.end <= n))
    r.fail("holds an impossible scan range");
  if (h.count.last >= n) r.fail("holds an impossible last scan");
  const int kfs = static_cast<int>(t.keyframes.size());
  for (const Keyframe& kf : t.keyframes)
    if (kf.scan < h.chunk.begin || kf.scan > h.count.last) r.fail("holds a keyframe outside its scans");
  for (const KeyframeEdge& e : t.edges)
    if (e.kf_a < 0 || e.kf_b < 0 || e.kf_a >= kfs || e.kf_b >= kfs) r.fail("holds an edge between unknown keyframes");
  for (const auto& [scan, a] : t.attached)
    if (scan < 0 || scan >= n || a.keyframe < 0 || a.keyframe >= kfs)
      r.fail("holds a scan attached to an unknown keyframe");
  for (const KeyframeEdge& e : t.loops)
    if (e.kf_a < 0 || e.kf_b < 0 || e.kf_a >= kfs || e.kf_b >= kfs) r.fail("holds a loop between unknown keyframes");
  for (const LoopAttempt& a : t.part.loops)
    if (a.query_scan < 0 || a.query_scan >= n || a.candidate_scan < 0 || a.candidate_scan >= n)
      r.fail("holds a loop attempt of unknown scans");
}

// track.bin: the header, the records of the scans it owns and tracked, keyframes, edges,
// attached scans, the loops its own search accepted and every attempt of that search.
void readTrack(const std::string& path, Fragment& f) {
  Reader r(path, kTrackMagic);
  TrackHeader h;
  std::vector<ScanRecord> owned;
  ChunkTrack& t = f.track;
  std::vector<LoopAttempt> attempts;
  r(h, owned, t.keyframes, t.edges, t.attached, t.loops, attempts);
  t.part.loops = std::move(attempts);
  checkTrack(r, h, t);
  const int tracked_owned = std::max(0, h.count.last - h.chunk.own + 1);
  if (static_cast<int>(owned.size()) != tracked_owned) r.fail("holds another number of scan records than it tracked");
  f.list = std::move(h.list);
  f.chunk = h.chunk;
  t.count = h.count;
  t.ended = h.ended;
  t.part.deskewed_scans = h.deskewed_scans;
  t.part.stage_seconds = std::move(h.stage_seconds);
  t.part.scans = scanRecords(f.list.files);
  for (size_t i = 0; i < owned.size(); ++i) t.part.scans[f.chunk.own + i] = std::move(owned[i]);
}

// clouds.bin: per keyframe its map cloud and its registration cloud with covariances. Where the
// run that made them spilled them (scale.spill_*), they are read in place when needed: the file
// is laid out as a spill file is, so a merge neither holds nor copies them.
void readClouds(const std::string& path, Fragment& f) {
  const ScaleConfig& scale = f.config_used.scale;
  MappingResult& part = f.track.part;
  const auto in_place = scale.spill_map_clouds || scale.spill_registration_clouds ? SpillFile::existing(path) : nullptr;
  Reader c(path, kCloudMagic);
  if (c.count(f.list.files.size()) != f.track.keyframes.size())
    c.fail("holds another number of keyframes than track.bin");
  constexpr std::uint64_t kMaxPoints = std::uint64_t{1} << 32;
  for (Keyframe& kf : f.track.keyframes) {
    if (scale.spill_map_clouds) {
      const std::uint64_t n = c.count(kMaxPoints);
      part.keyframe_map_clouds.push_back(in_place, c.position(), n);
      c.skip(n * SpillFile::kPackedPointBytes);
    } else {
      part.keyframe_map_clouds.push_back(getCloud(c));
    }
    if (scale.spill_registration_clouds) {
      const std::uint64_t n = c.count(kMaxPoints);
      kf.registration_cloud.points.reset();  // null: cloud() reads it from the file
      kf.registration_cloud.covariances.reset();
      kf.spill_file = in_place;
      kf.spill_offset = c.position();
      kf.spill_points = n;
      c.skip(n * (SpillFile::kPackedPointBytes + sizeof(Eigen::Matrix3d)));
    } else {
      kf.registration_cloud.points = getCloud(c);
      auto covariances = std::make_shared<Covariances>(kf.registration_cloud.points->size());
      for (Eigen::Matrix3d& C : *covariances) c(C);
      kf.registration_cloud.covariances = covariances;
    }
  }
  if (c.position() != fs::file_size(path)) c.fail("holds more than its keyframes' clouds");
}

std::string readText(const fs::path& p) {
  std::ifstream in(p);
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

// Writes `name` into the staging folder of `out` with `write(Writer&)`, after the magic.
template <class F>
void writeBinary(io::OutputFolder& out, const std::string& name, const char (&magic)[8], F&& write) {
  std::ofstream os(out.staged(name), std::ios::binary);
  os.write(magic, 8);
  Writer w(os);
  write(w);
  if (!os.flush()) throw std::runtime_error("cannot write " + out.staged(name));
}

void writeManifest(io::OutputFolder& out, const ScanSource& source, const MappingConfig& config, const Chunk& chunk,
                   const ChunkTrack& t, const std::vector<std::string>& files) {
  const ScanList& list = source.scans();
  const std::string config_text = odometryConfigText(config);
  YAML::Emitter m;
  m << YAML::BeginMap;
  m << YAML::Key << "format" << YAML::Value << formatName();
  m << YAML::Key << "layout" << YAML::Value << layoutChecksum();
  m << YAML::Key << "input" << YAML::Value << source.description();
  m << YAML::Key << "scans" << YAML::Value << list.files.size();
  m << YAML::Key << "scan_list" << YAML::Value << hex(scanListChecksum(list.files));
  m << YAML::Key << "config" << YAML::Value << hex(checksum(config_text));
  m << YAML::Key << "owns" << YAML::Value << YAML::Flow << YAML::BeginSeq << chunk.own << chunk.end << YAML::EndSeq;
  m << YAML::Key << "tracked" << YAML::Value << YAML::Flow << YAML::BeginSeq << chunk.begin << t.count.last
    << YAML::EndSeq;
  m << YAML::Key << "keyframes" << YAML::Value << t.keyframes.size();
  m << YAML::Key << "readable_scans" << YAML::Value << t.count.readable;
  m << YAML::Key << "files" << YAML::Value << YAML::BeginMap;
  for (const std::string& file : files) {
    const std::string p = out.staged(file);
    m << YAML::Key << file << YAML::Value << YAML::Flow << YAML::BeginMap;
    m << YAML::Key << "bytes" << YAML::Value << static_cast<std::uint64_t>(fs::file_size(p));
    m << YAML::Key << "xxh64" << YAML::Value << hex(fileChecksum(p));
    m << YAML::EndMap;
  }
  m << YAML::EndMap << YAML::EndMap;
  io::writeFileAtomically(out.staged("manifest.yaml"), [&](std::ostream& os) { os << m.c_str() << "\n"; });
}

}  // namespace

namespace detail {

Fragment readFragment(const std::string& dir) {
  Fragment f;
  f.dir = dir;
  const std::string name = "fragment '" + dir + "'";
  const YAML::Node m = readManifest(dir, name);
  f.has_gnss = static_cast<bool>(m["files"]["gnss.bin"]);
  if (f.has_gnss) {
    const fs::path p = fs::path(dir) / "gnss.bin";
    checkFile(name, p, m["files"]["gnss.bin"]);
    Reader g(p.string(), kGnssMagic);
    g(f.fixes);
  }
  f.input = m["input"] ? m["input"].as<std::string>() : dir;
  f.scan_list = m["scan_list"].as<std::string>();
  f.config = m["config"].as<std::string>();
  f.config_text = readText(fs::path(dir) / "config_used.yaml");
  readTrack((fs::path(dir) / "track.bin").string(), f);
  f.config_used = loadMappingConfig((fs::path(dir) / "config_used.yaml").string());
  readClouds((fs::path(dir) / "clouds.bin").string(), f);
  return f;
}

}  // namespace detail

void writeFragment(const ScanSource& source, const MappingConfig& config, int own, int end, const std::string& dir,
                   const Progress& progress, const std::vector<io::GeodeticFix>& fixes) {
  validate(config);
  const ScanList& list = source.scans();
  const int n = static_cast<int>(list.files.size());
  if (n == 0) throw std::runtime_error(noScansMessage(source));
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
  ChunkTrack t = trackChunk(source, config, chunk, [&]() {
    if (progress) progress(++done, end - own);
  });

  writeBinary(out, "track.bin", kTrackMagic, [&](Writer& w) {
    const TrackHeader h{list, chunk, t.count, t.ended, t.part.deskewed_scans, t.part.stage_seconds};
    const auto first = t.part.scans.begin() + own;
    const std::vector<ScanRecord> owned(first, first + std::max(0, t.count.last - own + 1));
    w(h, owned, t.keyframes, t.edges, t.attached, t.loops, t.part.loops);
  });
  writeBinary(out, "clouds.bin", kCloudMagic, [&](Writer& w) {
    w.put<std::uint64_t>(t.keyframes.size());
    for (size_t k = 0; k < t.keyframes.size(); ++k) {
      putCloud(w, *t.part.keyframe_map_clouds[k]);
      const RegistrationCloud cloud = t.keyframes[k].cloud();
      putCloud(w, *cloud.points);
      for (const Eigen::Matrix3d& C : *cloud.covariances) w(C);
    }
  });
  io::writeGraph(out.staged("graph.g2o"), keyframePoseGraph(t.keyframes, t.edges, t.loops), io::GraphFormat::G2o);
  std::vector<std::string> files = kFiles;
  if (!fixes.empty()) {
    // The fixes in the time this fragment owns (the first and last fragments own all before and
    // after), so that the fragments of a drive hold each fix once.
    const double from = own == 0 ? -HUGE_VAL : list.files[own].time;
    const double to = end == n ? HUGE_VAL : list.files[end].time;
    std::vector<io::GeodeticFix> owned;
    for (const io::GeodeticFix& x : fixes)
      if (x.time >= from && x.time < to) owned.push_back(x);
    writeBinary(out, "gnss.bin", kGnssMagic, [&](Writer& w) { w(owned); });
    files.push_back("gnss.bin");
  }
  io::writeFileAtomically(out.staged("config_used.yaml"), [&](std::ostream& os) { os << toYaml(config); });
  writeManifest(out, source, config, chunk, t, files);
  out.commit("manifest.yaml");
}

}  // namespace barymap::frontend
