// I/O: small writers that need no PCL: binary PCD (x y z intensity) and PNG images.
#pragma once

#include <Eigen/Core>

#include <cstdint>
#include <functional>
#include <string>
#include <vector>

namespace barymap::io {

struct PointXYZI {
  float x = 0, y = 0, z = 0, intensity = 0;
};

// Binary PCD v0.7, FIELDS x y z intensity (float32), written atomically; with `time` (one per
// point) also a field t (float64, seconds).
void writePcdBinary(const std::string& path, const std::vector<PointXYZI>& points,
                    const std::vector<double>* time = nullptr);

// A cloud handed out in blocks, in order, from its first point each time it is called: how a
// cloud larger than memory reaches the writers below.
using PointBlock = std::function<void(const PointXYZI* points, std::size_t n)>;
using PointBlocks = std::function<void(const PointBlock& block)>;

// The same file as writePcdBinary(path, points) from `count` points in blocks; std::runtime_error
// (and no file) when the blocks hold another number of points.
void writePcdBinary(const std::string& path, std::uint64_t count, const PointBlocks& points);
// Binary little-endian PLY, one vertex element of x y z intensity (float32), what Open3D,
// CloudCompare and PCL read; atomically, the count checked as writePcdBinary does.
void writePlyBinary(const std::string& path, std::uint64_t count, const PointBlocks& points);

// An 8-bit RGB image, row-major, written as PNG (zlib deflate), atomically.
struct RgbImage {
  int width = 0, height = 0;
  std::vector<std::uint8_t> rgb;  // width * height * 3
  RgbImage(int w, int h) : width(w), height(h), rgb(static_cast<size_t>(w) * h * 3, 0) {}
  void set(int x, int y, std::uint8_t r, std::uint8_t g, std::uint8_t b) {
    if (x < 0 || y < 0 || x >= width || y >= height) return;
    std::uint8_t* p = &rgb[(static_cast<size_t>(y) * width + x) * 3];
    p[0] = r, p[1] = g, p[2] = b;
  }
};
void writePng(const std::string& path, const RgbImage& image);

}  // namespace barymap::io
