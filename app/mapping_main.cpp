// App: `barymap-mapping`, the mapping commands of `barymap` (map, map-chunk, merge, verify, assemble), which
// `barymap` hands them to: the one executable that loads the front end (PCL, MRPT, ROS).
#include "cli.hpp"

#include <cstring>
#include <iostream>

int main(int argc, char** argv) {
  const std::string command = argc >= 2 ? argv[1] : "";
  if (command == "map") return barymap::app::runMap(argc, argv);
  if (command == "map-chunk") return barymap::app::runMapChunk(argc, argv);
  if (command == "merge") return barymap::app::runMerge(argc, argv);
  if (command == "verify") return barymap::app::runVerify(argc, argv);
  if (command == "assemble") return barymap::app::runAssemble(argc, argv);
  std::cerr << "barymap-mapping: runs barymap's map, map-chunk, merge, verify and assemble (`barymap --help`)\n";
  return 2;
}
