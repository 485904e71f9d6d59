// libFuzzer: the PLY reader on bytes, with the per-point time path.
#include <barymap/io/scan_readers.hpp>

#include <cstddef>
#include <cstdint>
#include <stdexcept>
#include <string>
#include <vector>

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string bytes(reinterpret_cast<const char*>(data), size);
  try {
    std::vector<double> time;
    const auto points = barymap::io::parsePly(bytes, "fuzz.ply", &time);
    if (!time.empty() && time.size() != points.size()) __builtin_trap();
  } catch (const std::exception&) {
  }
  return 0;
}
