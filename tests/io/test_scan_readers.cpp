// I/O: the checked scan readers. Every format variant against the values written; every hostile
// header of issue 12 (and their kin) ends in a clean error without a large allocation.
#include <barymap/io/point_cloud_io.hpp>
#include <barymap/io/scan_readers.hpp>

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <string>

#include "../support/scratch.hpp"

namespace barymap::io {
namespace {

namespace fs = std::filesystem;

std::vector<PointXYZI> samplePoints() {
  std::vector<PointXYZI> p;
  for (int k = 0; k < 40; ++k) p.push_back({0.25f * k, -1.5f + 0.1f * k, 3.0f - 0.05f * k, static_cast<float>(k % 7)});
  return p;
}

template <class T>
void put(std::string& s, T v, bool big = false) {
  char b[sizeof(T)];
  std::memcpy(b, &v, sizeof(T));
  if (big) std::reverse(b, b + sizeof(T));
  s.append(b, sizeof(T));
}

void expectSame(const std::vector<PointXYZI>& got, const std::vector<PointXYZI>& want, bool intensity = true) {
  ASSERT_EQ(got.size(), want.size());
  for (size_t k = 0; k < want.size(); ++k) {
    EXPECT_EQ(got[k].x, want[k].x) << k;
    EXPECT_EQ(got[k].y, want[k].y) << k;
    EXPECT_EQ(got[k].z, want[k].z) << k;
    if (intensity) EXPECT_EQ(got[k].intensity, want[k].intensity) << k;
  }
}

std::string pcdHeader(const std::string& fields, const std::string& size, const std::string& type,
                      const std::string& count, size_t points, const std::string& data) {
  return "# .PCD v0.7\nVERSION 0.7\nFIELDS " + fields + "\nSIZE " + size + "\nTYPE " + type + "\nCOUNT " + count +
         "\nWIDTH " + std::to_string(points) + "\nHEIGHT 1\nVIEWPOINT 0 0 0 1 0 0 0\nPOINTS " + std::to_string(points) +
         "\nDATA " + data + "\n";
}

// Per-point time, as drivers write it: Ouster's uint32 nanoseconds `t` in a binary PCD, a double
// `timestamp` in a binary PLY and in an ASCII PCD, barymap's own float64 `t`; values as stored.
TEST(ScanReaders, PerPointTimeIsReadWhereTheFileHasIt) {
  const auto pts = samplePoints();
  std::string b = pcdHeader("x y z intensity t", "4 4 4 4 4", "F F F F U", "1 1 1 1 1", pts.size(), "binary");
  for (size_t k = 0; k < pts.size(); ++k)
    put(b, pts[k].x), put(b, pts[k].y), put(b, pts[k].z), put(b, pts[k].intensity), put<std::uint32_t>(b, 2500000u * k);
  std::vector<double> time;
  expectSame(parsePcd(b, "ouster.pcd", &time), pts);
  ASSERT_EQ(time.size(), pts.size());
  EXPECT_EQ(time[3], 7500000.0);
  std::string a =
      pcdHeader("x y z timestamp", "4 4 4 8", "F F F F", "1 1 1 1", 2, "ascii") + "1 2 3 100.05\n4 5 6 100.1\n";
  parsePcd(a, "a.pcd", &time);
  EXPECT_EQ(time, (std::vector<double>{100.05, 100.1}));
  std::string ply =
      "ply\nformat binary_little_endian 1.0\nelement vertex 2\nproperty float x\nproperty float y\n"
      "property float z\nproperty double timestamp\nend_header\n";
  for (int k = 0; k < 2; ++k) put(ply, 1.0f), put(ply, 2.0f), put(ply, 3.0f), put<double>(ply, 0.25 * k);
  parsePly(ply, "p.ply", &time);
  EXPECT_EQ(time, (std::vector<double>{0.0, 0.25}));
  const fs::path dir = barymap::test::scratchDir() / "barymap_scan_readers_time";
  fs::create_directories(dir);
  const std::vector<double> written = {0.0, 0.01, 0.02};
  writePcdBinary((dir / "t.pcd").string(), {pts[0], pts[1], pts[2]}, &written);
  readScanFile((dir / "t.pcd").string(), &time);
  EXPECT_EQ(time, written);
  readPcd((dir / "t.pcd").string());  // without a time vector the field is just skipped
  parseKittiBin(std::string(16, '\0'), "k.bin", &time);
  EXPECT_TRUE(time.empty());
  fs::remove_all(dir);
}

// The writers that take a cloud in blocks (a map larger than memory): the PCD byte for byte the one
// of the whole vector, the PLY read back as written; blocks holding a point more or less than
// announced throw and leave the file that was there.
TEST(ScanReaders, WritersFromBlocksGiveTheWrittenPoints) {
  const auto pts = samplePoints();
  const fs::path dir = barymap::test::scratchDir() / "barymap_scan_readers_blocks";
  fs::create_directories(dir);
  const PointBlocks threes = [&](const PointBlock& block) {
    for (size_t at = 0; at < pts.size(); at += 3) block(pts.data() + at, std::min<size_t>(3, pts.size() - at));
  };
  writePcdBinary((dir / "whole.pcd").string(), pts);
  writePcdBinary((dir / "blocks.pcd").string(), pts.size(), threes);
  const auto slurp = [](const fs::path& path) {
    std::ifstream in(path, std::ios::binary);
    return std::string(std::istreambuf_iterator<char>(in), {});
  };
  EXPECT_EQ(slurp(dir / "blocks.pcd"), slurp(dir / "whole.pcd"));
  writePlyBinary((dir / "m.ply").string(), pts.size(), threes);
  expectSame(readPly((dir / "m.ply").string()), pts);
  EXPECT_THROW(writePlyBinary((dir / "m.ply").string(), pts.size() + 1, threes), std::runtime_error);
  EXPECT_THROW(writePcdBinary((dir / "blocks.pcd").string(), pts.size() - 1, threes), std::runtime_error);
  expectSame(readPly((dir / "m.ply").string()), pts);
  EXPECT_EQ(slurp(dir / "blocks.pcd"), slurp(dir / "whole.pcd"));
  fs::remove_all(dir);
}

TEST(ScanReaders, PcdBinaryAsciiAndCompressedGiveTheWrittenPoints) {
  const auto pts = samplePoints();
  const fs::path dir = barymap::test::scratchDir() / "barymap_scan_readers";
  fs::create_directories(dir);
  // barymap's own writer, binary.
  writePcdBinary((dir / "a.pcd").string(), pts);
  expectSame(readPcd((dir / "a.pcd").string()), pts);
  // Binary with a double z, an extra rgb field between and the intensity as uint16.
  std::string b = pcdHeader("x y rgb z intensity", "4 4 4 8 2", "F F U F U", "1 1 1 1 1", pts.size(), "binary");
  for (const auto& p : pts)
    put(b, p.x), put(b, p.y), put<std::uint32_t>(b, 0xffffff), put<double>(b, p.z),
        put<std::uint16_t>(b, static_cast<std::uint16_t>(p.intensity));
  expectSame(parsePcd(b, "b.pcd"), pts);
  // ASCII, with a field of count 3 before x.
  std::string a = pcdHeader("normal x y z intensity", "4 4 4 4 4", "F F F F F", "3 1 1 1 1", pts.size(), "ascii");
  char line[256];
  for (const auto& p : pts) {
    std::snprintf(line, sizeof line, "0 0 1 %.9g %.9g %.9g %.9g\n", p.x, p.y, p.z, p.intensity);
    a += line;
  }
  expectSame(parsePcd(a, "a.pcd"), pts);
  // binary_compressed: field-major data as LZF literal runs (at most 32 bytes each) and one
  // back reference that repeats the x column's first 8 bytes.
  std::string raw;
  for (const auto& p : pts) put(raw, p.x);
  for (const auto& p : pts) put(raw, p.y);
  for (const auto& p : pts) put(raw, p.z);
  for (const auto& p : pts) put(raw, p.intensity);
  std::string lzf;
  for (size_t k = 0; k < raw.size(); k += 32) {
    const size_t n = std::min<size_t>(32, raw.size() - k);
    lzf += static_cast<char>(n - 1);
    lzf += raw.substr(k, n);
  }
  std::string c = pcdHeader("x y z intensity", "4 4 4 4", "F F F F", "1 1 1 1", pts.size(), "binary_compressed");
  put<std::uint32_t>(c, static_cast<std::uint32_t>(lzf.size()));
  put<std::uint32_t>(c, static_cast<std::uint32_t>(raw.size()));
  expectSame(parsePcd(c + lzf, "c.pcd"), pts);
  // A back reference: 4 literal bytes, then "copy 8 bytes from 4 back" (ctrl = (8-2)<<5 | 0, 3).
  std::string ref;
  ref += static_cast<char>(3);
  ref.append("\x01\x02\x03\x04", 4);
  ref += static_cast<char>((6 << 5) | 0);
  ref += static_cast<char>(3);
  std::string one = pcdHeader("x y z", "4 4 4", "U U U", "1 1 1", 1, "binary_compressed");
  put<std::uint32_t>(one, static_cast<std::uint32_t>(ref.size()));
  put<std::uint32_t>(one, 12);
  EXPECT_THROW(parsePcd(one + ref, "u.pcd"), std::runtime_error);  // x y z must be floats
}

TEST(ScanReaders, PlyAsciiAndBothEndiansWithListsAndOtherElements) {
  const auto pts = samplePoints();
  for (const std::string format : {"ascii", "binary_little_endian", "binary_big_endian"}) {
    const bool big = format == "binary_big_endian";
    std::string s = "ply\nformat " + format +
                    " 1.0\ncomment test\nelement camera 2\nproperty list uchar int ids\n"
                    "element vertex " +
                    std::to_string(pts.size()) +
                    "\nproperty double x\nproperty float y\nproperty list uchar int idx\nproperty float z\n"
                    "property uchar intensity\nelement face 1\nproperty list uchar int vertex_indices\nend_header\n";
    if (format == "ascii") {
      s += "2 7 8\n0\n";
      char line[256];
      for (const auto& p : pts) {
        std::snprintf(line, sizeof line, "%.17g %.9g 2 5 6 %.9g %d\n", static_cast<double>(p.x), p.y, p.z,
                      static_cast<int>(p.intensity));
        s += line;
      }
      s += "3 0 1 2\n";
    } else {
      put<std::uint8_t>(s, 2), put<std::int32_t>(s, 7, big), put<std::int32_t>(s, 8, big);
      put<std::uint8_t>(s, 0);
      for (const auto& p : pts) {
        put<double>(s, p.x, big), put<float>(s, p.y, big);
        put<std::uint8_t>(s, 1), put<std::int32_t>(s, 4, big);
        put<float>(s, p.z, big), put<std::uint8_t>(s, static_cast<std::uint8_t>(p.intensity));
      }
      put<std::uint8_t>(s, 3);
      for (int k = 0; k < 3; ++k) put<std::int32_t>(s, k, big);
    }
    expectSame(parsePly(s, format), pts);
  }
}

// Counts a file cannot hold end the read at once: an element of 2^64-1 records without properties
// (before the vertices) holds no bytes and is skipped; one whose records take bytes is refused.
// (The first hung `barymap map` forever: each empty record "fit" the rest of the file.)
TEST(ScanReaders, PlyElementCountsAreBoundedByTheFile) {
  const std::string vertex = "element vertex 1\nproperty float x\nproperty float y\nproperty float z\nend_header\n";
  std::string empty = "ply\nformat binary_little_endian 1.0\nelement junk 18446744073709551615\n" + vertex;
  put<float>(empty, 1.0f), put<float>(empty, 2.0f), put<float>(empty, 3.0f);
  const std::vector<PointXYZI> got = parsePly(empty, "empty_records.ply");
  ASSERT_EQ(got.size(), 1u);
  EXPECT_EQ(got[0].z, 3.0f);
  std::string lists =
      "ply\nformat binary_little_endian 1.0\nelement junk 18446744073709551615\nproperty list uchar int ids\n" + vertex;
  lists += std::string(64, '\0');
  try {
    parsePly(lists, "lists.ply");
    ADD_FAILURE() << "read";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("element 'junk' claims 18446744073709551615 records"), std::string::npos)
        << e.what();
  }
}

// Header lines with trailing blanks and CRLF line ends, as other writers leave them, read as the
// plain file does.
TEST(ScanReaders, PlyHeaderLinesWithTrailingBlanksAndCrlf) {
  const std::string plain =
      "ply\nformat ascii 1.0\nelement vertex 2\nproperty float x\nproperty float y\nproperty float z\n"
      "end_header\n1 2 3\n4 5 6\n";
  std::string loose;
  for (char c : plain) loose += c == '\n' ? std::string(" \t\r\n") : std::string(1, c);
  expectSame(parsePly(loose, "loose.ply"), parsePly(plain, "plain.ply"), false);
  EXPECT_EQ(parsePly(loose, "loose.ply").size(), 2u);
}

// WIDTH 0 HEIGHT 0 with a POINTS count, as some projects write it: an unorganised cloud of POINTS
// points, as PCL and Open3D read it.
TEST(ScanReaders, PcdWithoutWidthAndHeightHasItsPointsCount) {
  const std::string s =
      "VERSION 0.7\nFIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nCOUNT 1 1 1\nWIDTH 0\nHEIGHT 0\n"
      "POINTS 3\nDATA ascii\n1 2 3\n4 5 6\n7 8 9\n";
  const std::vector<PointXYZI> got = parsePcd(s, "zero.pcd");
  ASSERT_EQ(got.size(), 3u);
  EXPECT_EQ(got[2].x, 7.0f);
  EXPECT_EQ(got[1].z, 6.0f);
}

TEST(ScanReaders, KittiBinAndExtensions) {
  const auto pts = samplePoints();
  std::string s;
  for (const auto& p : pts) put(s, p.x), put(s, p.y), put(s, p.z), put(s, p.intensity);
  expectSame(parseKittiBin(s, "k.bin"), pts);
  EXPECT_THROW(parseKittiBin(s + "x", "k.bin"), std::runtime_error);
  const fs::path dir = barymap::test::scratchDir() / "barymap_scan_readers_kitti";
  fs::create_directories(dir);
  std::ofstream(dir / "K.BIN", std::ios::binary) << s;
  expectSame(readScanFile((dir / "K.BIN").string()), pts);
  EXPECT_THROW(readScanFile((dir / "k.xyz").string()), std::runtime_error);
  EXPECT_THROW(readScanFile((dir / "missing.pcd").string()), std::runtime_error);
}

// nuScenes-style .bin (x y z intensity ring): read with 5 fields; its layout is recognised from
// the bytes, also when the point count makes the size divide by 16 (40 points: 800 bytes); a size
// that fits only the other layout is an error naming the key to set.
TEST(ScanReaders, FiveFieldBinAndItsLayoutGuess) {
  const auto pts = samplePoints();
  std::string five, four;
  for (size_t k = 0; k < pts.size(); ++k) {
    const auto& p = pts[k];
    put(five, p.x), put(five, p.y), put(five, p.z), put(five, p.intensity), put(five, static_cast<float>(k % 32));
    put(four, p.x), put(four, p.y), put(four, p.z), put(four, p.intensity);
  }
  ASSERT_EQ(five.size() % 16, 0u);
  expectSame(parseKittiBin(five, "n.bin", nullptr, 5), pts);
  EXPECT_EQ(likelyBinFields(five), 5);
  EXPECT_EQ(likelyBinFields(four), 4);  // 640 bytes also divide by 20, but its fifth values are not rings
  EXPECT_EQ(likelyBinFields("abc"), 0);
  const std::string odd = five.substr(0, 20 * 39);  // 780 bytes: 5 floats only
  try {
    parseKittiBin(odd, "n.bin");
    ADD_FAILURE() << "read 780 bytes as 4 floats per point";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("set input.bin_fields to 5"), std::string::npos) << e.what();
  }
  EXPECT_THROW(parseKittiBin(four, "k.bin", nullptr, 6), std::runtime_error);
}

