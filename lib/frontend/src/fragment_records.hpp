// Front end (internal): the records a fragment stores (and a merge's loop verifications handed
// out, loop_tasks.hpp), each described once. fields(a, record)
// lists a record's fields in their order on disk; the same list writes it (Writer), reads it
// back (Reader) and names its layout (Layout), so a field cannot be written and not read, and a
// change of any record changes the layout a fragment is checked against.
//
// Values are stored as they are in memory (a fragment is read on a machine of the same byte
// order; the manifest's checksums catch anything else): int as int32, bool as uint8, enums as
// int32 within their range, strings and sequences with a 64-bit length.
#pragma once

#include <barymap/frontend/keyframe_graph.hpp>
#include <barymap/frontend/loop_closure.hpp>
#include <barymap/frontend/mapping.hpp>
#include <barymap/io/gnss_io.hpp>

#include "chunks.hpp"

#include <algorithm>
#include <cstdint>
#include <cstring>
#include <fstream>
#include <map>
#include <ostream>
#include <stdexcept>
#include <string>
#include <type_traits>
#include <utility>
#include <vector>

namespace barymap::frontend::detail {

// The header of a chunk's track: what it was made from and how far it got.
struct TrackHeader {
  ScanList list;
  Chunk chunk;
  ReadCount count;
  bool ended = false;
  int deskewed_scans = 0;
  std::map<std::string, double> stage_seconds;
};

template <class A>
void fields(A& a, ScanFile& f) {
  a(f.path, f.name, f.time);
}
template <class A>
void fields(A& a, OdometryStep& s) {
  a(s.T_world_scan, s.fitness, s.inlier_ratio, s.prior_radius, s.weakest_constraint, s.matches, s.starts);
  a.bounded(s.decision, StepDecision::Prior);
  a(s.degraded, s.degenerate, s.ambiguous, s.speed_jump, s.previous_speed_jump, s.weak_direction);
}
template <class A>
void fields(A& a, ScanRecord& r) {
  a(r.file, r.step, r.T_world, r.skipped, r.skip_reason, r.keyframe);
}
template <class A>
void fields(A& a, Keyframe& k) {
  a(k.scan, k.T_world, k.travelled, k.drive);
}
template <class A>
void fields(A& a, KeyframeEdge& e) {
  a(e.kf_a, e.kf_b, e.T_a_b, e.information);
}
template <class A>
void fields(A& a, LoopVerification& j) {
  a(j.k, j.q, j.estimate, j.distance, j.max_offset);
}
template <class A>
void fields(A& a, LoopAttempt& t) {
  a(t.query_scan, t.candidate_scan, t.distance, t.fitness, t.inlier_ratio, t.offset, t.accepted, t.reason, t.seconds,
    t.round);
}
template <class A>
void fields(A& a, LoopVerdict& v) {
  a(v.attempt, v.edge);
}
template <class A>
void fields(A& a, ScanAttachment& s) {
  a(s.keyframe, s.T_kf_scan);
}
template <class A>
void fields(A& a, io::GeodeticFix& x) {
  a(x.vertex, x.time, x.lat, x.lon, x.alt, x.has_altitude, x.sigma_h, x.sigma_v, x.line);
}
template <class A>
void fields(A& a, Chunk& c) {
  a(c.begin, c.own, c.end);
}
template <class A>
void fields(A& a, ReadCount& c) {
  a(c.readable, c.first_error, c.last);
}
template <class A>
void fields(A& a, TrackHeader& h) {
  a(h.list.files, h.list.time_source, h.list.warnings, h.list.skipped_entries);
  a(h.chunk, h.count, h.ended, h.deskewed_scans, h.stage_seconds);
}

template <class T>
constexpr bool kIsEigen = std::is_base_of_v<Eigen::EigenBase<T>, T>;

template <class T>
struct IsVector : std::false_type {};
template <class T, class Allocator>
struct IsVector<std::vector<T, Allocator>> : std::true_type {};
template <class T>
struct IsMap : std::false_type {};
template <class K, class V>
struct IsMap<std::map<K, V>> : std::true_type {};
template <class T>
struct IsPair : std::false_type {};
template <class K, class V>
struct IsPair<std::pair<K, V>> : std::true_type {};

// On-disk type of a plain value.
template <class T>
using Stored = std::conditional_t<std::is_same_v<T, bool>, std::uint8_t,
                                  std::conditional_t<std::is_same_v<T, int>, std::int32_t, T>>;

class Writer {
 public:
  explicit Writer(std::ostream& os) : os_(os) {}
  template <class... T>
  void operator()(const T&... v) {
    (put(v), ...);
  }
  template <class E>
  void bounded(const E& e, E) {
    put(static_cast<std::int32_t>(e));
  }
  template <class T>
  void put(const T& v) {
    if constexpr (kIsEigen<T>) {
      os_.write(reinterpret_cast<const char*>(v.data()), sizeof(typename T::Scalar) * T::SizeAtCompileTime);
    } else if constexpr (std::is_same_v<T, Eigen::Isometry3d>) {
      put(Eigen::Matrix4d(v.matrix()));
    } else if constexpr (std::is_same_v<T, std::string>) {
      put<std::uint64_t>(v.size());
      os_.write(v.data(), static_cast<std::streamsize>(v.size()));
    } else if constexpr (IsVector<T>::value || IsMap<T>::value) {
      put<std::uint64_t>(v.size());
      for (const auto& item : v) put(item);
    } else if constexpr (IsPair<T>::value) {
      put(v.first), put(v.second);
    } else if constexpr (std::is_arithmetic_v<T>) {
      const Stored<T> s = static_cast<Stored<T>>(v);
      os_.write(reinterpret_cast<const char*>(&s), sizeof s);
    } else {
      fields(*this, const_cast<T&>(v));  // a record: fields() only reads it through a Writer
    }
  }

