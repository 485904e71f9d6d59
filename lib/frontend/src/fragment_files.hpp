// Front end (internal): a fragment folder read back (fragment.cpp), for the merge (merge.cpp).
#pragma once

#include <barymap/frontend/config.hpp>
#include <barymap/io/gnss_io.hpp>

#include "chunks.hpp"

#include <string>
#include <vector>

namespace barymap::frontend::detail {

// One fragment read back: its track, what it was made from, and which scans it owns.
struct Fragment {
  std::string dir;
  std::string scan_list, config;  // checksums
  Chunk chunk;
  ChunkTrack track;
  ScanList list;
  std::string config_text;    // config_used.yaml
  MappingConfig config_used;  // parsed
  std::string input;          // the scans it was made from
  bool has_gnss = false;
  std::vector<io::GeodeticFix> fixes;  // gnss.bin
};

// Reads and checks a fragment folder (manifest, sizes, checksums, format and record layout, the
// records' consistency); std::runtime_error naming the fragment and what is wrong otherwise.
Fragment readFragment(const std::string& dir);

}  // namespace barymap::frontend::detail
