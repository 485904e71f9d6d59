// MCAP, read from its specification (mcap.dev/spec): records of opcode, u64 length and content;
// messages in the data section, loose or in chunks (uncompressed, zstd or lz4); a summary at the
// end, when the writer finished, that indexes channels, chunks and counts. Without a summary (a
// recording cut short) the data section is read linearly up to where it stops being whole.
#include "storage.hpp"

#include <lz4frame.h>
#include <zstd.h>

#include <algorithm>
#include <cstdio>
#include <cstring>
#include <map>
#include <memory>
#include <set>
#include <stdexcept>

namespace barymap::rosbag2::detail {

namespace {

constexpr std::uint8_t kMagic[8] = {0x89, 'M', 'C', 'A', 'P', '0', '\r', '\n'};
enum Op : std::uint8_t {
  kHeader = 0x01,
  kFooter = 0x02,
  kSchema = 0x03,
  kChannel = 0x04,
  kMessage = 0x05,
  kChunk = 0x06,
  kChunkIndex = 0x08,
  kStatistics = 0x0B,
  kDataEnd = 0x0F,
};
// A chunk bigger than this once decompressed is refused: real writers cut chunks of a few MB.
constexpr std::uint64_t kMaxChunk = std::uint64_t{1} << 32;

// Little-endian fields of one record's content, bounded by it.
class Fields {
 public:
  Fields(const std::uint8_t* p, std::uint64_t n) : p_(p), n_(n) {}
  const std::uint8_t* take(std::uint64_t k) {
    if (k > n_ - pos_) throw std::runtime_error("a record ends inside its fields");
    const std::uint8_t* q = p_ + pos_;
    pos_ += k;
    return q;
  }
  template <class T>
  T get() {
    T v;
    std::memcpy(&v, take(sizeof(T)), sizeof(T));
    return v;
  }
  std::string str() {
    const auto k = get<std::uint32_t>();
    const std::uint8_t* q = take(k);
    return std::string(reinterpret_cast<const char*>(q), k);
  }
  std::uint64_t left() const { return n_ - pos_; }
  std::uint64_t pos() const { return pos_; }

 private:
  const std::uint8_t* p_;
  std::uint64_t n_, pos_ = 0;
};

std::vector<std::uint8_t> lz4Decompress(const std::uint8_t* data, std::size_t size, std::uint64_t expected) {
  LZ4F_dctx* ctx = nullptr;
  if (LZ4F_isError(LZ4F_createDecompressionContext(&ctx, LZ4F_VERSION)))
    throw std::runtime_error("lz4: no decompression context");
  std::vector<std::uint8_t> out(static_cast<size_t>(std::min<std::uint64_t>(expected, 1 << 20)));
  size_t done = 0, in = 0;
  std::string error;
  while (in < size) {
    if (done == out.size()) {
      if (out.size() >= expected) {
        error = "decompresses to more than the " + std::to_string(expected) + " bytes declared";
        break;
      }
      out.resize(static_cast<size_t>(std::min<std::uint64_t>(expected, out.size() * 2 + 1)));
    }
    size_t out_n = out.size() - done, in_n = size - in;
    const size_t r = LZ4F_decompress(ctx, out.data() + done, &out_n, data + in, &in_n, nullptr);
    if (LZ4F_isError(r)) {
      error = LZ4F_getErrorName(r);
      break;
    }
    done += out_n, in += in_n;
    if (r == 0) break;  // frame complete
    if (in_n == 0 && out_n == 0) {
      error = "truncated frame";
      break;
    }
  }
  LZ4F_freeDecompressionContext(ctx);
  if (error.empty() && done != expected)
    error = "decompresses to " + std::to_string(done) + " bytes, not the " + std::to_string(expected) + " declared";
  if (!error.empty()) throw std::runtime_error("lz4: " + error);
  out.resize(done);
  return out;
}

class McapStorage : public Storage {
 public:
  explicit McapStorage(const std::string& path) : path_(path) {
    file_ = std::fopen(path.c_str(), "rb");
    if (!file_) throw std::runtime_error("cannot open '" + path + "': " + std::strerror(errno));
    std::fseek(file_, 0, SEEK_END);
    size_ = static_cast<std::uint64_t>(std::ftell(file_));
    std::uint8_t magic[8];
    if (size_ < 8 || !readAt(0, magic, 8) || std::memcmp(magic, kMagic, 8) != 0) {
      std::fclose(file_);
      throw std::runtime_error("'" + path + "' is not an MCAP file (no MCAP magic at its start)");
    }
    readSummary();
  }
  ~McapStorage() override { std::fclose(file_); }

