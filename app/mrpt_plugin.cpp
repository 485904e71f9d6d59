// App: MRPT support of `barymap-mapping` as a module it loads only for a rawlog or --simplemap:
// MRPT's libraries are most of what a mapping process would load, and linked they cost every
// run its start-up (docs/benchmarks.md). The entry points take and return C++ objects: the
// module is built with the executable.
#include <barymap/mrpt/rawlog_source.hpp>

extern "C" {

__attribute__((visibility("default"))) barymap::frontend::ScanSource* barymap_mrpt_open_rawlog(
    const std::string& path, const std::string& sensor_label) {
  return new barymap::mrpt::RawlogScanSource(path, sensor_label);
}

__attribute__((visibility("default"))) void barymap_mrpt_write_simplemap(const std::string& path,
                                                                         const barymap::frontend::MappingResult& r) {
  barymap::mrpt::writeSimpleMap(path, r);
}
}
