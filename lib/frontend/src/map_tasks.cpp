// Front end: the map's tiles assembled by other machines, as files (see map_export.hpp). The
// merge writes DIR/tiles.jobs: the tiles, and for each keyframe they read its final pose, its
// footprint and where its cloud lies (in place in a fragment, or the cloud itself). Part i of P
// (tiles i, i + P, ...) is assembled by `barymap assemble` into DIR/tiles.part-i.voxels, its
// runs of sorted voxels, then DIR/tiles.part-i.index, what each run is; the merge waits for the
// P indexes and reads the runs in place, as it reads its own.
#include <barymap/frontend/map_export.hpp>

#include <barymap/io/atomic_file.hpp>

#include "fragment_records.hpp"
#include "map_tiles.hpp"
#include "spill_file.hpp"

#include <chrono>
#include <filesystem>
#include <map>
#include <stdexcept>
#include <thread>

namespace barymap::frontend {

namespace fs = std::filesystem;

namespace {

constexpr char kJobsMagic[8] = {'B', 'M', 'T', 'I', 'L', 'E', 'S', '1'};
constexpr char kIndexMagic[8] = {'B', 'M', 'T', 'I', 'N', 'D', 'X', '1'};
constexpr char kFileKind[] = "a barymap map tiles file";

std::string partPath(const std::string& jobs_path, int part, const char* suffix) {
  return (fs::path(jobs_path).parent_path() / ("tiles.part-" + std::to_string(part) + suffix)).string();
}

// A keyframe as a part reads it.
struct TileKeyframe {
  Eigen::Isometry3d pose = Eigen::Isometry3d::Identity();
  std::shared_ptr<const SpillFile> file;  // its cloud in place, or
  std::uint64_t offset = 0, points = 0;
  Cloud cloud;  // the cloud itself
};

struct TileJobs {
  int parts = 1;
  double leaf = 0.1;
  std::uint64_t max_bytes = 0;
  std::vector<TileKeyframe> keyframes;
  std::vector<detail::Footprint> footprints;
  std::vector<detail::Tile> tiles;
};

void writeFootprint(detail::Writer& w, const detail::Footprint& f) { w(f.any, f.lo_x, f.lo_y, f.hi_x, f.hi_y); }
void readFootprint(detail::Reader& r, detail::Footprint& f) { r(f.any, f.lo_x, f.lo_y, f.hi_x, f.hi_y); }

// An attempt's record in an index: the run (offset and voxels in the part's voxels file).
void writeRun(detail::Writer& w, const detail::TileRun& run) {
  const bool any = run.extent.points > 0;
  w(run.offset, run.voxels, run.assembled, run.seconds, run.extent.points, run.extent.max_intensity);
  w(any ? run.extent.lo : Eigen::Vector3d::Zero().eval(), any ? run.extent.hi : Eigen::Vector3d::Zero().eval());
}
void readRun(detail::Reader& r, detail::TileRun& run) {
  r(run.offset, run.voxels, run.assembled, run.seconds, run.extent.points, run.extent.max_intensity);
  Eigen::Vector3d lo, hi;
  r(lo, hi);
  if (run.extent.points) run.extent.lo = lo, run.extent.hi = hi;
  if (run.extent.points != (run.assembled ? run.voxels : 0)) r.fail("holds a run whose extent disagrees with it");
}

TileJobs readJobs(const std::string& path) {
  if (!fs::is_regular_file(path)) throw std::runtime_error("cannot open " + path + ": no such file");
  detail::Reader r(path, kJobsMagic, kFileKind);
  // A sequence of `bytes`-byte items holds no more of them than the rest of the file: memory
  // follows the file, not a count it claims.
  const std::uint64_t size = fs::file_size(path);
  const auto items = [&](size_t bytes) { return r.count(static_cast<size_t>((size - r.position()) / bytes)); };
  TileJobs jobs;
  r(jobs.parts, jobs.leaf, jobs.max_bytes);
  if (jobs.parts < 1 || jobs.parts > 1 << 20) r.fail("holds " + std::to_string(jobs.parts) + " parts");
  if (!(jobs.leaf > 0)) r.fail("holds a voxel size of " + std::to_string(jobs.leaf));
  std::map<std::string, std::shared_ptr<const SpillFile>> files;
  for (size_t n = r.count(size_t{1} << 31); n > 0; --n) {
    TileKeyframe& kf = jobs.keyframes.emplace_back();
    detail::Footprint& f = jobs.footprints.emplace_back();
    bool shared = false;
    r(kf.pose);
    readFootprint(r, f);
    r(shared);
    if (shared) {
      std::string where;
      r(where, kf.offset, kf.points);
      auto& file = files[where];
      if (!file) file = SpillFile::existing(where);
      kf.file = file;
      continue;
    }
    std::vector<float> packed(items(sizeof(float)));
    for (float& v : packed) r(v);
    if (packed.size() % 4) r.fail("holds a cloud cut short");
    for (size_t i = 0; i < packed.size(); i += 4)
      kf.cloud.push_back(PointT(packed[i], packed[i + 1], packed[i + 2], packed[i + 3]));
  }
  for (size_t n = r.count(size_t{1} << 31); n > 0; --n) {
    detail::Tile& t = jobs.tiles.emplace_back();
    r(t.columns.lo_x, t.columns.lo_y, t.columns.hi_x, t.columns.hi_y);
    t.keyframes.resize(items(sizeof(std::uint64_t)));
    for (size_t& k : t.keyframes) r(k);
    if (t.columns.lo_x >= t.columns.hi_x || t.columns.lo_y >= t.columns.hi_y) r.fail("holds an empty tile");
    for (size_t k : t.keyframes)
      if (k >= jobs.keyframes.size()) r.fail("holds a tile of keyframe " + std::to_string(k));
  }
  if (r.position() != size) r.fail("holds more than it should");
  return jobs;
}

std::vector<detail::TileRun> readIndex(const std::string& path) {
  detail::Reader r(path, kIndexMagic, kFileKind);
  std::vector<detail::TileRun> runs;
  for (size_t n = r.count(size_t{1} << 31); n > 0; --n) readRun(r, runs.emplace_back());
  if (r.position() != fs::file_size(path)) r.fail("holds more than it should");
  return runs;
}

}  // namespace

namespace detail {

std::vector<TileRun> assembleTilesByFiles(const std::vector<Tile>& tiles, const std::vector<Footprint>& footprints,
                                          const MappingResult& result, const MapConfig& config,
                                          const MapTaskFiles& tasks) {
  if (tasks.parts < 1) throw std::invalid_argument("map tile parts must be at least 1");
  fs::create_directories(tasks.dir);
  // A run before this one may have left parts behind: they are not this run's.
  for (const auto& e : fs::directory_iterator(tasks.dir))
    if (e.path().filename().string().rfind("tiles.", 0) == 0) fs::remove(e.path());
  const std::string path = (fs::path(tasks.dir) / "tiles.jobs").string();
  io::writeFileAtomically(
      path,
      [&](std::ostream& os) {
        os.write(kJobsMagic, 8);
        Writer w(os);
        w(tasks.parts, config.voxel_size, static_cast<std::uint64_t>(config.tile_memory_mb * 1024.0 * 1024.0));
        const size_t n = result.keyframe_scans.size();
        w(static_cast<std::uint64_t>(n));
        for (size_t k = 0; k < n; ++k) {
          w(result.scans[static_cast<size_t>(result.keyframe_scans[k])].T_world);
          writeFootprint(w, footprints[k]);
          const KeyframeClouds::Location at = result.keyframe_map_clouds.location(k);
          const bool shared = at.file && !at.file->path().empty();
          w(shared);
          if (shared) {
            w(fs::absolute(at.file->path()).string(), at.offset, at.points);
            continue;
          }
          std::vector<float> packed;
          for (const PointT& p : *result.keyframe_map_clouds[k])
            packed.insert(packed.end(), {p.x, p.y, p.z, p.intensity});
          w(packed);
        }
        w(static_cast<std::uint64_t>(tiles.size()));
        for (const Tile& t : tiles) {
          const std::vector<std::uint64_t> keyframes(t.keyframes.begin(), t.keyframes.end());
          w(t.columns.lo_x, t.columns.lo_y, t.columns.hi_x, t.columns.hi_y, keyframes);
        }
      },
      true);
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::duration<double>(tasks.timeout_seconds);
  std::vector<TileRun> out;
  for (int p = 0; p < tasks.parts; ++p) {
    const std::string index = partPath(path, p, ".index");
    while (!fs::exists(index)) {
      if (std::chrono::steady_clock::now() > deadline)
        throw std::runtime_error("no map tiles in " + index + " after " + std::to_string(tasks.timeout_seconds) +
                                 " s: nothing runs `barymap assemble` on " + path + " (barymap-dask?)");
      std::this_thread::sleep_for(std::chrono::milliseconds(20));
    }
    std::vector<TileRun> runs = readIndex(index);
    const std::string voxels = partPath(path, p, ".voxels");
    const std::shared_ptr<const SpillFile> file = SpillFile::existing(voxels);
    const std::uint64_t bytes = fs::file_size(voxels);
    for (TileRun& run : runs) {
      if (run.offset > bytes || run.voxels > (bytes - run.offset) / sizeof(StoredVoxel))
        throw std::runtime_error(index + ": names voxels beyond the end of " + voxels);
      run.file = file;
      out.push_back(std::move(run));
    }
  }
  // The parts' files stay open, and readable, until the map is written; nothing is left behind.
  for (int p = 0; p < tasks.parts; ++p)
    fs::remove(partPath(path, p, ".index")), fs::remove(partPath(path, p, ".voxels"));
  fs::remove(path);
  return out;
}

}  // namespace detail

void assembleTilesPart(const std::string& jobs_path, int part, int threads) {
  const TileJobs jobs = readJobs(jobs_path);
  if (part < 0 || part >= jobs.parts)
    throw std::invalid_argument("part " + std::to_string(part) + " of tiles in " + std::to_string(jobs.parts) +
                                " parts");
  const detail::TileCloud cloud = [&](size_t k, Cloud& scratch) -> const Cloud& {
    const TileKeyframe& kf = jobs.keyframes[k];
    if (!kf.file) return kf.cloud;
    kf.file->readPoints(scratch, kf.points, kf.offset);
    return scratch;
  };
  const detail::TilePose pose = [&](size_t k) -> const Eigen::Isometry3d& { return jobs.keyframes[k].pose; };
  std::vector<detail::Tile> pending;
  for (size_t t = static_cast<size_t>(part); t < jobs.tiles.size(); t += static_cast<size_t>(jobs.parts))
    pending.push_back(jobs.tiles[t]);

  // As assembleMap does it here, each tile's voxels appended to the part's voxels file.
  std::vector<detail::TileRun> index;
  io::writeFileAtomically(
      partPath(jobs_path, part, ".voxels"),
      [&](std::ostream& os) {
        std::uint64_t end = 0;
        index = detail::assembleTiles(
            std::move(pending), jobs.footprints, cloud, pose, jobs.leaf, jobs.max_bytes, threads,
            [&](std::vector<detail::StoredVoxel>& voxels, detail::TileRun& run, bool) {
              run.offset = end;
              run.voxels = voxels.size();
              const std::uint64_t bytes = voxels.size() * sizeof(detail::StoredVoxel);
              os.write(reinterpret_cast<const char*>(voxels.data()), static_cast<std::streamsize>(bytes));
              end += bytes;
            });
      },
      true);
  io::writeFileAtomically(
      partPath(jobs_path, part, ".index"),
      [&](std::ostream& os) {
        os.write(kIndexMagic, 8);
        detail::Writer w(os);
        w(static_cast<std::uint64_t>(index.size()));
        for (const detail::TileRun& run : index) writeRun(w, run);
      },
      true);
}

}  // namespace barymap::frontend
