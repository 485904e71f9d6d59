// Front end: loop verifications handed out as files (see loop_tasks.hpp).
#include <barymap/frontend/loop_tasks.hpp>

#include <barymap/io/atomic_file.hpp>

#include "fragment_records.hpp"
#include "spill_file.hpp"

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <map>
#include <memory>
#include <set>
#include <stdexcept>
#include <thread>

namespace barymap::frontend {

namespace fs = std::filesystem;

namespace {

constexpr char kRoundMagic[8] = {'B', 'M', 'R', 'O', 'U', 'N', 'D', '1'};
constexpr char kVerdictMagic[8] = {'B', 'M', 'V', 'E', 'R', 'D', 'T', '1'};
constexpr char kFileKind[] = "a barymap verification file";

// The keyframes the jobs read: each one's target window and its query.
std::set<int> keyframesRead(const std::vector<LoopVerification>& jobs, int half_window) {
  std::set<int> read;
  for (const LoopVerification& j : jobs) {
    const auto [first, last] = targetWindow(j, half_window);
    for (int m = first; m <= last; ++m) read.insert(m);
    read.insert(j.q);
  }
  return read;
}

// A keyframe's cloud by where it lies in a fragment, or the cloud itself when it lies nowhere
// another machine can read it (in memory, in this process's temporary file).
void writeKeyframe(detail::Writer& w, int index, const Keyframe& kf) {
  w(index, kf);
  const bool shared = kf.spill_file && !kf.spill_file->path().empty();
  w(shared);
  if (shared) {
    w(fs::absolute(kf.spill_file->path()).string(), kf.spill_offset, kf.spill_points);
    return;
  }
  const RegistrationCloud c = kf.cloud();
  std::vector<float> packed;
  for (const PointT& p : *c.points) packed.insert(packed.end(), {p.x, p.y, p.z, p.intensity});
  w(packed, *c.covariances);
}

// A keyframe the round holds: its index among the merge's keyframes (ascending, below `total`),
// then the keyframe.
void readKeyframe(detail::Reader& r, size_t total, VerificationRound& round,
                  std::map<std::string, std::shared_ptr<const SpillFile>>& files) {
  int index = 0;
  r(index);
  if (index < 0 || static_cast<size_t>(index) >= total ||
      (!round.merge_index.empty() && index <= round.merge_index.back()))
    r.fail("names keyframe " + std::to_string(index));
  round.merge_index.push_back(index);
  Keyframe& kf = round.keyframes.emplace_back();
  bool shared = false;
  r(kf, shared);
  if (shared) {
    std::string path;
    r(path, kf.spill_offset, kf.spill_points);
    auto& file = files[path];
    if (!file) file = SpillFile::existing(path);
    kf.registration_cloud.points.reset();  // null: cloud() reads it from the file
    kf.registration_cloud.covariances.reset();
    kf.spill_file = file;
    return;
  }
  std::vector<float> packed;
  auto covariances = std::make_shared<Covariances>();
  r(packed, *covariances);
  if (packed.size() != 4 * covariances->size()) r.fail("holds a cloud whose points and covariances disagree");
  kf.registration_cloud.points.reset(new Cloud);
  for (size_t i = 0; i < packed.size(); i += 4)
    kf.registration_cloud.points->push_back(PointT(packed[i], packed[i + 1], packed[i + 2], packed[i + 3]));
  kf.registration_cloud.covariances = covariances;
}

// A job's keyframes from the merge's indices to the round's: every keyframe it reads must be held
// (then its target window is the same run of keyframes in both).
void toRoundIndices(const detail::Reader& r, const VerificationRound& round, int half_window, LoopVerification& j) {
  const auto held = [&](int index) {
    const auto it = std::lower_bound(round.merge_index.begin(), round.merge_index.end(), index);
    return it != round.merge_index.end() && *it == index ? static_cast<int>(it - round.merge_index.begin()) : -1;
  };
  if (j.k < 0 || j.q <= j.k || held(j.q) < 0)
    r.fail("holds a job of keyframes " + std::to_string(j.k) + ", " + std::to_string(j.q));
  const auto [first, last] = targetWindow(j, half_window);
  for (int m = first; m <= last; ++m)
    if (held(m) < 0)
      r.fail("holds a job of keyframes " + std::to_string(j.k) + ", " + std::to_string(j.q) + " without keyframe " +
             std::to_string(m) + ", which it reads");
  j.k = held(j.k);
  j.q = held(j.q);
}

// Fails unless every byte of `path` was read.
void expectEnd(const detail::Reader& r, const std::string& path) {
  if (r.position() != fs::file_size(path)) r.fail("holds more than it should");
}

std::vector<LoopVerdict> readVerdicts(const std::string& path, size_t expected) {
  detail::Reader r(path, kVerdictMagic, kFileKind);
  std::vector<LoopVerdict> out;
  r(out);
  if (out.size() != expected)
    r.fail("holds " + std::to_string(out.size()) + " verdicts, not " + std::to_string(expected));
  expectEnd(r, path);
  return out;
}

// The jobs of part `part` of `parts`.
size_t partSize(size_t jobs, int part, int parts) {
  return jobs > static_cast<size_t>(part) ? (jobs - static_cast<size_t>(part) + parts - 1) / parts : 0;
}

}  // namespace

std::string verdictPath(const std::string& round_path, int part) {
  const std::string stem = round_path.size() > 5 && round_path.substr(round_path.size() - 5) == ".jobs"
                               ? round_path.substr(0, round_path.size() - 5)
                               : round_path;
  return stem + ".part-" + std::to_string(part) + ".verdicts";
}

LoopVerifier filesVerifier(const MappingConfig& config, const std::string& dir, int parts, double timeout_seconds) {
  if (parts < 1) throw std::invalid_argument("verification parts must be at least 1");
  fs::create_directories(dir);
  auto rounds = std::make_shared<int>(0);
  const MappingConfig* merge_config = &config;
  return [=](const std::vector<LoopVerification>& jobs, const std::vector<Keyframe>& keyframes) {
    if (*rounds == 0) {
      // A run before this one may have left rounds behind: their verdicts are not this run's.
      for (const auto& e : fs::directory_iterator(dir))
        if (e.path().filename().string().rfind("round-", 0) == 0) fs::remove(e.path());
      io::writeFileAtomically((fs::path(dir) / "config.yaml").string(),
                              [&](std::ostream& os) { os << toYaml(*merge_config); });
    }
    const int half_window = merge_config->loop_closure.submap_half_window;
    char name[32];
    std::snprintf(name, sizeof name, "round-%04d.jobs", ++*rounds);
    const std::string path = (fs::path(dir) / name).string();
    io::writeFileAtomically(
        path,
        [&](std::ostream& os) {
          os.write(kRoundMagic, 8);
          detail::Writer w(os);
          const std::set<int> read = keyframesRead(jobs, half_window);
          w(parts, static_cast<std::uint64_t>(keyframes.size()), static_cast<std::uint64_t>(read.size()));
          for (int k : read) writeKeyframe(w, k, keyframes[static_cast<size_t>(k)]);
          w(jobs);
        },
        true);
    // Every part's verdicts, then the jobs in order again.
    const auto deadline = std::chrono::steady_clock::now() + std::chrono::duration<double>(timeout_seconds);
    std::vector<std::vector<LoopVerdict>> got(static_cast<size_t>(parts));
    for (int p = 0; p < parts; ++p) {
      const std::string verdicts = verdictPath(path, p);
      while (!fs::exists(verdicts)) {
        if (std::chrono::steady_clock::now() > deadline)
          throw std::runtime_error("no verdicts in " + verdicts + " after " + std::to_string(timeout_seconds) +
                                   " s: nothing runs `barymap verify` on " + path + " (barymap-dask?)");
        std::this_thread::sleep_for(std::chrono::milliseconds(20));
      }
      got[static_cast<size_t>(p)] = readVerdicts(verdicts, partSize(jobs.size(), p, parts));
    }
    std::vector<LoopVerdict> out(jobs.size());
    for (size_t j = 0; j < jobs.size(); ++j) out[j] = got[j % parts][j / parts];
    for (int p = 0; p < parts; ++p) fs::remove(verdictPath(path, p));
    fs::remove(path);
    return out;
  };
}

VerificationRound readVerificationRound(const std::string& path) {
  if (!fs::is_regular_file(path)) throw std::runtime_error("cannot open " + path + ": no such file");
  detail::Reader r(path, kRoundMagic, kFileKind);
  VerificationRound round;
  round.config = loadMappingConfig((fs::path(path).parent_path() / "config.yaml").string());
  r(round.parts);
  if (round.parts < 1 || round.parts > 1 << 20) r.fail("holds " + std::to_string(round.parts) + " parts");
  // The merge's keyframes, of which only those the jobs read are held: memory follows the file,
  // not a count it claims.
  const size_t total = r.count(size_t{1} << 31);
  std::map<std::string, std::shared_ptr<const SpillFile>> files;
  for (size_t i = r.count(total); i > 0; --i) readKeyframe(r, total, round, files);
  r(round.jobs);
  for (LoopVerification& j : round.jobs) toRoundIndices(r, round, round.config.loop_closure.submap_half_window, j);
  expectEnd(r, path);
  return round;
}

void verifyRoundPart(const VerificationRound& round, const std::string& round_path, int part, int threads) {
  if (part < 0 || part >= round.parts)
    throw std::invalid_argument("part " + std::to_string(part) + " of a round of " + std::to_string(round.parts));
  std::vector<LoopVerification> mine;
  for (size_t j = static_cast<size_t>(part); j < round.jobs.size(); j += static_cast<size_t>(round.parts))
    mine.push_back(round.jobs[j]);
  const MappingConfig& c = round.config;
  std::vector<LoopVerdict> verdicts =
      verifyLoops(mine, round.keyframes, c.loop_closure, c.registration, c.variance, threads, threads);
  for (LoopVerdict& v : verdicts)
    if (v.attempt.accepted) {
      v.edge.kf_a = round.merge_index[static_cast<size_t>(v.edge.kf_a)];
      v.edge.kf_b = round.merge_index[static_cast<size_t>(v.edge.kf_b)];
    }
  io::writeFileAtomically(
      verdictPath(round_path, part),
      [&](std::ostream& os) {
        os.write(kVerdictMagic, 8);
        detail::Writer w(os);
        w(verdicts);
      },
      true);
}

}  // namespace barymap::frontend
