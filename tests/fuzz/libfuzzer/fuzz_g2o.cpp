// libFuzzer: the pose-graph reader (g2o, and TORO by its extension on every other input).
#include <barymap/io/graph_io.hpp>

#include "harness.hpp"

#include <stdexcept>

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  try {
    barymap::io::readGraph(barymap::fuzz::asFile(data, size, size % 2 ? ".graph" : ".g2o"));
  } catch (const std::exception&) {
  }
  return 0;
}
