// I/O: checked scan readers (see scan_readers.hpp). The whole file is read into memory (a scan is
// megabytes) and parsed within its bounds; every allocation is bounded by the file's size.
#include <barymap/io/scan_readers.hpp>

#include "text_parse.hpp"

#include <algorithm>
#include <cctype>
#include <cerrno>
#include <cmath>
#include <cstdint>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <limits>
#include <map>
#include <sstream>
#include <stdexcept>

namespace barymap::io {

namespace {

using u64 = std::uint64_t;

[[noreturn]] void fail(const std::string& name, const std::string& why) { throw std::runtime_error(name + ": " + why); }

std::string readAll(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw detail::cannotOpen("scan", path);
  std::ostringstream os;
  os << in.rdbuf();
  if (in.bad()) fail(path, "read error");
  return os.str();
}

u64 mulChecked(u64 a, u64 b, const std::string& name, const char* what) {
  u64 r;
  if (__builtin_mul_overflow(a, b, &r)) fail(name, std::string(what) + " overflows");
  return r;
}

// A whole token as an unsigned integer (no sign, no exponent), else an error naming `what`.
u64 toCount(const std::string& token, const std::string& name, const char* what) {
  if (token.empty() || !std::all_of(token.begin(), token.end(), [](unsigned char c) { return std::isdigit(c); }))
    fail(name, std::string(what) + " '" + token.substr(0, 32) + "' is not a non-negative integer");
  errno = 0;
  const unsigned long long v = std::strtoull(token.c_str(), nullptr, 10);
  if (errno == ERANGE) fail(name, std::string(what) + " '" + token.substr(0, 32) + "' is out of range");
  return v;
}

std::vector<std::string> words(const std::string& line) {
  std::vector<std::string> out;
  std::istringstream ls(line);
  for (std::string w; ls >> w;) out.push_back(w);
  return out;
}

// A scalar of a numeric type in a binary record, converted to double.
enum class Scalar { I8, U8, I16, U16, I32, U32, I64, U64, F32, F64 };

int scalarSize(Scalar s) {
  switch (s) {
    case Scalar::I8:
    case Scalar::U8: return 1;
    case Scalar::I16:
    case Scalar::U16: return 2;
    case Scalar::I32:
    case Scalar::U32:
    case Scalar::F32: return 4;
    default: return 8;
  }
}

double readScalar(const char* p, Scalar s, bool big_endian) {
  unsigned char b[8];
  const int n = scalarSize(s);
  std::memcpy(b, p, n);
  if (big_endian) std::reverse(b, b + n);
  switch (s) {
    case Scalar::I8: {
      std::int8_t v;
      std::memcpy(&v, b, 1);
      return v;
    }
    case Scalar::U8: return b[0];
    case Scalar::I16: {
      std::int16_t v;
      std::memcpy(&v, b, 2);
      return v;
    }
    case Scalar::U16: {
      std::uint16_t v;
      std::memcpy(&v, b, 2);
      return v;
    }
    case Scalar::I32: {
      std::int32_t v;
      std::memcpy(&v, b, 4);
      return v;
    }
    case Scalar::U32: {
      std::uint32_t v;
      std::memcpy(&v, b, 4);
      return v;
    }
    case Scalar::I64: {
      std::int64_t v;
      std::memcpy(&v, b, 8);
      return static_cast<double>(v);
    }
    case Scalar::U64: {
      std::uint64_t v;
      std::memcpy(&v, b, 8);
      return static_cast<double>(v);
    }
    case Scalar::F32: {
      float v;
      std::memcpy(&v, b, 4);
      return v;
    }
    case Scalar::F64: {
      double v;
      std::memcpy(&v, b, 8);
      return v;
    }
  }
  return 0.0;
}

// A float32 coordinate, read exactly as stored when it is one (no double round trip changes it).
float toFloat(double v) {
  if (std::isnan(v)) return std::numeric_limits<float>::quiet_NaN();
  return static_cast<float>(v);
}

// An ASCII number token (PCD/PLY values may be "nan" or "inf"). Read as a float when the field is
// one, so that the value is the nearest float to the text (no double rounding).
double asciiNumber(const std::string& token, const std::string& name, Scalar type = Scalar::F64) {
  char* end = nullptr;
  const double v = type == Scalar::F32 ? std::strtof(token.c_str(), &end) : std::strtod(token.c_str(), &end);
  if (end == token.c_str() || *end != '\0') fail(name, "value '" + token.substr(0, 32) + "' is not a number");
  return v;
}

// The next line of `bytes` from `pos` (without its end of line); false at the end.
bool nextLine(const std::string& bytes, size_t& pos, std::string& line) {
  if (pos >= bytes.size()) return false;
  const size_t nl = bytes.find('\n', pos);
  const size_t end = nl == std::string::npos ? bytes.size() : nl;
  line.assign(bytes, pos, end - pos);
  if (!line.empty() && line.back() == '\r') line.pop_back();
  pos = nl == std::string::npos ? bytes.size() : nl + 1;
  return true;
}

// PCD binary_compressed payloads are LZF (liblzf's format): literal runs and back references.
bool lzfDecompress(const unsigned char* in, size_t in_len, unsigned char* out, size_t out_len) {
  size_t ip = 0, op = 0;
  while (ip < in_len) {
    const unsigned ctrl = in[ip++];
    if (ctrl < 32) {  // a literal run of ctrl + 1 bytes
      const size_t len = ctrl + 1;
      if (ip + len > in_len || op + len > out_len) return false;
      std::memcpy(out + op, in + ip, len);
      ip += len, op += len;
    } else {  // a back reference
      size_t len = ctrl >> 5;
      if (len == 7) {
        if (ip >= in_len) return false;
        len += in[ip++];
      }
      len += 2;
      if (ip >= in_len) return false;
      const size_t back = ((ctrl & 0x1f) << 8) + in[ip++] + 1;
      if (back > op || op + len > out_len) return false;
      for (size_t k = 0; k < len; ++k, ++op) out[op] = out[op - back];
    }
  }
  return op == out_len;
}

// A field of a PCD record (its offset and type in one point's row).
struct PcdField {
  std::string name;
  Scalar type = Scalar::F32;
  u64 count = 1;
  u64 offset = 0;  // bytes from the start of a point (binary), or value index (ascii)
};

Scalar pcdScalar(char type, u64 size, const std::string& name, const std::string& field) {
  if (type == 'F' && size == 4) return Scalar::F32;
  if (type == 'F' && size == 8) return Scalar::F64;
  if (type == 'U' || type == 'I') {
    const bool u = type == 'U';
    if (size == 1) return u ? Scalar::U8 : Scalar::I8;
    if (size == 2) return u ? Scalar::U16 : Scalar::I16;
    if (size == 4) return u ? Scalar::U32 : Scalar::I32;
    if (size == 8) return u ? Scalar::U64 : Scalar::I64;
  }
  fail(name, "PCD field '" + field + "': TYPE " + std::string(1, type) + " with SIZE " + std::to_string(size) +
                 " is not a supported number type");
}

}  // namespace

namespace {

// A PCD header, checked: the fields' layout, the ones barymap reads, the point count and where
// the data starts.
struct PcdHeader {
  std::vector<PcdField> layout;
  const PcdField *x = nullptr, *y = nullptr, *z = nullptr, *intensity = nullptr;
  const PcdField* time = nullptr;  // per-point time, by the names drivers use
  u64 points = 0, point_size = 0, values_per_point = 0;
  std::string data;  // ascii, binary or binary_compressed
  size_t body = 0;   // offset of the data
};

// The header's lines, keyword by keyword, up to DATA.
std::map<std::string, std::vector<std::string>> pcdHeaderLines(const std::string& bytes, const std::string& name,
                                                               size_t& pos) {
  std::map<std::string, std::vector<std::string>> lines;
  std::string line;
  for (int n = 0; !lines.count("DATA"); ++n) {
    if (n > 64 || pos > 65536 || !nextLine(bytes, pos, line)) fail(name, "no PCD header (no DATA line)");
    std::vector<std::string> w = words(line);
    if (w.empty() || w[0][0] == '#') continue;
    const std::string key = w[0];
    w.erase(w.begin());
    const bool list = key == "FIELDS" || key == "SIZE" || key == "TYPE" || key == "COUNT";
    const bool single = key == "WIDTH" || key == "HEIGHT" || key == "POINTS" || key == "DATA";
    if (list || (single && w.size() == 1))
      lines[key] = w;
    else if (key != "VERSION" && key != "VIEWPOINT")
      fail(name, "not a PCD header line: '" + line.substr(0, 40) + "'");
  }
  return lines;
}

PcdHeader parsePcdHeader(const std::string& bytes, const std::string& name) {
  PcdHeader h;
  size_t pos = 0;
  auto lines = pcdHeaderLines(bytes, name, pos);
  h.body = pos;
  h.data = lines["DATA"][0];
  const std::vector<std::string>& fields = lines["FIELDS"];
  const size_t nf = fields.size();
  if (nf == 0 || nf > 1024) fail(name, "PCD header: FIELDS missing or too many");
  std::vector<std::string>& counts = lines["COUNT"];
  if (counts.empty()) counts.assign(nf, "1");
  const std::vector<std::string>&sizes = lines["SIZE"], &types = lines["TYPE"];
  if (sizes.size() != nf || types.size() != nf || counts.size() != nf)
    fail(name, "PCD header: FIELDS, SIZE, TYPE and COUNT disagree in length");
  h.layout.resize(nf);
  for (size_t k = 0; k < nf; ++k) {
    PcdField& f = h.layout[k];
    f.name = fields[k];
    const u64 size = toCount(sizes[k], name, "PCD SIZE");
    if (types[k].size() != 1) fail(name, "PCD TYPE '" + types[k].substr(0, 8) + "' is not F, U or I");
    f.type = pcdScalar(types[k][0], size, name, f.name);
    f.count = toCount(counts[k], name, "PCD COUNT");
    if (f.count == 0 || f.count > 65536) fail(name, "PCD COUNT of field '" + f.name + "' must be 1 to 65536");
    f.offset = h.data == "ascii" ? h.values_per_point : h.point_size;
    h.point_size += size * f.count;  // bounded: 1024 fields x 8 bytes x 65536
    h.values_per_point += f.count;
  }
  auto find = [&](const char* field) -> const PcdField* {
    for (const PcdField& f : h.layout)
      if (f.name == field) return &f;
    return nullptr;
  };
  h.x = find("x"), h.y = find("y"), h.z = find("z"), h.intensity = find("intensity");
  for (const char* t : kTimeFields)
    if (!h.time) h.time = find(t);
  if (h.time && h.time->count != 1) fail(name, "PCD field '" + h.time->name + "' (per-point time) must have COUNT 1");
  if (!h.x || !h.y || !h.z) fail(name, "PCD has no x, y and z fields");
  for (const PcdField* f : {h.x, h.y, h.z})
    if (f->count != 1 || (f->type != Scalar::F32 && f->type != Scalar::F64))
      fail(name, "PCD field '" + f->name + "' must be one float (F 4 or F 8)");
  if (lines["WIDTH"].empty()) fail(name, "PCD header: WIDTH missing");
  const u64 width = toCount(lines["WIDTH"][0], name, "PCD WIDTH");
  const u64 height = lines["HEIGHT"].empty() ? 1 : toCount(lines["HEIGHT"][0], name, "PCD HEIGHT");
  h.points = mulChecked(width, height, name, "PCD WIDTH * HEIGHT");
  const u64 points = lines["POINTS"].empty() ? h.points : toCount(lines["POINTS"][0], name, "PCD POINTS");
  // WIDTH 0 HEIGHT 0 with a POINTS count is an unorganised cloud of POINTS points (as PCL and
  // Open3D read it); otherwise the two must agree.
  if (h.points == 0) h.points = points;
  if (points != h.points) fail(name, "PCD header: WIDTH * HEIGHT != POINTS");
  return h;
}

// Point k of the body from `value(field, k)`.
template <class Value>
void pcdPoints(const PcdHeader& h, std::vector<PointXYZI>& out, std::vector<double>* time, Value&& value) {
  out.resize(h.points);
  for (u64 k = 0; k < h.points; ++k) {
    out[k] = {toFloat(value(h.x, k)), toFloat(value(h.y, k)), toFloat(value(h.z, k)),
              h.intensity ? toFloat(value(h.intensity, k)) : 0.0f};
    if (time) time->push_back(value(h.time, k));
  }
}

void readPcdBinary(const std::string& bytes, const std::string& name, const PcdHeader& h, std::vector<PointXYZI>& out,
                   std::vector<double>* time) {
  const u64 available = bytes.size() - h.body;
  const u64 need = mulChecked(h.points, h.point_size, name, "PCD POINTS * point size");
  if (need > available)
    fail(name, "truncated: " + std::to_string(h.points) + " points need " + std::to_string(need) +
                   " bytes of data, the file has " + std::to_string(available));
  pcdPoints(h, out, time, [&](const PcdField* f, u64 k) {
    return readScalar(bytes.data() + h.body + k * h.point_size + f->offset, f->type, false);
  });
}

void readPcdCompressed(const std::string& bytes, const std::string& name, const PcdHeader& h,
                       std::vector<PointXYZI>& out, std::vector<double>* time) {
  const u64 available = bytes.size() - h.body;
  if (available < 8) fail(name, "truncated binary_compressed data");
  std::uint32_t packed[2];
  std::memcpy(packed, bytes.data() + h.body, 8);
  const u64 need = mulChecked(h.points, h.point_size, name, "PCD POINTS * point size");
  if (packed[1] != need) fail(name, "binary_compressed: the uncompressed size disagrees with the header");
  if (packed[0] > available - 8) fail(name, "truncated binary_compressed data");
  // LZF expands at most ~100x (a 3-byte reference yields at most 264 bytes): a larger claim is a lie.
  if (need > 128 * u64{packed[0]} + 64) fail(name, "binary_compressed: impossible compression ratio");
  std::string raw(need, '\0');
  if (!lzfDecompress(reinterpret_cast<const unsigned char*>(bytes.data() + h.body + 8), packed[0],
                     reinterpret_cast<unsigned char*>(&raw[0]), need))
    fail(name, "binary_compressed: corrupt LZF data");
  // Field-major: every point's value of field 0, then of field 1, ...
  pcdPoints(h, out, time, [&](const PcdField* f, u64 k) {
    const u64 start = mulChecked(f->offset, h.points, name, "PCD offset");
    return readScalar(raw.data() + start + k * scalarSize(f->type), f->type, false);
  });
}

void readPcdAscii(const std::string& bytes, const std::string& name, const PcdHeader& h, std::vector<PointXYZI>& out,
                  std::vector<double>* time) {
  const u64 available = bytes.size() - h.body;
  // Every value takes at least two bytes (a digit and a separator).
  if (h.points > available / 2 + 1)
    fail(name,
         "truncated: " + std::to_string(h.points) + " points cannot fit in " + std::to_string(available) + " bytes");
  out.reserve(h.points);
  std::vector<std::string> w;
  std::string line;
  size_t pos = h.body;
  while (out.size() < h.points && nextLine(bytes, pos, line)) {
    w = words(line);
    if (w.empty()) continue;
    if (w.size() != h.values_per_point)
      fail(name, "point " + std::to_string(out.size()) + " has " + std::to_string(w.size()) +
                     " values, the header says " + std::to_string(h.values_per_point));
    auto at = [&](const PcdField* f) { return asciiNumber(w[f->offset], name, f->type); };
    out.push_back(
        {toFloat(at(h.x)), toFloat(at(h.y)), toFloat(at(h.z)), h.intensity ? toFloat(at(h.intensity)) : 0.0f});
    if (time) time->push_back(at(h.time));
  }
  if (out.size() != h.points)
    fail(name, "truncated: " + std::to_string(out.size()) + " of " + std::to_string(h.points) + " points");
}

}  // namespace

std::vector<PointXYZI> parsePcd(const std::string& bytes, const std::string& name, std::vector<double>* time) {
  const PcdHeader h = parsePcdHeader(bytes, name);
  if (time) time->clear();
  std::vector<double>* want_time = time && h.time ? time : nullptr;
  std::vector<PointXYZI> out;
  if (h.data == "binary")
    readPcdBinary(bytes, name, h, out, want_time);
  else if (h.data == "binary_compressed")
    readPcdCompressed(bytes, name, h, out, want_time);
  else if (h.data == "ascii")
    readPcdAscii(bytes, name, h, out, want_time);
  else
    fail(name, "PCD DATA '" + h.data.substr(0, 32) + "' is not ascii, binary or binary_compressed");
  return out;
}

namespace {

struct PlyProperty {
  std::string name;
  Scalar type = Scalar::F32;
  bool list = false;
  Scalar count_type = Scalar::U8;
};

struct PlyElement {
  std::string name;
  u64 count = 0;
  std::vector<PlyProperty> properties;
};

Scalar plyScalar(const std::string& t, const std::string& name) {
  if (t == "char" || t == "int8") return Scalar::I8;
  if (t == "uchar" || t == "uint8") return Scalar::U8;
  if (t == "short" || t == "int16") return Scalar::I16;
  if (t == "ushort" || t == "uint16") return Scalar::U16;
  if (t == "int" || t == "int32") return Scalar::I32;
  if (t == "uint" || t == "uint32") return Scalar::U32;
  if (t == "float" || t == "float32") return Scalar::F32;
  if (t == "double" || t == "float64") return Scalar::F64;
  fail(name, "PLY property type '" + t.substr(0, 16) + "' is unknown");
}

}  // namespace

namespace {

// A PLY header, checked: its elements, the vertex element's properties barymap reads and where
// the data starts.
struct PlyHeader {
  std::vector<PlyElement> elements;
  size_t vertex = 0;  // index of the vertex element
  bool ascii = false, big = false;
  int ix = -1, iy = -1, iz = -1, ii = -1, it = -1;  // vertex property indices (-1: none)
  size_t body = 0;
};

PlyHeader parsePlyHeader(const std::string& bytes, const std::string& name) {
  PlyHeader h;
  size_t pos = 0;
  std::string line;
  // Header lines may end in blanks (or CRLF, nextLine): other writers' PLY files do.
  if (!nextLine(bytes, pos, line) || words(line) != std::vector<std::string>{"ply"})
    fail(name, "not a PLY file (no 'ply' line)");
  std::string format;
  std::vector<PlyElement>& elements = h.elements;
  for (int n = 0;; ++n) {
    if (n > 10000 || pos > (1 << 20) || !nextLine(bytes, pos, line)) fail(name, "PLY header without end_header");
    const std::vector<std::string> w = words(line);
    if (w.empty()) continue;
    if (w[0] == "format" && w.size() == 3)
      format = w[1];
    else if (w[0] == "comment" || w[0] == "obj_info")
      continue;
    else if (w[0] == "element" && w.size() == 3)
      elements.push_back({w[1], toCount(w[2], name, "PLY element count"), {}});
    else if (w[0] == "property" && !elements.empty() && w.size() == 3)
      elements.back().properties.push_back({w[2], plyScalar(w[1], name), false, Scalar::U8});
    else if (w[0] == "property" && !elements.empty() && w.size() == 5 && w[1] == "list")
      elements.back().properties.push_back({w[4], plyScalar(w[3], name), true, plyScalar(w[2], name)});
    else if (w[0] == "end_header")
      break;
    else
      fail(name, "not a PLY header line: '" + line.substr(0, 40) + "'");
  }
  h.body = pos;
  h.ascii = format == "ascii", h.big = format == "binary_big_endian";
  if (!h.ascii && !h.big && format != "binary_little_endian")
    fail(name, "PLY format '" + format.substr(0, 32) + "' is unknown");
  const auto vertex =
      std::find_if(elements.begin(), elements.end(), [](const PlyElement& e) { return e.name == "vertex"; });
  if (vertex == elements.end()) fail(name, "PLY has no vertex element");
  h.vertex = static_cast<size_t>(vertex - elements.begin());
  int it_rank = 99;
  for (size_t k = 0; k < vertex->properties.size(); ++k) {
    const PlyProperty& p = vertex->properties[k];
    int rank = 0;  // the first of kTimeFields present is the time
    while (rank < static_cast<int>(std::size(kTimeFields)) && p.name != kTimeFields[rank]) ++rank;
    int* slot = p.name == "x"           ? &h.ix
                : p.name == "y"         ? &h.iy
                : p.name == "z"         ? &h.iz
                : p.name == "intensity" ? &h.ii
                                        : nullptr;
    if (!slot && rank < it_rank && rank < static_cast<int>(std::size(kTimeFields))) slot = &h.it, it_rank = rank;
    if (!slot) continue;
    if (p.list) fail(name, "PLY vertex property '" + p.name + "' is a list");
    *slot = static_cast<int>(k);
  }
  if (h.ix < 0 || h.iy < 0 || h.iz < 0) fail(name, "PLY vertex element has no x, y and z");
  return h;
}

// A vertex record's values as a point (and its time).
void addVertex(const PlyHeader& h, const std::vector<double>& values, std::vector<PointXYZI>& out,
               std::vector<double>* time) {
  out.push_back(
      {toFloat(values[h.ix]), toFloat(values[h.iy]), toFloat(values[h.iz]), h.ii >= 0 ? toFloat(values[h.ii]) : 0.0f});
  if (time) time->push_back(values[h.it]);
}

// Each record of each element takes a line; a vertex at least 2 bytes a property.
void readPlyAscii(const std::string& bytes, const std::string& name, const PlyHeader& h, std::vector<PointXYZI>& out,
                  std::vector<double>* time) {
  size_t pos = h.body;
  std::string line;
  std::vector<std::string> w;
  std::vector<double> values;  // one record's scalar properties
  for (size_t el = 0; el <= h.vertex; ++el) {
    const PlyElement& e = h.elements[el];
    const bool is_vertex = el == h.vertex;
    if (is_vertex) {
      if (e.count > (bytes.size() - pos) / 2 + 1) fail(name, "truncated: the vertex count cannot fit in the file");
      out.reserve(e.count);
    }
    for (u64 r = 0; r < e.count; ++r) {
      if (!nextLine(bytes, pos, line))
        fail(name, "truncated: element '" + e.name + "' ends at record " + std::to_string(r));
      w = words(line);
      size_t t = 0;
      values.assign(e.properties.size(), 0.0);
      for (size_t k = 0; k < e.properties.size(); ++k) {
        if (t >= w.size()) fail(name, "record " + std::to_string(r) + " of '" + e.name + "' has too few values");
        if (e.properties[k].list) {
          const u64 n = toCount(w[t++], name, "PLY list length");
          if (n > w.size() - t)
            fail(name, "record " + std::to_string(r) + " of '" + e.name + "': list longer than its line");
          t += n;
        } else {
          values[k] = asciiNumber(w[t++], name, e.properties[k].type);
        }
      }
      if (is_vertex) addVertex(h, values, out, time);
    }
  }
}

// A binary record is read property by property; a list's length comes from the data and must
// fit in what is left.
void readPlyBinary(const std::string& bytes, const std::string& name, const PlyHeader& h, std::vector<PointXYZI>& out,
                   std::vector<double>* time) {
  const char* const data = bytes.data();
  const u64 size = bytes.size();
  size_t pos = h.body;
  std::vector<double> values;
  for (size_t el = 0; el <= h.vertex; ++el) {
    const PlyElement& e = h.elements[el];
    const bool is_vertex = el == h.vertex;
    bool fixed = true;
    u64 record = 0, least = 0;  // a record's bytes; at least (a list: its length's bytes)
    for (const PlyProperty& p : e.properties) {
      fixed = fixed && !p.list;
      record += scalarSize(p.type);
      least += scalarSize(p.list ? p.count_type : p.type);
    }
    // Records of no property hold no bytes: nothing to read, however many the header claims.
    if (least == 0) continue;
    // Every record takes bytes, so the file bounds the count (and the loop below).
    if (e.count > (size - pos) / least)
      fail(name, "truncated: element '" + e.name + "' claims " + std::to_string(e.count) +
                     " records, the rest of the file holds at most " + std::to_string((size - pos) / least));
    if (fixed) {
      const u64 need = mulChecked(e.count, record, name, "PLY element size");
      if (need > size - pos)
        fail(name, "truncated: element '" + e.name + "' needs " + std::to_string(need) + " bytes, the file has " +
                       std::to_string(size - pos));
    }
    if (is_vertex) out.reserve(std::min<u64>(e.count, (size - pos) / std::max<u64>(record, 1)));
    for (u64 r = 0; r < e.count; ++r) {
      values.assign(e.properties.size(), 0.0);
      for (size_t k = 0; k < e.properties.size(); ++k) {
        const PlyProperty& p = e.properties[k];
        if (p.list) {
          if (static_cast<u64>(scalarSize(p.count_type)) > size - pos) fail(name, "truncated list in '" + e.name + "'");
          const double n = readScalar(data + pos, p.count_type, h.big);
          pos += scalarSize(p.count_type);
          if (!(n >= 0) || n > static_cast<double>((size - pos) / scalarSize(p.type)))
            fail(name, "record " + std::to_string(r) + " of '" + e.name + "': list length " + std::to_string(n) +
                           " does not fit in the file");
          pos += static_cast<u64>(n) * scalarSize(p.type);
        } else {
          if (static_cast<u64>(scalarSize(p.type)) > size - pos) fail(name, "truncated: element '" + e.name + "'");
          values[k] = readScalar(data + pos, p.type, h.big);
          pos += scalarSize(p.type);
        }
      }
      if (is_vertex) addVertex(h, values, out, time);
    }
  }
}

}  // namespace

std::vector<PointXYZI> parsePly(const std::string& bytes, const std::string& name, std::vector<double>* time) {
  const PlyHeader h = parsePlyHeader(bytes, name);
  if (time) time->clear();
  std::vector<double>* want_time = time && h.it >= 0 ? time : nullptr;
  std::vector<PointXYZI> out;
  if (h.ascii)
    readPlyAscii(bytes, name, h, out, want_time);
  else
    readPlyBinary(bytes, name, h, out, want_time);
  return out;
}

int likelyBinFields(const std::string& bytes) {
  const size_t n5 = bytes.size() / 20;
  if (!bytes.empty() && bytes.size() % 20 == 0) {
    bool rings = true;
    for (size_t k = 0; k < n5 && rings; ++k) {
      float ring;
      std::memcpy(&ring, bytes.data() + 20 * k + 16, 4);
      rings = ring >= 0.0f && ring <= 1023.0f && ring == std::floor(ring);
    }
    if (rings) return 5;
  }
  return !bytes.empty() && bytes.size() % 16 == 0 ? 4 : 0;
}

std::vector<PointXYZI> parseKittiBin(const std::string& bytes, const std::string& name, std::vector<double>* time,
                                     int fields) {
  if (time) time->clear();  // KITTI .bin has no per-point time
  if (fields != 4 && fields != 5) fail(name, "a .bin scan has 4 or 5 floats per point, not " + std::to_string(fields));
  const size_t record = 4 * static_cast<size_t>(fields);
  if (bytes.size() % record != 0) {
    const int other = fields == 4 ? 5 : 4;
    fail(name, "size " + std::to_string(bytes.size()) + " is not a multiple of " + std::to_string(record) + " (" +
                   (fields == 4 ? "x y z intensity" : "x y z intensity ring") + " float32)" +
                   (bytes.size() % (4 * other) == 0
                        ? "; it fits " + std::to_string(other) + " floats per point: set input.bin_fields to " +
                              std::to_string(other)
                        : ""));
  }
  std::vector<PointXYZI> out(bytes.size() / record);
  for (size_t k = 0; k < out.size(); ++k) {
    float v[4];
    std::memcpy(v, bytes.data() + record * k, 16);
    out[k] = {v[0], v[1], v[2], v[3]};
  }
  return out;
}

std::string readScanBytes(const std::string& path) { return readAll(path); }
std::vector<PointXYZI> readPcd(const std::string& path, std::vector<double>* time) {
  return parsePcd(readAll(path), path, time);
}
std::vector<PointXYZI> readPly(const std::string& path, std::vector<double>* time) {
  return parsePly(readAll(path), path, time);
}
std::vector<PointXYZI> readKittiBin(const std::string& path, std::vector<double>* time, int fields) {
  return parseKittiBin(readAll(path), path, time, fields);
}

std::string lowerExtension(const std::string& path) {
  std::string ext = std::filesystem::path(path).extension().string();
  for (char& c : ext) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  return ext;
}

std::vector<PointXYZI> readScanFile(const std::string& path, std::vector<double>* time, int bin_fields) {
  const std::string ext = lowerExtension(path);
  if (ext == ".pcd") return readPcd(path, time);
  if (ext == ".ply") return readPly(path, time);
  if (ext == ".bin") return readKittiBin(path, time, bin_fields);
  fail(path, "unknown scan extension '" + ext + "' (expected .pcd, .ply or .bin)");
}

}  // namespace barymap::io
