// Front end: the mapping pipeline, composed of its parts (see mapping.hpp): one pass (mapper.hpp)
// or chunks tracked on several threads and joined (chunks.hpp).
#include <barymap/frontend/mapping.hpp>

#include <barymap/backend/timing.hpp>
#include <barymap/io/scan_readers.hpp>

#include "chunks.hpp"
#include "mapper.hpp"
#include "parallel.hpp"

#include <algorithm>
#include <mutex>
#include <stdexcept>

namespace barymap::frontend {

using namespace barymap::backend;

std::vector<ScanRecord> scanRecords(const std::vector<ScanFile>& files) {
  std::vector<ScanRecord> records(files.size());
  for (size_t i = 0; i < files.size(); ++i) records[i].file = files[i];
  return records;
}

std::vector<Eigen::Isometry3d> MappingResult::poses() const {
  std::vector<Eigen::Isometry3d> T;
  for (const ScanRecord& s : scans) T.push_back(s.T_world);
  return T;
}

int MappingResult::skippedScans() const {
  return static_cast<int>(std::count_if(scans.begin(), scans.end(), [](const ScanRecord& s) { return s.skipped; }));
}

namespace {

// A 5-float .bin whose point count happens to divide by 4 would read as KITTI garbage without a
// word: the first .bin scan's bytes say which layout they look like.
void binLayoutWarning(const ScanList& list, int bin_fields, std::vector<std::string>& warnings) {
  for (const ScanFile& f : list.files) {
    if (io::lowerExtension(f.path) != ".bin") continue;
    try {
      const int likely = io::likelyBinFields(io::readScanBytes(f.path));
      if (likely != 0 && likely != bin_fields)
        warnings.push_back(f.name + " looks like " + std::to_string(likely) + " floats per point" +
                           (likely == 5 ? " (x y z intensity ring: every fifth value is a ring number)" : "") +
                           ", and input.bin_fields is " + std::to_string(bin_fields) + ": set input.bin_fields to " +
                           std::to_string(likely) + " if the scans look wrong");
    } catch (const std::exception&) {
      // Unreadable: the scan itself will be skipped with the reason.
    }
    return;
  }
}

}  // namespace

MappingResult runMapping(const std::string& scans_dir, const MappingConfig& config, const Progress& progress,
                         const std::vector<TimedFix>& fixes) {
  validate(config);
  const FolderScanSource source(scans_dir, config.input.bin_fields);
  return runMapping(source, config, progress, fixes);
}

MappingResult runMapping(const ScanSource& source, const MappingConfig& config, const Progress& progress,
                         const std::vector<TimedFix>& fixes) {
  validate(config);
  MappingResult out;
  const ScanList& list = source.scans();
  if (list.files.empty()) throw std::runtime_error(noScansMessage(source));
  out.scans = scanRecords(list.files);
  out.warnings = list.warnings;
  out.skipped_entries = list.skipped_entries;
  binLayoutWarning(list, config.input.bin_fields, out.warnings);
  const int n = static_cast<int>(out.scans.size());
  std::vector<detail::Chunk> chunks =
      config.scale.chunk_scans > 0 ? detail::cutChunks(n, config.scale) : std::vector<detail::Chunk>{};
  if (chunks.size() > 1 && !source.randomAccess()) {
    out.warnings.push_back("scale.chunk_scans is not used: the scans of " + source.description() +
                           " are read in order, one pass");
    chunks.clear();
  }
  std::mutex progress_mutex;
  int done = 0;
  const auto scan_done = [&]() {
    if (!progress) return;
    std::lock_guard<std::mutex> lock(progress_mutex);
    progress(++done, n);
  };
  if (chunks.size() <= 1) {
    detail::Mapper mapper(config, out, fixes, detail::frontendThreads(config.scale));
    const detail::ReadCount count = detail::trackScans(
        source, config, mapper, out, 0, false, [](int) { return true; }, scan_done);
    detail::requireReadable(count, n, "in " + source.description());
    mapper.finish();
    return out;
  }
  // Chunks are tracked on `workers` threads, each chunk by one, in any order; joined in order.
  std::vector<detail::ChunkTrack> tracks(chunks.size());
  const int workers = std::min<int>(static_cast<int>(chunks.size()), detail::frontendThreads(config.scale));
  Stopwatch watch;
  detail::parallelFor(chunks.size(), workers,
                      [&](size_t j) { tracks[j] = detail::trackChunk(source, config, chunks[j], scan_done); });
  out.stage_seconds["chunked odometry (wall)"] = watch.elapsed();
  out.chunk_workers = workers;
  return detail::mapTracks(tracks, std::move(out), config, fixes, "in " + source.description());
}

}  // namespace barymap::frontend
