// I/O: a folder of outputs written as one set. One process at a time writes into it (a lock);
// the files of a run are written into a staging folder inside it and moved into place only when
// all of them exist, the report last, so a reader finds the last complete set (or the new one),
// never a mix. What killed runs left behind (temporary files, staging folders) is removed.
#pragma once

#include <string>
#include <vector>

namespace barymap::io {

class OutputFolder {
 public:
  // Creates `dir` if needed and takes its lock (`dir`/.barymap.lock). Throws std::runtime_error
  // when another process holds it. `owned`: the names of the files a run writes; any of them a
  // run does not write again is removed at commit (it would belong to an older run).
  OutputFolder(const std::string& dir, std::vector<std::string> owned);
  ~OutputFolder();  // an uncommitted staging folder is removed, the lock released
  OutputFolder(const OutputFolder&) = delete;
  OutputFolder& operator=(const OutputFolder&) = delete;

  // The staging folder: write the set's files here, by their final names.
  const std::string& staging() const { return staging_; }
  std::string staged(const std::string& name) const;
  // Moves every staged file into the folder, `last` after all the others.
  void commit(const std::string& last);

 private:
  std::string dir_, staging_;
  std::vector<std::string> owned_;
  int lock_fd_ = -1;
};

}  // namespace barymap::io
