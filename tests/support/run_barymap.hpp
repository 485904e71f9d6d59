// Tests: running the built `barymap` tool (BARYMAP_EXE) as a user does, and reading what it wrote.
#pragma once

#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <string>

namespace barymap::test {

// Runs `barymap ARGS` with stdout and stderr into `log`; returns its exit code.
inline int run(const std::string& args, const std::filesystem::path& log) {
  const std::string cmd = std::string(BARYMAP_EXE) + " " + args + " > " + log.string() + " 2>&1";
  return WEXITSTATUS(std::system(cmd.c_str()));
}

inline std::string slurp(const std::filesystem::path& p) {
  std::ifstream in(p, std::ios::binary);
  return std::string((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
}

}  // namespace barymap::test
