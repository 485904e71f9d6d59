// I/O: files written completely or not at all.
#pragma once

#include <functional>
#include <ostream>
#include <string>

namespace barymap::io {

// Calls `write` on a stream to a temporary file beside `path`, flushes it to disk and renames it
// over `path`. On any failure (the callback throws, the disk is full, the folder is missing) the
// temporary is removed, `path` is left as it was, and std::runtime_error names the file.
void writeFileAtomically(const std::string& path, const std::function<void(std::ostream&)>& write, bool binary = false);

}  // namespace barymap::io
