// libFuzzer harnesses: an input as a file, for the readers that take a path. A reader passes
// when it parses the input or rejects it with an exception; a crash, a sanitizer report, a leak
// or a hang is what libFuzzer finds.
#pragma once

#include <unistd.h>

#include <cstddef>
#include <cstdint>
#include <fstream>
#include <string>

namespace barymap::fuzz {

// The input written to a file of this process in /dev/shm (or /tmp), with `extension`.
inline std::string asFile(const std::uint8_t* data, std::size_t size, const std::string& extension) {
  static const std::string dir = access("/dev/shm", W_OK) == 0 ? "/dev/shm" : "/tmp";
  const std::string path = dir + "/barymap_fuzz_" + std::to_string(getpid()) + extension;
  std::ofstream(path, std::ios::binary | std::ios::trunc).write(reinterpret_cast<const char*>(data), size);
  return path;
}

}  // namespace barymap::fuzz