// The error, or a failure of the test naming the input when it parses or throws something else.
std::string errorOf(const std::string& bytes, bool ply) {
  try {
    ply ? parsePly(bytes, "in") : parsePcd(bytes, "in");
  } catch (const std::runtime_error& e) {
    return e.what();
  }
  return "";
}

TEST(ScanReaders, HostileHeadersAreCleanErrors) {
  const std::string ok3 = "FIELDS x y z\nSIZE 4 4 4\nTYPE F F F\n";
  auto sizes = [](std::uint32_t compressed, std::uint32_t uncompressed) {
    std::string s;
    put(s, compressed), put(s, uncompressed);
    return s;
  };
  struct Case {
    bool ply;
    std::string bytes;
    const char* says;
  };
  const Case cases[] = {
      // Issue 12, cases 1-4.
      {true,
       "ply\nformat binary_little_endian 1.0\nelement vertex 4294967297\nproperty float x\nproperty float y\n"
       "property float z\nend_header\n" +
           std::string(24, '\0'),
       "truncated"},
      {true,
       "ply\nformat ascii 1.0\nelement vertex 1\nproperty list uchar int x\nproperty float y\nproperty float z\n"
       "end_header\n2 5 6 1 2\n",
       "is a list"},
      {false,
       "VERSION 0.7\nFIELDS x y z intensity\nSIZE 4 4 4 4\nTYPE F F F F\nCOUNT 1 1 1 4611686018427387904\n"
       "WIDTH 1\nHEIGHT 1\nPOINTS 1\nDATA binary\n" +
           std::string(16, '\0'),
       "COUNT"},
      {false,
       "VERSION 0.7\nFIELDS x y z intensity\nSIZE 4 4 4611686018427387904 4\nTYPE F F F F\nCOUNT 1 1 1 1\n"
       "WIDTH 1\nHEIGHT 1\nPOINTS 1\nDATA ascii\n1 2 3 4\n",
       "SIZE"},
      {false, "VERSION 0.7\n" + ok3 + "COUNT 1 1 1\nWIDTH 134217728\nHEIGHT 1\nPOINTS 134217728\nDATA ascii\n1 2 3\n",
       "truncated"},
      {true,
       "ply\nformat binary_little_endian 1.0\nelement vertex 0\nproperty float x\nproperty float y\n"
       "property float z\nend_header\n" +
           std::string(12, 'x'),
       ""},  // parses: no points
      // Their kin: overflowing products, wrong counts, bad types, lies about compression.
      {false, "VERSION 0.7\n" + ok3 + "WIDTH 4294967296\nHEIGHT 4294967296\nDATA binary\n", "overflows"},
      {false, "VERSION 0.7\n" + ok3 + "WIDTH 18446744073709551616\nHEIGHT 1\nDATA binary\n", "out of range"},
      {false, "VERSION 0.7\n" + ok3 + "WIDTH -1\nHEIGHT 1\nDATA binary\n", "non-negative integer"},
      {false, "VERSION 0.7\n" + ok3 + "WIDTH 2\nHEIGHT 1\nPOINTS 3\nDATA binary\n", "POINTS"},
      {false, "VERSION 0.7\nFIELDS x y z\nSIZE 4 4\nTYPE F F F\nWIDTH 1\nDATA binary\n", "disagree"},
      {false, "VERSION 0.7\nFIELDS x y z\nSIZE 4 4 3\nTYPE F F F\nWIDTH 1\nDATA binary\n", "supported"},
      {false, "VERSION 0.7\nFIELDS a b c\nSIZE 4 4 4\nTYPE F F F\nWIDTH 1\nDATA binary\n", "no x, y and z"},
      {false, "VERSION 0.7\n" + ok3 + "WIDTH 1\nDATA binary\n1234", "truncated"},
      {false,
       "VERSION 0.7\n" + ok3 + "WIDTH 1000000\nDATA binary_compressed\n" + sizes(16, 12000000) + std::string(16, '\0'),
       "impossible compression"},
      {false, "VERSION 0.7\n" + ok3 + "WIDTH 1\nDATA binary_compressed\n" + sizes(4, 12) + std::string("\x1f\0\0\0", 4),
       "corrupt LZF"},
      {false, "VERSION 0.7\n" + ok3 + "WIDTH 1\nDATA ascii\n1 2\n", "values"},
      {false, "VERSION 0.7\n" + ok3 + "WIDTH 1\nDATA lzma\n", "not ascii, binary"},
      {false, "hello\n", "not a PCD header"},
      {false, "", "no PCD header"},
      {true,
       "ply\nformat binary_little_endian 1.0\nelement vertex 1\nproperty float x\nproperty float y\n"
       "property float z\nproperty list uint int idx\nend_header\n" +
           std::string(12, '\0') + "\xff\xff\xff\x7f",
       "does not fit"},
      {true,
       "ply\nformat binary_little_endian 1.0\nelement vertex 2\nproperty float x\nproperty float y\n"
       "property float z\nproperty list uint int idx\nend_header\n" +
           std::string(12, '\0') + "\xff\xff\xff\x7f",
       "claims 2 records"},
      {true,
       "ply\nformat ascii 1.0\nelement vertex 1\nproperty float x\nproperty float y\nproperty float z\n"
       "end_header\n1 2\n",
       "too few values"},
      {true,
       "ply\nformat ascii 1.0\nelement vertex 99999999999\nproperty float x\nproperty float y\nproperty float z\n"
       "end_header\n1 2 3\n",
       "cannot fit"},
      {true, "ply\nformat ascii 1.0\nelement vertex 1\nproperty half x\nend_header\n", "unknown"},
      {true, "ply\nformat binary_little_endian 1.0\nelement face 1\nend_header\n", "no vertex element"},
      {true, "ply\nformat binary_little_endian 1.0\nelement vertex 1\nproperty float x\n", "end_header"},
      {true, "PLY\n", "not a PLY file"},
  };
  for (const Case& c : cases) {
    const std::string error = errorOf(c.bytes, c.ply);
    if (std::string(c.says).empty()) {
      EXPECT_EQ(error, "") << c.bytes.substr(0, 80);
    } else {
      EXPECT_NE(error.find(c.says), std::string::npos) << "input: " << c.bytes.substr(0, 120) << "\nerror: " << error;
    }
  }
}

}  // namespace
}  // namespace barymap::io
