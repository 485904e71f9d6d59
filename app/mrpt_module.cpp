// App: loading the MRPT module (see mrpt_module.hpp).
#include "mrpt_module.hpp"

#include <dlfcn.h>

#include <filesystem>
#include <stdexcept>
#include <vector>

namespace barymap::app {

namespace {

using OpenRawlog = frontend::ScanSource* (*)(const std::string&, const std::string&);
using WriteSimpleMap = void (*)(const std::string&, const frontend::MappingResult&);

// Opened once and never closed: the scan sources it makes live in its code.
void* module() {
  static void* handle = [] {
    const std::filesystem::path exe = std::filesystem::read_symlink("/proc/self/exe").parent_path();
    const std::vector<std::filesystem::path> places = {exe / BARYMAP_MRPT_MODULE,
                                                       exe / BARYMAP_MRPT_MODULE_INSTALLED / BARYMAP_MRPT_MODULE};
    std::string errors;
    for (const auto& p : places) {
      if (!std::filesystem::exists(p)) continue;
      if (void* h = dlopen(p.c_str(), RTLD_NOW | RTLD_LOCAL)) return h;
      errors += std::string(" ") + dlerror();
    }
    throw std::runtime_error("cannot load barymap's MRPT support (" + std::string(BARYMAP_MRPT_MODULE) + ", beside " +
                             exe.string() + " or in " +
                             (exe / BARYMAP_MRPT_MODULE_INSTALLED).lexically_normal().string() + ")" +
                             (errors.empty() ? ": it is not installed" : ":" + errors));
  }();
  return handle;
}

template <class F>
F entry(const char* name) {
  void* f = dlsym(module(), name);
  if (!f) throw std::runtime_error(std::string("barymap's MRPT module has no ") + name + ": reinstall barymap");
  return reinterpret_cast<F>(f);
}

}  // namespace

std::unique_ptr<frontend::ScanSource> openRawlog(const std::string& path, const std::string& sensor_label) {
  return std::unique_ptr<frontend::ScanSource>(entry<OpenRawlog>("barymap_mrpt_open_rawlog")(path, sensor_label));
}

void writeSimpleMap(const std::string& path, const frontend::MappingResult& result) {
  entry<WriteSimpleMap>("barymap_mrpt_write_simplemap")(path, result);
}

}  // namespace barymap::app
