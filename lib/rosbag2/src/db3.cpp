// rosbag2's SQLite storage: a `topics` table (id, name, type, serialization_format, ...) and a
// `messages` table (id, topic_id, timestamp, data), opened read-only. A message is found again by
// its rowid (rosbag2's id is an alias of it; a file whose id is not stays consistent).
#include "storage.hpp"

#include <sqlite3.h>

#include <algorithm>
#include <filesystem>
#include <stdexcept>

namespace barymap::rosbag2::detail {

namespace {

class Statement {
 public:
  Statement(sqlite3* db, const std::string& sql, const std::string& path) {
    if (sqlite3_prepare_v2(db, sql.c_str(), -1, &s_, nullptr) != SQLITE_OK)
      throw std::runtime_error("'" + path + "' is not a rosbag2 SQLite file: " + sqlite3_errmsg(db));
  }
  ~Statement() { sqlite3_finalize(s_); }
  sqlite3_stmt* get() { return s_; }

 private:
  sqlite3_stmt* s_ = nullptr;
};

class Db3Storage : public Storage {
 public:
  explicit Db3Storage(const std::string& path) : path_(path) {
    // SQLite says only "unable to open database file" for a path that is not there.
    if (!std::filesystem::exists(path)) throw std::runtime_error("'" + path + "' does not exist");
    if (sqlite3_open_v2(path.c_str(), &db_, SQLITE_OPEN_READONLY, nullptr) != SQLITE_OK) {
      const std::string why = db_ ? sqlite3_errmsg(db_) : "out of memory";
      sqlite3_close(db_);
      throw std::runtime_error("cannot open '" + path + "' as SQLite: " + why);
    }
    try {
      Statement s(db_, "SELECT id, name, type FROM topics", path_);
      while (step(s.get(), "its topics")) {
        const auto id = sqlite3_column_int64(s.get(), 0);
        ids_.push_back({id, text(s.get(), 1)});
        topics_.push_back({text(s.get(), 1), text(s.get(), 2), 0});
      }
      Statement c(db_, "SELECT topic_id, COUNT(*) FROM messages GROUP BY topic_id", path_);
      while (step(c.get(), "its message counts"))
        for (size_t k = 0; k < ids_.size(); ++k)
          if (ids_[k].first == sqlite3_column_int64(c.get(), 0)) topics_[k].messages = sqlite3_column_int64(c.get(), 1);
    } catch (...) {
      sqlite3_close(db_);
      throw;
    }
  }
  ~Db3Storage() override { sqlite3_close(db_); }

  std::vector<io::BagTopic> topics() override { return topics_; }

  void forEach(const std::vector<std::string>& topics, const MessageVisitor& visit) override {
    for (size_t k = 0; k < ids_.size(); ++k) {
      if (std::find(topics.begin(), topics.end(), ids_[k].second) == topics.end()) continue;
      // By rowid, unique whatever the file says of its id column.
      Statement s(db_, "SELECT rowid, timestamp, data FROM messages WHERE topic_id = ? ORDER BY timestamp, rowid",
                  path_);
      sqlite3_bind_int64(s.get(), 1, ids_[k].first);
      while (step(s.get(), "its messages")) {
        const auto* data = static_cast<const std::uint8_t*>(sqlite3_column_blob(s.get(), 2));
        const auto size = static_cast<size_t>(sqlite3_column_bytes(s.get(), 2));
        const MessagePlace place{0, static_cast<std::uint64_t>(sqlite3_column_int64(s.get(), 0))};
        visit(ids_[k].second, place, static_cast<std::uint64_t>(sqlite3_column_int64(s.get(), 1)), data, size);
      }
    }
  }

  void read(const MessagePlace& place, std::vector<std::uint8_t>& out) override {
    Statement s(db_, "SELECT data FROM messages WHERE rowid = ?", path_);
    sqlite3_bind_int64(s.get(), 1, static_cast<sqlite3_int64>(place.offset));
    if (!step(s.get(), "a message")) throw std::runtime_error("message " + std::to_string(place.offset) + " is gone");
    const auto* data = static_cast<const std::uint8_t*>(sqlite3_column_blob(s.get(), 0));
    out.assign(data, data + sqlite3_column_bytes(s.get(), 0));
  }

 private:
  bool step(sqlite3_stmt* s, const char* what) {
    const int r = sqlite3_step(s);
    if (r == SQLITE_ROW) return true;
    if (r == SQLITE_DONE) return false;
    throw std::runtime_error("'" + path_ + "': cannot read " + what + ": " + sqlite3_errmsg(db_));
  }
  static std::string text(sqlite3_stmt* s, int col) {
    const unsigned char* t = sqlite3_column_text(s, col);
    return t ? reinterpret_cast<const char*>(t) : "";
  }

  std::string path_;
  sqlite3* db_ = nullptr;
  std::vector<std::pair<sqlite3_int64, std::string>> ids_;
  std::vector<io::BagTopic> topics_;
};

}  // namespace

std::unique_ptr<Storage> openDb3(const std::string& path) { return std::make_unique<Db3Storage>(path); }

}  // namespace barymap::rosbag2::detail
