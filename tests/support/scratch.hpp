// Tests' scratch folder: in the build tree, not under one name in /tmp, so that the suites of two
// builds run at once (a sanitizer build beside a release one) never share or delete each other's
// files.
#pragma once

#include <filesystem>

namespace barymap::test {

inline std::filesystem::path scratchDir() {
  const std::filesystem::path dir = BARYMAP_TEST_SCRATCH;
  std::filesystem::create_directories(dir);
  return dir;
}

}  // namespace barymap::test
