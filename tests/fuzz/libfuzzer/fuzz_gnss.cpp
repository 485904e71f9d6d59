// libFuzzer: the GNSS CSV reader, keyed by time (`map`) and by vertex (`optimize`).
#include <barymap/io/gnss_io.hpp>

#include "harness.hpp"

#include <stdexcept>

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string path = barymap::fuzz::asFile(data, size, ".csv");
  for (const char* key : {"time", "vertex"}) {
    try {
      barymap::io::readGnssCsv(path, key);
    } catch (const std::exception&) {
    }
  }
  return 0;
}
