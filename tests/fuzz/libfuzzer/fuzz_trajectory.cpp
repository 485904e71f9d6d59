// libFuzzer: the trajectory reader (KITTI, TUM or g2o vertices, told apart by their content).
#include <barymap/io/trajectory_io.hpp>

#include "harness.hpp"

#include <stdexcept>

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  try {
    barymap::io::readTrajectory(barymap::fuzz::asFile(data, size, ".txt"));
  } catch (const std::exception&) {
  }
  return 0;
}
