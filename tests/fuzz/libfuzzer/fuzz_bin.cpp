// libFuzzer: the KITTI / nuScenes .bin reader on bytes, both layouts and the layout guess.
#include <barymap/io/scan_readers.hpp>

#include <cstddef>
#include <cstdint>
#include <stdexcept>
#include <string>

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string bytes(reinterpret_cast<const char*>(data), size);
  barymap::io::likelyBinFields(bytes);
  for (int fields : {4, 5}) {
    try {
      if (barymap::io::parseKittiBin(bytes, "fuzz.bin", nullptr, fields).size() * 4 * fields != size) __builtin_trap();
    } catch (const std::exception&) {
    }
  }
  return 0;
}
