// Front end: a merge's loop verifications handed out as files, for other machines (barymap-dask).
// Each round of the loop search becomes a round file in a folder every machine sees: its jobs
// and the keyframes they read, whose clouds stay where they lie in the fragments. Part i of P of
// a round (its jobs i, i + P, ...) is verified by `barymap verify` into a verdict file, written
// whole or not at all; the merge waits for the P verdict files and goes on with the same
// decisions as its own threads make.
#pragma once

#include <barymap/frontend/config.hpp>
#include <barymap/frontend/loop_closure.hpp>

#include <string>
#include <vector>

namespace barymap::frontend {

struct VerificationRound {
  MappingConfig config;                // the merge's (its loop_closure, registration, variance)
  std::vector<Keyframe> keyframes;     // those the jobs read, in the merge's order
  std::vector<int> merge_index;        // each one's index among the merge's keyframes
  std::vector<LoopVerification> jobs;  // their k and q index `keyframes`
  int parts = 1;
};

// `dir`/config.yaml (`config` as it is at the first call: a merge's, once its fragments are
// read; it must outlive the verifier), then `dir`/round-NNNN.jobs for each call: a LoopVerifier
// that waits up to `timeout_seconds` for the round's `parts` verdict files (std::runtime_error
// then), reads them and removes the round's files.
LoopVerifier filesVerifier(const MappingConfig& config, const std::string& dir, int parts, double timeout_seconds);

// A round file read back (std::runtime_error naming it when it is not one, or is cut short).
VerificationRound readVerificationRound(const std::string& path);
// The verdict file of part `part` of the round file `round_path`.
std::string verdictPath(const std::string& round_path, int part);
// Verifies part `part` of `round` on up to `threads` threads and writes its verdict file.
void verifyRoundPart(const VerificationRound& round, const std::string& round_path, int part, int threads);

}  // namespace barymap::frontend