  std::vector<io::BagTopic> topics() override {
    if (!have_counts_) {  // no statistics in a summary: counted once, by one pass
      counts_.clear();
      forEachRecord({}, nullptr, true);
      have_counts_ = true;
    }
    std::vector<io::BagTopic> out;
    for (const auto& [id, ch] : channels_) {
      const std::string& topic = ch.topic;
      auto it = std::find_if(out.begin(), out.end(), [&topic](const io::BagTopic& t) { return t.name == topic; });
      if (it == out.end()) out.push_back({ch.topic, schemaName(ch.schema), 0}), it = out.end() - 1;
      it->messages += counts_[id];
    }
    return out;
  }

  void forEach(const std::vector<std::string>& topics, const MessageVisitor& visit) override {
    forEachRecord(topics, &visit, false);
  }

  void read(const MessagePlace& place, std::vector<std::uint8_t>& out) override {
    if (place.chunk == UINT64_MAX) {
      std::uint8_t head[9];
      if (!readAt(place.offset, head, 9) || head[0] != kMessage || recordLength(head) < 22)
        throw std::runtime_error("no message at that place");
      out.resize(static_cast<size_t>(recordLength(head) - 22));
      if (!readAt(place.offset + 9 + 22, out.data(), out.size())) throw std::runtime_error("the message is cut short");
      return;
    }
    if (cached_chunk_ != place.chunk) {
      cached_ = chunkRecords(place.chunk);
      cached_chunk_ = place.chunk;
    }
    Fields f(cached_.data() + place.offset, cached_.size() - place.offset);
    if (f.get<std::uint8_t>() != kMessage) throw std::runtime_error("no message at that place");
    const auto n = f.get<std::uint64_t>();
    Fields m(f.take(n), n);
    m.take(22);
    out.assign(cached_.data() + place.offset + 9 + 22, cached_.data() + place.offset + 9 + n);
  }

 private:
  struct Channel {
    std::uint16_t schema = 0;
    std::string topic, encoding;
  };

  bool readAt(std::uint64_t at, void* dst, std::uint64_t n) {
    if (at > size_ || n > size_ - at) return false;
    std::fseek(file_, static_cast<long>(at), SEEK_SET);
    return std::fread(dst, 1, static_cast<size_t>(n), file_) == n;
  }
  static std::uint64_t recordLength(const std::uint8_t* head) {
    std::uint64_t n;
    std::memcpy(&n, head + 1, 8);
    return n;
  }
  std::string schemaName(std::uint16_t id) const {
    auto it = schemas_.find(id);
    return it == schemas_.end() ? std::string("(no schema)") : it->second;
  }

  // Schema, Channel, Statistics and ChunkIndex records, wherever they are.
  void readMeta(std::uint8_t op, Fields f, std::uint64_t at) {
    if (op == kSchema) {
      const auto id = f.get<std::uint16_t>();
      schemas_[id] = f.str();
    } else if (op == kChannel) {
      const auto id = f.get<std::uint16_t>();
      Channel c;
      c.schema = f.get<std::uint16_t>();
      c.topic = f.str();
      c.encoding = f.str();
      channels_[id] = c;
    } else if (op == kStatistics) {
      f.take(8 + 2 + 4 + 4 + 4 + 4 + 8 + 8);
      const auto bytes = f.get<std::uint32_t>();
      Fields m(f.take(bytes), bytes);
      while (m.left() >= 10) {
        const auto id = m.get<std::uint16_t>();
        counts_[id] = m.get<std::uint64_t>();
      }
      have_counts_ = true;
    } else if (op == kChunkIndex) {
      f.take(16);
      const auto start = f.get<std::uint64_t>();
      f.take(8);
      const auto bytes = f.get<std::uint32_t>();
      Fields m(f.take(bytes), bytes);
      std::set<std::uint16_t>& ids = chunk_channels_[start];
      while (m.left() >= 10) ids.insert(m.get<std::uint16_t>()), m.take(8);
    }
    (void)at;
  }