 private:
  std::ostream& os_;
};

class Reader {
 public:
  // `kind`: what a file with another magic is not.
  Reader(const std::string& path, const char (&magic)[8], const std::string& kind = "a fragment file")
      : path_(path), in_(path, std::ios::binary) {
    char m[8];
    if (!in_.read(m, 8) || std::memcmp(m, magic, 8) != 0) fail("not " + kind + " of this version");
    in_.seekg(0, std::ios::end);
    size_ = static_cast<std::uint64_t>(in_.tellg());
    in_.seekg(8);
  }
  template <class... T>
  void operator()(T&... v) {
    (get(v), ...);
  }
  template <class E>
  void bounded(E& e, E last) {
    std::int32_t v = 0;
    get(v);
    if (v < 0 || v > static_cast<std::int32_t>(last)) fail("holds an unknown value (" + std::to_string(v) + ")");
    e = static_cast<E>(v);
  }
  template <class T>
  void get(T& v) {
    if constexpr (kIsEigen<T>) {
      read(v.data(), sizeof(typename T::Scalar) * T::SizeAtCompileTime);
      if (!v.allFinite()) fail("holds a value that is not finite");
    } else if constexpr (std::is_same_v<T, Eigen::Isometry3d>) {
      Eigen::Matrix4d m;
      get(m);
      v.matrix() = m;
    } else if constexpr (std::is_same_v<T, std::string>) {
      v.resize(count(size_t(1) << 30));
      read(v.data(), v.size());
    } else if constexpr (IsVector<T>::value) {
      v.resize(count(size_t(1) << 28));
      for (auto& item : v) get(item);
    } else if constexpr (IsMap<T>::value) {
      v.clear();
      for (size_t n = count(size_t(1) << 28); n > 0; --n) {
        typename T::key_type key{};
        typename T::mapped_type value{};
        get(key), get(value);
        v[key] = std::move(value);
      }
    } else if constexpr (IsPair<T>::value) {
      get(v.first), get(v.second);
    } else if constexpr (std::is_arithmetic_v<T>) {
      Stored<T> s{};
      read(&s, sizeof s);
      v = static_cast<T>(s);
    } else {
      fields(*this, v);
    }
  }
  // A count of at most `limit` items.
  size_t count(size_t limit) {
    std::uint64_t n = 0;
    get(n);
    if (n > limit) fail("holds a count of " + std::to_string(n) + " where at most " + std::to_string(limit) + " fit");
    return static_cast<size_t>(n);
  }
  [[noreturn]] void fail(const std::string& why) const { throw std::runtime_error(path_ + ": " + why); }
  // Where the next byte is read from in the file, and skipping bytes (records read in place).
  std::uint64_t position() const { return base_ + next_; }
  void skip(std::uint64_t bytes) {
    if (bytes > size_ - position()) fail("ends early");
    const std::uint64_t target = position() + bytes;
    if (target <= base_ + end_) {
      next_ = static_cast<size_t>(target - base_);
      return;
    }
    in_.clear();
    in_.seekg(static_cast<std::streamoff>(target));
    base_ = target;
    next_ = end_ = 0;
  }

