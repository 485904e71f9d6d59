// CDR decoding of PointCloud2, Livox CustomMsg and NavSatFix, field by field in message order.
#include "cdr.hpp"

#include <algorithm>
#include <cstring>
#include <stdexcept>

namespace barymap::rosbag2::detail {

CdrReader::CdrReader(const std::uint8_t* data, std::size_t size) : data_(data), size_(size) {
  if (size < 4) throw std::runtime_error("the message (" + std::to_string(size) + " bytes) has no CDR header");
  const int kind = data[1];
  if (data[0] != 0 || (kind != 0 && kind != 1 && kind != 6 && kind != 7))
    throw std::runtime_error("the message's encapsulation " + std::to_string(data[0]) + "." + std::to_string(kind) +
                             " is not plain CDR or XCDR2");
  swap_ = (kind % 2 == 0);  // even: big-endian; barymap runs on little-endian machines
  max_align_ = kind >= 6 ? 4 : 8;
}

void CdrReader::align(std::size_t n) {
  n = std::min(n, max_align_);
  const std::size_t rel = pos_ - 4;  // alignment counts from the end of the encapsulation header
  pos_ += (n - rel % n) % n;
}

const std::uint8_t* CdrReader::need(std::size_t n) {
  if (pos_ > size_ || n > size_ - pos_)
    throw std::runtime_error("the message ends at byte " + std::to_string(size_) + ", inside a field at byte " +
                             std::to_string(pos_));
  const std::uint8_t* p = data_ + pos_;
  pos_ += n;
  return p;
}

namespace {
template <class T>
T readAs(const std::uint8_t* p, bool swap) {
  std::uint8_t b[sizeof(T)];
  std::memcpy(b, p, sizeof(T));
  if (swap) std::reverse(b, b + sizeof(T));
  T v;
  std::memcpy(&v, b, sizeof(T));
  return v;
}
}  // namespace

std::uint8_t CdrReader::u8() { return *need(1); }
std::uint16_t CdrReader::u16() {
  align(2);
  return readAs<std::uint16_t>(need(2), swap_);
}
std::uint32_t CdrReader::u32() {
  align(4);
  return readAs<std::uint32_t>(need(4), swap_);
}
std::uint64_t CdrReader::u64() {
  align(8);
  return readAs<std::uint64_t>(need(8), swap_);
}
float CdrReader::f32() {
  align(4);
  return readAs<float>(need(4), swap_);
}
double CdrReader::f64() {
  align(8);
  return readAs<double>(need(8), swap_);
}

std::string CdrReader::string() {
  const std::uint32_t n = u32();  // with its terminating NUL
  const std::uint8_t* p = need(n);
  return std::string(reinterpret_cast<const char*>(p), n > 0 && p[n - 1] == 0 ? n - 1 : n);
}

std::size_t CdrReader::bytes(const std::uint8_t** data) {
  const std::uint32_t n = u32();
  *data = need(n);
  return n;
}

double CdrReader::stamp() {
  const std::int32_t sec = i32();
  const std::uint32_t nsec = u32();
  return static_cast<double>(sec) + 1e-9 * static_cast<double>(nsec);
}

double headerStamp(const std::uint8_t* data, std::size_t size) {
  CdrReader r(data, size);
  return r.stamp();
}

void decodePointCloud2(const std::uint8_t* data, std::size_t size, std::vector<io::PointXYZI>& points,
                       std::vector<double>* raw_time) {
  CdrReader r(data, size);
  r.stamp();
  r.string();  // frame_id
  io::CloudLayout layout;
  layout.height = r.u32();
  layout.width = r.u32();
  const std::uint32_t n_fields = r.u32();
  if (n_fields > size) throw std::runtime_error("the cloud declares " + std::to_string(n_fields) + " fields");
  for (std::uint32_t k = 0; k < n_fields; ++k) {
    io::PointField f;
    f.name = r.string();
    f.offset = r.u32();
    f.datatype = r.u8();
    f.count = r.u32();
    layout.fields.push_back(f);
  }
  layout.is_bigendian = r.u8() != 0;
  layout.point_step = r.u32();
  layout.row_step = r.u32();
  const std::uint8_t* cloud = nullptr;
  const std::size_t n = r.bytes(&cloud);
  const std::uint64_t declared = static_cast<std::uint64_t>(layout.row_step) * layout.height;
  if (declared != n && layout.width > 0 && layout.height > 0 && declared > n)
    throw std::runtime_error("row_step x height (" + std::to_string(declared) + " bytes) is more than the cloud's " +
                             std::to_string(n) + " bytes of data");
  io::decodeCloud(layout, cloud, n, points, raw_time);
}

void decodeLivoxCustom(const std::uint8_t* data, std::size_t size, std::vector<io::PointXYZI>& points,
                       std::vector<double>* raw_time) {
  CdrReader r(data, size);
  r.stamp();
  r.string();  // frame_id
  r.u64();     // timebase: offsets below are from it, and deskewing needs only their spread
  r.u32();     // point_num
  r.u8();      // lidar_id
  for (int k = 0; k < 3; ++k) r.u8();
  const std::uint32_t n = r.u32();
  // A point is at least 4 + 12 + 3 bytes: a count beyond that is refused before any allocation.
  if (n > (size - r.offset()) / 19)
    throw std::runtime_error("the message holds fewer than its " + std::to_string(n) + " points");
  io::readLivoxPoints(r, n, points, raw_time);
}

io::NavSatFix decodeNavSatFix(const std::uint8_t* data, std::size_t size) {
  CdrReader r(data, size);
  io::NavSatFix m;
  m.time = r.stamp();
  r.string();  // frame_id
  m.status = static_cast<std::int8_t>(r.u8());
  r.u16();  // service
  m.latitude = r.f64(), m.longitude = r.f64(), m.altitude = r.f64();
  for (double& c : m.position_covariance) c = r.f64();
  m.position_covariance_type = r.u8();
  return m;
}

}  // namespace barymap::rosbag2::detail