  void readSummary() {
    // The footer: opcode, length 20, summary start, summary offset start, CRC, then the magic.
    constexpr std::uint64_t kFooterRecord = 1 + 8 + 20;
    std::uint8_t tail[kFooterRecord + 8];
    if (size_ < 8 + kFooterRecord + 8 || !readAt(size_ - sizeof tail, tail, sizeof tail)) return;
    if (std::memcmp(tail + kFooterRecord, kMagic, 8) != 0 || tail[0] != kFooter || recordLength(tail) != 20) return;
    std::uint64_t start;
    std::memcpy(&start, tail + 9, 8);
    data_end_ = size_ - sizeof tail;
    if (start == 0 || start >= data_end_) return;
    data_end_ = start;
    std::vector<std::uint8_t> summary(static_cast<size_t>(size_ - sizeof tail - start));
    if (!readAt(start, summary.data(), summary.size())) return;
    try {
      Fields f(summary.data(), summary.size());
      while (f.left() >= 9) {
        const auto op = f.get<std::uint8_t>();
        const auto n = f.get<std::uint64_t>();
        readMeta(op, Fields(f.take(n), n), 0);
      }
    } catch (const std::exception&) {
      warnings.push_back("'" + path_ + "': its summary section is damaged; the file is read linearly");
      channels_.clear(), schemas_.clear(), counts_.clear(), chunk_channels_.clear();
      have_counts_ = false;
    }
  }

  // The decompressed records of the chunk whose record starts at `at`.
  std::vector<std::uint8_t> chunkRecords(std::uint64_t at) {
    std::uint8_t head[9];
    if (!readAt(at, head, 9) || head[0] != kChunk) throw std::runtime_error("no chunk at byte " + std::to_string(at));
    const std::uint64_t n = recordLength(head);
    if (n > size_ - at - 9) throw std::runtime_error("the chunk at byte " + std::to_string(at) + " runs past the file");
    std::vector<std::uint8_t> content(static_cast<size_t>(n));
    if (!readAt(at + 9, content.data(), n)) throw std::runtime_error("cannot read the chunk");
    Fields f(content.data(), n);
    f.take(16);
    const auto raw_size = f.get<std::uint64_t>();
    f.take(4);  // CRC of the uncompressed records (0: none); a damaged record is caught when parsed
    const std::string compression = f.str();
    const auto bytes = f.get<std::uint64_t>();
    const std::uint8_t* records = f.take(bytes);
    if (raw_size > kMaxChunk)
      throw std::runtime_error("the chunk declares " + std::to_string(raw_size) + " bytes, more than barymap reads");
    if (compression.empty()) {
      if (raw_size != bytes)
        throw std::runtime_error("an uncompressed chunk of " + std::to_string(bytes) + " bytes declares " +
                                 std::to_string(raw_size));
      return std::vector<std::uint8_t>(records, records + bytes);
    }
    if (compression == "zstd") return zstdDecompress(records, bytes, raw_size, kMaxChunk);
    if (compression == "lz4") return lz4Decompress(records, bytes, raw_size);
    throw std::runtime_error("chunk compression '" + compression + "' is not one barymap reads (zstd, lz4, none)");
  }

  // One pass over the data section. Messages of `topics` go to `visit`; with `count`, every
  // message is counted by channel instead.
  void forEachRecord(const std::vector<std::string>& topics, const MessageVisitor* visit, bool count) {
    auto wanted = [&](std::uint16_t id) {
      auto it = channels_.find(id);
      return it != channels_.end() && std::find(topics.begin(), topics.end(), it->second.topic) != topics.end();
    };
    auto message = [&](Fields f, const MessagePlace& place) {
      const auto channel = f.get<std::uint16_t>();
      f.take(4);
      const auto log_time = f.get<std::uint64_t>();
      f.take(8);
      if (count) ++counts_[channel];
      if (visit && wanted(channel)) {
        const std::uint64_t n = f.left();
        (*visit)(channels_[channel].topic, place, log_time, f.take(n), static_cast<size_t>(n));
      }
    };
    std::uint64_t at = 8;
    const std::uint64_t end = data_end_ ? data_end_ : size_;
    std::vector<std::uint8_t> content;
    while (at < end) {
      std::uint8_t head[9];
      if (end - at < 9 || !readAt(at, head, 9)) {
        cutShort(at);
        return;
      }
      const std::uint64_t n = recordLength(head);
      if (n > end - at - 9) {
        cutShort(at);
        return;
      }
      const std::uint8_t op = head[0];
      if (op == kDataEnd || op == kFooter) return;
      try {
        if (op == kChunk) {
          auto known = chunk_channels_.find(at);
          bool needed = count || known == chunk_channels_.end() || known->second.empty();
          if (!needed)
            for (std::uint16_t id : known->second) needed = needed || wanted(id);
          if (needed) {
            const std::vector<std::uint8_t> records = chunkRecords(at);
            Fields f(records.data(), records.size());
            while (f.left() >= 9) {
              const std::uint64_t inner = f.pos();
              const auto iop = f.get<std::uint8_t>();
              const auto in = f.get<std::uint64_t>();
              Fields r(f.take(in), in);
              if (iop == kMessage)
                message(r, {at, inner});
              else
                readMeta(iop, r, 0);
            }
          }
        } else if (op == kMessage || op == kSchema || op == kChannel) {
          content.resize(static_cast<size_t>(n));
          if (!readAt(at + 9, content.data(), n)) throw std::runtime_error("cannot read the record");
          if (op == kMessage)
            message(Fields(content.data(), n), {UINT64_MAX, at});
          else
            readMeta(op, Fields(content.data(), n), at);
        }
      } catch (const std::exception& e) {
        warnings.push_back("'" + path_ + "': the record at byte " + std::to_string(at) + " is skipped: " + e.what());
      }
      at += 9 + n;
    }
  }

