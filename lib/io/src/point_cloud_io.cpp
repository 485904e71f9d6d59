// I/O: binary PCD and PNG writers.
#include <barymap/io/atomic_file.hpp>
#include <barymap/io/point_cloud_io.hpp>

#include <zlib.h>

#include <cstring>
#include <stdexcept>

namespace barymap::io {

void writePcdBinary(const std::string& path, const std::vector<PointXYZI>& points, const std::vector<double>* time) {
  static_assert(sizeof(PointXYZI) == 16, "PointXYZI must be packed");
  if (!time || time->size() != points.size()) {
    writePcdBinary(path, points.size(), [&](const PointBlock& block) { block(points.data(), points.size()); });
    return;
  }
  writeFileAtomically(
      path,
      [&](std::ostream& os) {
        os << "# .PCD v0.7 - Point Cloud Data file format\nVERSION 0.7\n"
           << "FIELDS x y z intensity t\nSIZE 4 4 4 4 8\nTYPE F F F F F\nCOUNT 1 1 1 1 1\n"
           << "WIDTH " << points.size() << "\nHEIGHT 1\nVIEWPOINT 0 0 0 1 0 0 0\nPOINTS " << points.size()
           << "\nDATA binary\n";
        std::string row(24, '\0');
        for (size_t k = 0; k < points.size(); ++k) {
          std::memcpy(&row[0], &points[k], 16);
          std::memcpy(&row[16], &(*time)[k], 8);
          os.write(row.data(), 24);
        }
      },
      true);
}

namespace {

// Writes the blocks after `header`, checking that they hold `count` points.
void writePoints(const std::string& path, const std::string& header, std::uint64_t count, const PointBlocks& points) {
  writeFileAtomically(
      path,
      [&](std::ostream& os) {
        os << header;
        std::uint64_t written = 0;
        points([&](const PointXYZI* p, std::size_t n) {
          written += n;
          if (written > count) return;
          os.write(reinterpret_cast<const char*>(p), static_cast<std::streamsize>(n * sizeof(PointXYZI)));
        });
        if (written != count)
          throw std::runtime_error("'" + path + "': " + std::to_string(written) + " points handed out, " +
                                   std::to_string(count) + " announced");
      },
      true);
}

}  // namespace

void writePcdBinary(const std::string& path, std::uint64_t count, const PointBlocks& points) {
  const std::string n = std::to_string(count);
  writePoints(path,
              "# .PCD v0.7 - Point Cloud Data file format\nVERSION 0.7\nFIELDS x y z intensity\nSIZE 4 4 4 4\n"
              "TYPE F F F F\nCOUNT 1 1 1 1\nWIDTH " +
                  n + "\nHEIGHT 1\nVIEWPOINT 0 0 0 1 0 0 0\nPOINTS " + n + "\nDATA binary\n",
              count, points);
}

void writePlyBinary(const std::string& path, std::uint64_t count, const PointBlocks& points) {
  writePoints(path,
              "ply\nformat binary_little_endian 1.0\ncomment barymap map\nelement vertex " + std::to_string(count) +
                  "\nproperty float x\nproperty float y\nproperty float z\nproperty float intensity\nend_header\n",
              count, points);
}

namespace {
void putU32(std::string& s, std::uint32_t v) {
  for (int k = 3; k >= 0; --k) s.push_back(static_cast<char>((v >> (8 * k)) & 0xFF));
}
void chunk(std::ostream& os, const char* type, const std::string& data) {
  std::string out;
  putU32(out, static_cast<std::uint32_t>(data.size()));
  std::string body(type, 4);
  body += data;
  out += body;
  putU32(out, static_cast<std::uint32_t>(
                  crc32(0L, reinterpret_cast<const Bytef*>(body.data()), static_cast<uInt>(body.size()))));
  os.write(out.data(), static_cast<std::streamsize>(out.size()));
}
}  // namespace

void writePng(const std::string& path, const RgbImage& image) {
  std::string raw;
  raw.reserve(static_cast<size_t>(image.height) * (image.width * 3 + 1));
  for (int y = 0; y < image.height; ++y) {
    raw.push_back('\0');  // filter: none
    raw.append(reinterpret_cast<const char*>(&image.rgb[static_cast<size_t>(y) * image.width * 3]),
               static_cast<size_t>(image.width) * 3);
  }
  uLongf size = compressBound(static_cast<uLong>(raw.size()));
  std::string z(size, '\0');
  if (compress2(reinterpret_cast<Bytef*>(&z[0]), &size, reinterpret_cast<const Bytef*>(raw.data()),
                static_cast<uLong>(raw.size()), 6) != Z_OK)
    throw std::runtime_error("PNG compression failed for '" + path + "'");
  z.resize(size);
  std::string header;
  putU32(header, static_cast<std::uint32_t>(image.width));
  putU32(header, static_cast<std::uint32_t>(image.height));
  header += std::string("\x08\x02\x00\x00\x00", 5);  // 8-bit RGB, no interlace
  writeFileAtomically(
      path,
      [&](std::ostream& os) {
        os.write("\x89PNG\r\n\x1a\n", 8);
        chunk(os, "IHDR", header);
        chunk(os, "IDAT", z);
        chunk(os, "IEND", "");
      },
      true);
}

}  // namespace barymap::io
