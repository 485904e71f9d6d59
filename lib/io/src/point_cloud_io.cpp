// I/O: binary PCD and PNG writers.
#include <barymap/io/atomic_file.hpp>
#include <barymap/io/point_cloud_io.hpp>

#include <zlib.h>

#include <cstring>
#include <stdexcept>

namespace barymap::io {

void writePcdBinary(const std::string& path, const std::vector<PointXYZI>& points, const std::vector<double>* time) {
  const bool timed = time && time->size() == points.size();
  writeFileAtomically(
      path,
      [&](std::ostream& os) {
        os << "# .PCD v0.7 - Point Cloud Data file format\nVERSION 0.7\n"
           << (timed ? "FIELDS x y z intensity t\nSIZE 4 4 4 4 8\nTYPE F F F F F\nCOUNT 1 1 1 1 1\n"
                     : "FIELDS x y z intensity\nSIZE 4 4 4 4\nTYPE F F F F\nCOUNT 1 1 1 1\n")
           << "WIDTH " << points.size() << "\nHEIGHT 1\nVIEWPOINT 0 0 0 1 0 0 0\nPOINTS " << points.size()
           << "\nDATA binary\n";
        static_assert(sizeof(PointXYZI) == 16, "PointXYZI must be packed");
        if (!timed) {
          os.write(reinterpret_cast<const char*>(points.data()),
                   static_cast<std::streamsize>(points.size() * sizeof(PointXYZI)));
          return;
        }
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