  void cutShort(std::uint64_t at) {
    warnings.push_back("'" + path_ + "' ends inside the record at byte " + std::to_string(at) +
                       " (a recording cut short?): the messages before it are read");
  }

  std::string path_;
  std::FILE* file_ = nullptr;
  std::uint64_t size_ = 0, data_end_ = 0;
  bool have_counts_ = false;
  std::map<std::uint16_t, std::string> schemas_;
  std::map<std::uint16_t, Channel> channels_;
  std::map<std::uint16_t, std::uint64_t> counts_;
  std::map<std::uint64_t, std::set<std::uint16_t>> chunk_channels_;
  std::uint64_t cached_chunk_ = UINT64_MAX;
  std::vector<std::uint8_t> cached_;
};

}  // namespace

std::vector<std::uint8_t> zstdDecompress(const std::uint8_t* data, std::size_t size, std::uint64_t expected,
                                         std::uint64_t limit) {
  // One context per thread, reused: a new one per chunk allocates its window (MBs) each time.
  thread_local std::unique_ptr<ZSTD_DStream, size_t (*)(ZSTD_DStream*)> context(ZSTD_createDStream(), ZSTD_freeDStream);
  ZSTD_DStream* z = context.get();
  ZSTD_initDStream(z);
  std::vector<std::uint8_t> out(static_cast<size_t>(std::min<std::uint64_t>(expected ? expected : size * 4, 1 << 20)));
  ZSTD_inBuffer in{data, size, 0};
  size_t done = 0;
  std::string error;
  while (true) {
    if (done == out.size()) {
      const std::uint64_t cap = expected ? expected : limit;
      if (out.size() >= cap) {
        // Full: one more call tells whether the frame has more to give.
        std::uint8_t probe;
        ZSTD_outBuffer o{&probe, 1, 0};
        const size_t r = ZSTD_decompressStream(z, &o, &in);
        if (ZSTD_isError(r))
          error = ZSTD_getErrorName(r);
        else if (o.pos > 0)
          error = "decompresses to more than " + std::to_string(cap) + " bytes";
        break;
      }
      out.resize(static_cast<size_t>(std::min<std::uint64_t>(cap, out.size() * 2 + 1)));
    }
    ZSTD_outBuffer o{out.data() + done, out.size() - done, 0};
    const size_t r = ZSTD_decompressStream(z, &o, &in);
    done += o.pos;
    if (ZSTD_isError(r)) {
      error = ZSTD_getErrorName(r);
      break;
    }
    if (r == 0) break;  // frame complete
    if (in.pos == in.size && o.pos < o.size) {
      error = "truncated frame";
      break;
    }
  }
  if (error.empty() && expected && done != expected)
    error = "decompresses to " + std::to_string(done) + " bytes, not the " + std::to_string(expected) + " declared";
  if (!error.empty()) throw std::runtime_error("zstd: " + error);
  out.resize(done);
  return out;
}

std::unique_ptr<Storage> openMcap(const std::string& path) { return std::make_unique<McapStorage>(path); }

}  // namespace barymap::rosbag2::detail
