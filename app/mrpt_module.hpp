// App: the MRPT module (mrpt_plugin.cpp), loaded on first use from beside barymap-mapping (the
// build tree) or from the installed library folder.
#pragma once

#include <barymap/frontend/mapping.hpp>
#include <barymap/frontend/scan_source.hpp>

#include <memory>
#include <string>

namespace barymap::app {

// The rawlog's 3D sensor `sensor_label` (empty: the only one) as a scan source; the module's
// errors (std::invalid_argument for the label) pass through. std::runtime_error when the
// module cannot be loaded.
std::unique_ptr<frontend::ScanSource> openRawlog(const std::string& path, const std::string& sensor_label);
// map.simplemap: the keyframes at their optimised poses with their clouds (mrpt::maps::CSimpleMap).
void writeSimpleMap(const std::string& path, const frontend::MappingResult& result);

}  // namespace barymap::app