 private:
  // Through a buffer of its own: records are read a few bytes at a time, and a stream's
  // per-call checks cost more than the copy.
  void read(void* data, size_t bytes) {
    char* out = static_cast<char*>(data);
    while (bytes > 0) {
      if (next_ == end_) {
        in_.read(buffer_.data(), static_cast<std::streamsize>(buffer_.size()));
        base_ += end_;
        next_ = 0;
        end_ = static_cast<size_t>(in_.gcount());
        if (end_ == 0) fail("ends early");
      }
      const size_t take = std::min(bytes, end_ - next_);
      std::memcpy(out, buffer_.data() + next_, take);
      next_ += take, out += take, bytes -= take;
    }
  }
  std::string path_;
  std::ifstream in_;
  std::vector<char> buffer_ = std::vector<char>(size_t{1} << 16);
  size_t next_ = 0, end_ = 0;
  std::uint64_t base_ = 8, size_ = 0;  // the file offset of buffer_[0] (after the magic); the file's size
};

// The layout of a record as text: its fields' stored types in order ("f64 i32 str [..]..."), so
// that a fragment is read only by a build whose records are laid out as the writer's.
class Layout {
 public:
  template <class... T>
  void operator()(T&... v) {
    (add(v), ...);
  }
  template <class E>
  void bounded(E&, E last) {
    text_ += "e" + std::to_string(static_cast<int>(last)) + " ";
  }
  const std::string& text() const { return text_; }

  template <class T>
  void add(T& v) {
    if constexpr (kIsEigen<T>)
      text_ += "m" + std::to_string(T::RowsAtCompileTime) + "x" + std::to_string(T::ColsAtCompileTime) + " ";
    else if constexpr (std::is_same_v<T, Eigen::Isometry3d>)
      text_ += "T ";
    else if constexpr (std::is_same_v<T, std::string>)
      text_ += "s ";
    else if constexpr (IsVector<T>::value) {
      typename T::value_type item{};
      text_ += "[", add(item), text_ += "] ";
    } else if constexpr (IsMap<T>::value) {
      typename T::key_type key{};
      typename T::mapped_type value{};
      text_ += "[", add(key), add(value), text_ += "] ";
    } else if constexpr (IsPair<T>::value) {
      add(v.first), add(v.second);
    } else if constexpr (std::is_arithmetic_v<T>) {
      text_ += std::string(std::is_floating_point_v<T>   ? "f"
                           : std::is_signed_v<Stored<T>> ? "i"
                                                         : "u") +
               std::to_string(8 * sizeof(Stored<T>)) + " ";
    } else {
      text_ += "{";
      fields(*this, v);
      text_ += "} ";
    }
  }

 private:
  std::string text_;
};

// The layout of every record a fragment stores.
inline std::string fragmentLayout() {
  Layout layout;
  TrackHeader header;
  ScanRecord record;
  Keyframe keyframe;
  KeyframeEdge edge;
  ScanAttachment attachment;
  io::GeodeticFix fix;
  LoopAttempt attempt;
  layout(header, record, keyframe, edge, attachment, fix, attempt);
  return layout.text();
}

}  // namespace barymap::frontend::detail
