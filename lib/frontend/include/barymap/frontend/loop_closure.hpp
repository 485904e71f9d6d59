// Front end: loop closure by proximity, verified by registration. Candidates are earlier
// keyframes within loop_closure.search_radius (plus radius_per_travel times the travel since the
// last accepted loop) of a keyframe's estimate and at least
// min_travel_gap of travel before it, or of another drive (a grid index, loop_candidates.hpp); each is verified by
// registering the query keyframe against the candidate and its neighbours, and accepted under a
// fitness, inlier-ratio and offset bound. Accepted loops become keyframe edges.
#pragma once

#include <barymap/frontend/config.hpp>
#include <barymap/frontend/keyframe_graph.hpp>
#include <barymap/frontend/loop_candidates.hpp>

#include <functional>
#include <map>
#include <optional>
#include <set>
#include <string>
#include <utility>
#include <vector>

namespace barymap::frontend {

struct LoopAttempt {
  int query_scan = 0;
  int candidate_scan = 0;
  double distance = 0.0;  // metres between the estimates when tried
  double fitness = 0.0;
  double inlier_ratio = 0.0;
  double offset = 0.0;  // |t| of the registered loop transform
  bool accepted = false;
  std::string reason;    // why rejected
  double seconds = 0.0;  // the verification's registrations, on one thread
  int round = 0;         // attempts of one round were verified together, from one estimate;
                         // -1: by a chunk's own search, in a chunked run or a merge
};

// One candidate's verification, independent of every other: the candidate keyframe k, the
// query q registered from `estimate`, and the bounds the search state gave when it was planned.
// It reads keyframes k +- loop_closure.submap_half_window and q only.
struct LoopVerification {
  int k = 0, q = 0;
  Eigen::Isometry3d estimate = Eigen::Isometry3d::Identity();
  double distance = 0.0;    // metres between the estimates
  double max_offset = 0.0;  // the loop's largest offset (loop_closure.max_offset, or more)
};
struct LoopVerdict {
  LoopAttempt attempt;
  KeyframeEdge edge;  // when accepted
};
// The keyframes a verification's target may be built of, first to last: the candidate's
// neighbours within `half_window` (loop_closure.submap_half_window), before the query.
std::pair<int, int> targetWindow(const LoopVerification& job, int half_window);
// The verdict of one verification: the same wherever it runs, given the same keyframes.
LoopVerdict verifyLoop(const LoopVerification& job, const std::vector<Keyframe>& keyframes,
                       const LoopClosureConfig& loops, const RegistrationConfig& registration,
                       const VarianceConfig& variance, int threads = 1);
// The verdicts of `jobs`, in order, on `workers` threads; a job alone registers on `threads`.
std::vector<LoopVerdict> verifyLoops(const std::vector<LoopVerification>& jobs, const std::vector<Keyframe>& keyframes,
                                     const LoopClosureConfig& loops, const RegistrationConfig& registration,
                                     const VarianceConfig& variance, int workers, int threads);
// Verifications run elsewhere (other machines): each job's verdict, in order, as verifyLoop gives
// it. Throws when they cannot be run.
using LoopVerifier = std::function<std::vector<LoopVerdict>(const std::vector<LoopVerification>& jobs,
                                                            const std::vector<Keyframe>& keyframes)>;

class LoopCloser {
 public:
  // `threads`: registrations verified at once in searchInOrder; one verified alone shares its
  // per-point work with the helper thread when it is more than 1 (the result is the same).
  LoopCloser(const LoopClosureConfig& loops, const RegistrationConfig& registration, const VarianceConfig& variance,
             int threads = 1);

  // Keyframe k was appended to the keyframe list.
  void addKeyframe(int k, const Keyframe& keyframe);
  // The keyframes moved (a back-end solve): the index is rebuilt before the next search.
  void keyframesMoved() { index_stale_ = true; }
  // Loops found elsewhere (by the chunks of a chunked run, between their own keyframes) and the
  // (candidate, query) pairs tried there. The search then tries only the pairs of keyframes of
  // different chunks (Keyframe::chunk): the pairs within a chunk were its own search's.
  void adoptLoops(const std::vector<KeyframeEdge>& loops, const std::set<std::pair<int, int>>& tried);
  // Tries the candidates of keyframe q (every loop_closure.every_keyframes-th only), each pair
  // once, appending every attempt. `online`: q's estimate may have drifted, so the full radius;
  // otherwise (optimised poses) only as far as a loop may be long. True when one was accepted.
  bool search(int q, const std::vector<Keyframe>& keyframes, bool online, std::vector<LoopAttempt>& attempts);
  // The same for queries[0..], in order, their registrations on the threads. With
  // `stop_at_loop` it stops after the first query with an accepted loop (the caller solves before
  // the next), so the result is the one search() by search() gives. Returns the queries done.
  size_t searchInOrder(const std::vector<int>& queries, const std::vector<Keyframe>& keyframes, bool online,
                       bool stop_at_loop, std::vector<LoopAttempt>& attempts);

  // The verifications of searchInOrder handed to `verifier` instead of the threads (a merge's on
  // a cluster); the decisions are the same.
  void setVerifier(LoopVerifier verifier) { verifier_ = std::move(verifier); }

  const std::vector<KeyframeEdge>& loops() const { return loops_; }
  double seconds() const { return seconds_; }

 private:
  // A query's candidates, from the state before it.
  struct Plan {
    int q = 0;
    Eigen::Isometry3d estimate = Eigen::Isometry3d::Identity();
    std::vector<std::pair<double, int>> candidates;  // (distance, keyframe)
  };
  size_t runSearches(const std::vector<int>& queries, const std::vector<Keyframe>& keyframes, bool online,
                     bool stop_at_loop, int workers, std::vector<LoopAttempt>& attempts);
  void refreshIndex(const std::vector<Keyframe>& keyframes);
  Plan plan(int q, const std::vector<Keyframe>& keyframes, bool online) const;
  // Records the verdicts of a plan's candidates; true when one was accepted.
  bool commit(const Plan& plan, const std::vector<LoopVerdict>& verdicts, bool online, const Keyframe& query,
              std::vector<LoopAttempt>& attempts);
  struct LastLoop {
    int k, q;  // keyframes of the last loop accepted online
    Eigen::Isometry3d T_k_q;
    double travelled;  // of its query
  };
  std::optional<LastLoop> last_loop_;
  // loop_closure.max_offset, or more; `last`: the newest keyframe the search may know of (q
  // online; later keyframes, as in a chunked run's search, do not count).
  double maxOffset(const std::vector<Keyframe>& keyframes, int last) const;
  std::map<int, double> last_loop_travelled_;  // per drive, of the query of its last accepted loop
  std::map<int, int> drive_first_;             // per drive, its first keyframe

  LoopClosureConfig config_;
  RegistrationConfig registration_;
  VarianceConfig variance_;
  int threads_ = 1;
  LoopCandidateIndex index_;
  bool index_stale_ = false;
  std::set<std::pair<int, int>> tried_;  // (candidate, query) keyframe pairs
  std::vector<KeyframeEdge> loops_;
  double seconds_ = 0.0;
  int rounds_ = 0;
  LoopVerifier verifier_;
};

}  // namespace barymap::frontend
