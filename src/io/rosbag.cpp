#include "mcvio/io/rosbag.hpp"

#include <bzlib.h>
#include <fcntl.h>
#include <fmt/format.h>
#include <lz4frame.h>
#include <spdlog/spdlog.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cstring>
#include <map>
#include <mutex>
#include <optional>
#include <string_view>

#include "mcvio/core/error.hpp"
#include "mcvio/io/image_io.hpp"

namespace fs = std::filesystem;

namespace mcvio {

namespace {

constexpr std::string_view kMagic = "#ROSBAG V2.0\n";
// A record header is a few fields; a connection's carries its message definition (a few
// kB). Anything near this is a damaged length, not a header.
constexpr std::uint32_t kMaxHeader = 16u << 20;
// Chunks are ~768 kB by default (`rosbag record --chunksize`); a decompressed size beyond
// this is a damaged field.
constexpr std::uint64_t kMaxChunk = 1ull << 30;

enum Op : std::uint8_t {
  kMessageData = 0x02,
  kBagHeader = 0x03,
  kIndexData = 0x04,
  kChunk = 0x05,
  kChunkInfo = 0x06,
  kConnection = 0x07
};

std::uint32_t u32(const std::uint8_t* p) {
  std::uint32_t v;
  std::memcpy(&v, p, 4);
  return v;  // bags are little-endian, as are the machines mcvio builds for
}

// The file, read by position from any thread (pread keeps no shared offset).
class File {
 public:
  explicit File(const fs::path& p) : path_(p.string()), fd_(::open(p.c_str(), O_RDONLY | O_CLOEXEC)) {}
  ~File() {
    if (fd_ >= 0) ::close(fd_);
  }
  File(const File&) = delete;
  File& operator=(const File&) = delete;
  bool ok() const { return fd_ >= 0; }
  void read(std::uint64_t pos, void* out, std::size_t n) const {
    auto* dst = static_cast<char*>(out);
    while (n > 0) {
      const ssize_t got = ::pread(fd_, dst, n, static_cast<off_t>(pos));
      if (got < 0 && errno == EINTR) continue;
      if (got <= 0)
        throw Error(path_, fmt::format("cannot read {} bytes at byte {}{}", n, pos,
                                       got < 0 ? std::string(": ") + std::strerror(errno) : ""));
      dst += got;
      pos += static_cast<std::uint64_t>(got);
      n -= static_cast<std::size_t>(got);
    }
  }
  std::vector<std::uint8_t> bytes(std::uint64_t pos, std::size_t n) const {
    std::vector<std::uint8_t> v(n);
    read(pos, v.data(), n);
    return v;
  }

 private:
  std::string path_;
  int fd_;
};

}  // namespace

// A record header's fields: name=value, each prefixed by its length.
class RosBag::Fields {
 public:
  Fields(const std::uint8_t* p, std::uint32_t n) {
    std::uint32_t pos = 0;
    while (pos + 4 <= n) {
      const std::uint32_t len = u32(p + pos);
      pos += 4;
      if (len > n - pos) {
        ok_ = false;
        return;
      }
      const std::string_view f(reinterpret_cast<const char*>(p + pos), len);
      const auto eq = f.find('=');
      if (eq == std::string_view::npos) {
        ok_ = false;
        return;
      }
      fields_[std::string(f.substr(0, eq))] = f.substr(eq + 1);
      pos += len;
    }
    ok_ = pos == n;
  }
  bool ok() const { return ok_; }
  std::optional<std::string_view> get(const std::string& name) const {
    const auto it = fields_.find(name);
    if (it == fields_.end()) return std::nullopt;
    return it->second;
  }
  std::optional<std::uint32_t> u32Field(const std::string& name) const {
    const auto v = get(name);
    if (!v || v->size() != 4) return std::nullopt;
    return u32(reinterpret_cast<const std::uint8_t*>(v->data()));
  }
  std::optional<std::uint8_t> op() const {
    const auto v = get("op");
    if (!v || v->size() != 1) return std::nullopt;
    return static_cast<std::uint8_t>((*v)[0]);
  }
  // ROS time: seconds then nanoseconds, two uint32.
  std::optional<Timestamp> time(const std::string& name) const {
    const auto v = get(name);
    if (!v || v->size() != 8) return std::nullopt;
    const auto* b = reinterpret_cast<const std::uint8_t*>(v->data());
    return static_cast<Timestamp>(u32(b)) * 1000000000 + u32(b + 4);
  }

 private:
  std::map<std::string, std::string_view> fields_;
  bool ok_ = true;
};

struct RosBag::Cache {
  explicit Cache(const fs::path& p) : file(p) {}
  File file;
  std::mutex mutex;
  // The last few decompressed chunks, newest first: the front-end's threads decode the
  // cameras' images of one frame, or of two frames next to each other, at once, and one chunk
  // alone would be decompressed again each time they take turns.
  static constexpr std::size_t kChunks = 4;
  std::vector<std::pair<std::uint32_t, std::shared_ptr<const std::vector<std::uint8_t>>>> chunks;
};

std::shared_ptr<const RosBag> RosBag::open(const fs::path& path, const std::vector<std::string>& visit_types,
                                           const Visitor& visit) {
  auto bag = std::make_shared<RosBag>();
  bag->path_ = path;
  std::error_code ec;
  if (!fs::is_regular_file(path, ec))
    throw Error(path.string(), fs::exists(path, ec) ? "not a file" : "bag file not found");
  bag->file_size_ = fs::file_size(path, ec);
  bag->cache_ = std::make_shared<Cache>(path);
  if (!bag->cache_->file.ok()) throw Error(path.string(), std::string("cannot open: ") + std::strerror(errno));
  bag->scan(visit_types, visit);
  return bag;
}

const RosBag::Connection* RosBag::findConnection(std::uint32_t id) const {
  for (const auto& c : connections_)
    if (c.id == id) return &c;
  return nullptr;
}

const RosBag::Connection& RosBag::connection(std::uint32_t id) const {
  if (const Connection* c = findConnection(id)) return *c;
  throw Error(path_.string(), "no connection " + std::to_string(id));
}

std::vector<std::uint32_t> RosBag::connectionsOn(const std::string& topic) const {
  std::vector<std::uint32_t> ids;
  for (const auto& c : connections_)
    if (c.topic == topic) ids.push_back(c.id);
  return ids;
}

std::string RosBag::where(const Message& m) const {
  const Connection* c = findConnection(m.connection);
  return fmt::format("{}, topic {}, message recorded at t={} s", path_.string(), c ? c->topic : "?",
                     formatSeconds(m.record_time));
}

void RosBag::scan(const std::vector<std::string>& visit_types, const Visitor& visit) {
  const File& file = cache_->file;
  const std::string name = path_.string();
  if (file_size_ < kMagic.size()) throw Error(name, "not a ROS bag (shorter than its first line)");
  const auto magic = file.bytes(0, kMagic.size());
  const std::string_view first(reinterpret_cast<const char*>(magic.data()), magic.size());
  if (first.substr(0, 9) == "#ROSBAG V" && first != kMagic)
    throw Error(name, "a ROS bag of format " + std::string(first.substr(9, 3)) +
                          "; only format 2.0 is read (`rosbag fix` converts older bags)");
  if (first != kMagic) throw Error(name, "not a ROS bag (it does not begin with '#ROSBAG V2.0')");

  std::uint64_t pos = kMagic.size();
  bool seen_header = false;
  auto stop = [&](const std::string& why) {
    warnings_.push_back(
        fmt::format("{}: {} at byte {} of {}: the {} message(s) before it are read, the rest of the file is not", name,
                    why, pos, file_size_, messages_.size()));
  };
  std::vector<std::size_t> unvisited;  // messages met before their connection's record
  while (pos < file_size_) {
    const std::size_t first_message = messages_.size();
    std::uint8_t len4[4];
    if (file_size_ - pos < 8) {
      stop("the file ends inside a record (a recording cut off?)");
      break;
    }
    file.read(pos, len4, 4);
    const std::uint32_t header_len = u32(len4);
    if (header_len > kMaxHeader || file_size_ - pos - 8 < header_len) {
      stop(header_len > kMaxHeader ? "a damaged record (header length " + std::to_string(header_len) + ")"
                                   : std::string("the file ends inside a record (a recording cut off?)"));
      break;
    }
    const auto header = file.bytes(pos + 4, header_len);
    file.read(pos + 4 + header_len, len4, 4);
    const std::uint64_t data_len = u32(len4), data_pos = pos + 8 + header_len;
    const Fields f(header.data(), header_len);
    const auto op = f.op();
    if (!f.ok() || !op) {
      if (!seen_header) throw Error(name, fmt::format("a damaged record at byte {} (its header has no op field)", pos));
      stop("a damaged record (its header has no op field)");
      break;
    }
    if (!seen_header) {
      if (*op != kBagHeader) throw Error(name, "not a ROS bag: its first record is not the bag header");
      seen_header = true;
    }
    const bool complete = data_len <= file_size_ - data_pos;
    if (*op == kChunk) {
      const auto compression = f.get("compression");
      const auto size = f.u32Field("size");
      Chunk c;
      if (!compression || !size) {
        stop("a chunk without its compression or size field");
        break;
      }
      if (*compression == "none")
        c.compression = Chunk::Compression::None;
      else if (*compression == "bz2")
        c.compression = Chunk::Compression::Bz2;
      else if (*compression == "lz4")
        c.compression = Chunk::Compression::Lz4;
      else {
        stop("a chunk compressed by '" + std::string(*compression) + "' (only none, bz2 and lz4 are read)");
        break;
      }
      c.data_pos = data_pos;
      c.data_size = complete ? data_len : file_size_ - data_pos;
      c.size = c.compression == Chunk::Compression::None ? c.data_size : *size;
      const auto index = static_cast<std::uint32_t>(chunks_.size());
      chunks_.push_back(c);
      if (c.compression == Chunk::Compression::None) {
        // Its records in place: only their headers are read, the payloads stay on disk. A
        // chunk cut off by the end of the file keeps the records that are whole.
        std::uint64_t p = 0;
        while (p + 8 <= c.size) {
          file.read(c.data_pos + p, len4, 4);
          const std::uint32_t hl = u32(len4);
          if (hl > kMaxHeader || c.size - p - 8 < hl) break;
          const auto h = file.bytes(c.data_pos + p + 4, hl);
          file.read(c.data_pos + p + 4 + hl, len4, 4);
          const std::uint64_t dl = u32(len4);
          if (dl > c.size - p - 8 - hl) break;
          const Fields rf(h.data(), hl);
          // A connection's whole payload; a message's head only (its payload stays on disk).
          const bool connection = rf.op() == kConnection;
          const std::vector<std::uint8_t> payload =
              file.bytes(c.data_pos + p + 8 + hl, connection ? dl : std::min<std::uint64_t>(dl, 12));
          addRecord(rf, connection ? payload.data() : nullptr, dl, index, p + 8 + hl, payload.data());
          p += 8 + hl + dl;
        }
        if (complete && p < c.size) damagedChunk(c, p);
        visitChunk(first_message, nullptr, visit_types, visit, unvisited);
        if (!complete) {
          pos = data_pos;
          stop("the file ends inside a chunk (a recording cut off?)");
          break;
        }
      } else {
        if (!complete) {
          stop("the file ends inside a compressed chunk (a recording cut off?)");
          break;
        }
        if (c.size > kMaxChunk) {
          stop("a damaged chunk (decompressed size " + std::to_string(c.size) + ")");
          break;
        }
        // A chunk that does not decompress is skipped: the file's framing around it is whole,
        // so the chunks after it are read.
        std::vector<std::uint8_t> records;
        try {
          records = decompress(c);
        } catch (const Error& e) {
          warnings_.push_back(std::string(e.what()) + ": its messages are skipped, the chunks after it are read");
          pos = data_pos + data_len;
          continue;
        }
        if (const std::uint64_t end = scanRecords(records.data(), records.size(), index); end < c.size)
          damagedChunk(c, end);
        visitChunk(first_message, records.data(), visit_types, visit, unvisited);
      }
    } else if (*op == kConnection) {
      if (!complete) {
        stop("the file ends inside a record (a recording cut off?)");
        break;
      }
      addRecord(f, file.bytes(data_pos, data_len).data(), data_len, 0, 0);
    } else if (*op == kMessageData) {
      // Format 2.0 keeps messages in chunks; one outside is read as a chunk of its own.
      if (!complete) {
        stop("the file ends inside a record (a recording cut off?)");
        break;
      }
      Chunk c;
      c.data_pos = pos;
      c.data_size = c.size = 8 + header_len + data_len;
      const auto index = static_cast<std::uint32_t>(chunks_.size());
      chunks_.push_back(c);
      const auto head = file.bytes(data_pos, std::min<std::uint64_t>(data_len, 12));
      addRecord(f, nullptr, data_len, index, 8 + header_len, head.data());
      visitChunk(first_message, nullptr, visit_types, visit, unvisited);
    } else if (!complete) {
      stop("the file ends inside a record (a recording cut off?)");
      break;
    }
    // The bag header, index and chunk-info records say nothing the scan does not see.
    pos = data_pos + data_len;
  }
  if (!seen_header) throw Error(name, "not a ROS bag (no bag header record)");
  // Messages whose connection's record came after them (in the index at the end, when the
  // chunk that held it was lost): visited now, out of their order.
  std::size_t lost = 0;
  if (visit) {
    for (const std::size_t i : unvisited) {
      const Message& m = messages_[i];
      const Connection* c = findConnection(m.connection);
      if (!c) {
        ++lost;
        continue;
      }
      if (std::find(visit_types.begin(), visit_types.end(), c->type) == visit_types.end()) continue;
      std::vector<std::uint8_t> bytes;
      try {
        bytes = read(m);
      } catch (const Error&) {
        ++lost;
        continue;
      }
      visit(*this, *c, m, bytes.data());
    }
  }
  if (lost > 0)
    warnings_.push_back(
        fmt::format("{}: {} message(s) of no known connection, or unreadable, are left out", name, lost));
  for (const auto& w : warnings_) spdlog::warn("{}", w);
}

void RosBag::visitChunk(std::size_t first, const std::uint8_t* records, const std::vector<std::string>& types,
                        const Visitor& visit, std::vector<std::size_t>& unvisited) {
  if (!visit) return;
  std::vector<std::uint8_t> payload;
  for (std::size_t i = first; i < messages_.size(); ++i) {
    const Message& m = messages_[i];
    const Connection* c = findConnection(m.connection);
    if (!c) {
      unvisited.push_back(i);
      continue;
    }
    if (std::find(types.begin(), types.end(), c->type) == types.end()) continue;
    if (!records) payload = read(m);  // a plain chunk's payload is on disk
    visit(*this, *c, m, records ? records + m.offset : payload.data());
  }
}

// The records of a decompressed chunk; returns where the last whole one ends.
std::uint64_t RosBag::scanRecords(const std::uint8_t* data, std::uint64_t size, std::uint32_t chunk) {
  std::uint64_t p = 0;
  while (p + 8 <= size) {
    const std::uint32_t hl = u32(data + p);
    if (hl > size - p - 8) break;
    const std::uint64_t dl = u32(data + p + 4 + hl);
    if (dl > size - p - 8 - hl) break;
    addRecord(Fields(data + p + 4, hl), data + p + 8 + hl, dl, chunk, p + 8 + hl);
    p += 8 + hl + dl;
  }
  return p;
}

// A record inside a whole chunk whose lengths run past the chunk: the chunk's later records
// cannot be found, the chunks after it can.
void RosBag::damagedChunk(const Chunk& c, std::uint64_t at) {
  warnings_.push_back(
      fmt::format("{}: chunk at byte {}: a damaged record {} bytes into its records: the chunk's last {} "
                  "bytes are skipped, the chunks after it are read",
                  path_.string(), c.data_pos, at, c.size - at));
}

// A message (its place: `offset` in chunk `chunk`) or a connection (`payload` holds its
// connection header); other records say nothing the scan needs.
void RosBag::addRecord(const Fields& f, const std::uint8_t* payload, std::uint64_t size, std::uint32_t chunk,
                       std::uint64_t offset, const std::uint8_t* head) {
  if (!f.ok()) return;
  const auto op = f.op();
  if (op == kMessageData) {
    const auto conn = f.u32Field("conn");
    const auto t = f.time("time");
    if (!conn || !t) return;
    Message m{*conn, *t, chunk, offset, static_cast<std::uint32_t>(size), {}};
    const std::uint8_t* first = payload ? payload : head;
    if (first) std::memcpy(m.head.data(), first, std::min<std::uint64_t>(size, m.head.size()));
    messages_.push_back(m);
  } else if (op == kConnection && payload) {
    const auto conn = f.u32Field("conn");
    const auto topic = f.get("topic");
    const Fields d(payload, static_cast<std::uint32_t>(size));
    if (conn && topic && !findConnection(*conn)) {
      Connection c;
      c.id = *conn;
      c.topic = std::string(*topic);
      c.type = std::string(d.get("type").value_or(""));
      c.md5sum = std::string(d.get("md5sum").value_or(""));
      connections_.push_back(std::move(c));
    }
  }
}

std::vector<std::uint8_t> RosBag::decompress(const Chunk& c) const {
  const auto stored = cache_->file.bytes(c.data_pos, c.data_size);
  const std::string where = fmt::format("{}: chunk at byte {}", path_.string(), c.data_pos);
  // The output grows as the stream produces it, up to the size the chunk's header gives: a
  // damaged header claiming a gigabyte over a few bytes costs what they decompress to.
  std::vector<std::uint8_t> out(std::min<std::uint64_t>(c.size, 4 * stored.size() + (64u << 10)));
  std::size_t produced = 0;
  auto room = [&]() -> std::size_t {
    if (produced == out.size() && out.size() < c.size) out.resize(std::min<std::uint64_t>(c.size, 2 * out.size()));
    return out.size() - produced;
  };
  bool ended = false;
  std::string why;
  if (c.compression == Chunk::Compression::Bz2) {
    bz_stream z{};
    if (BZ2_bzDecompressInit(&z, 0, 0) != BZ_OK) throw Error(where, "no bzip2 stream");
    z.next_in = const_cast<char*>(reinterpret_cast<const char*>(stored.data()));
    z.avail_in = static_cast<unsigned int>(stored.size());
    int rc = BZ_OK;
    while (rc == BZ_OK) {
      const std::size_t n = room();
      if (n == 0) break;  // the header's size is reached and the stream goes on
      z.next_out = reinterpret_cast<char*>(out.data() + produced);
      z.avail_out = static_cast<unsigned int>(std::min<std::size_t>(n, 1u << 30));
      rc = BZ2_bzDecompress(&z);
      const std::size_t got = std::min<std::size_t>(n, 1u << 30) - z.avail_out;
      produced += got;
      if (rc == BZ_OK && got == 0 && z.avail_in == 0) break;  // the data ends before the stream
    }
    BZ2_bzDecompressEnd(&z);
    ended = rc == BZ_STREAM_END;
    if (rc != BZ_STREAM_END && rc != BZ_OK) why = fmt::format(" (bzlib code {})", rc);
  } else {
    LZ4F_dctx* ctx = nullptr;
    if (LZ4F_isError(LZ4F_createDecompressionContext(&ctx, LZ4F_VERSION))) throw Error(where, "no lz4 context");
    std::size_t in_pos = 0, rc = 1;
    while (in_pos < stored.size()) {
      const std::size_t n = room();
      if (n == 0) break;
      std::size_t in_n = stored.size() - in_pos, out_n = n;
      rc = LZ4F_decompress(ctx, out.data() + produced, &out_n, stored.data() + in_pos, &in_n, nullptr);
      if (LZ4F_isError(rc)) {
        why = std::string(" (") + LZ4F_getErrorName(rc) + ")";
        break;
      }
      in_pos += in_n;
      produced += out_n;
      if (rc == 0) {
        ended = true;  // the frame is complete
        break;
      }
      if (in_n == 0 && out_n == 0) break;
    }
    LZ4F_freeDecompressionContext(ctx);
  }
  if (!ended || produced != c.size)
    throw Error(where, fmt::format("{} data does not decompress to the {} bytes its header gives{}",
                                   c.compression == Chunk::Compression::Bz2 ? "bz2" : "lz4", c.size, why));
  return out;
}

std::vector<std::uint8_t> RosBag::read(const Message& m, std::uint64_t limit) const {
  if (m.chunk >= chunks_.size()) throw Error(where(m), "no such chunk");
  const Chunk& c = chunks_[m.chunk];
  if (m.offset > c.size || m.size > c.size - m.offset) throw Error(where(m), "the message runs past its chunk");
  const std::size_t n = static_cast<std::size_t>(std::min<std::uint64_t>(limit, m.size));
  if (c.compression == Chunk::Compression::None) return cache_->file.bytes(c.data_pos + m.offset, n);
  auto find = [&]() -> std::shared_ptr<const std::vector<std::uint8_t>> {
    std::lock_guard<std::mutex> lock(cache_->mutex);
    for (const auto& [index, records] : cache_->chunks)
      if (index == m.chunk) return records;
    return nullptr;
  };
  std::shared_ptr<const std::vector<std::uint8_t>> records = find();
  if (!records) {
    // Decompressed outside the lock, so that threads wanting different chunks do not wait for
    // each other (two wanting the same one may both decompress it, once).
    records = std::make_shared<const std::vector<std::uint8_t>>(decompress(c));
    std::lock_guard<std::mutex> lock(cache_->mutex);
    auto& chunks = cache_->chunks;
    chunks.insert(chunks.begin(), {m.chunk, records});
    if (chunks.size() > Cache::kChunks) chunks.pop_back();
  }
  const auto* b = records->data() + m.offset;
  return {b, b + n};
}

// ---- sensor_msgs -------------------------------------------------------------------------

namespace {

// ROS 1 serialisation: little-endian, strings and variable arrays prefixed by a uint32 count.
class MessageReader {
 public:
  MessageReader(const std::vector<std::uint8_t>& b, const std::string& where) : b_(b), where_(where) {}
  void need(std::size_t n, const char* what) const {
    if (b_.size() - pos_ < n)
      throw Error(where_, fmt::format("the message ends after {} bytes, inside its {}", b_.size(), what));
  }
  std::uint8_t u8(const char* what) {
    need(1, what);
    return b_[pos_++];
  }
  std::uint32_t u32v(const char* what) {
    need(4, what);
    const std::uint32_t v = u32(b_.data() + pos_);
    pos_ += 4;
    return v;
  }
  double f64(const char* what) {
    need(8, what);
    double v;
    std::memcpy(&v, b_.data() + pos_, 8);
    pos_ += 8;
    return v;
  }
  std::string_view bytes(const char* what) {
    const std::uint32_t n = u32v(what);
    need(n, what);
    const std::string_view v(reinterpret_cast<const char*>(b_.data() + pos_), n);
    pos_ += n;
    return v;
  }
  // std_msgs/Header: seq, stamp, frame_id.
  Timestamp header() {
    u32v("header.seq");
    const std::uint32_t sec = u32v("header.stamp"), nsec = u32v("header.stamp");
    bytes("header.frame_id");
    return stamp(sec, nsec, where_);
  }
  static Timestamp stamp(std::uint32_t sec, std::uint32_t nsec, const std::string& where) {
    if (nsec >= 1000000000u)
      throw Error(where, fmt::format("header.stamp has {} nanoseconds (at most 999999999)", nsec));
    return static_cast<Timestamp>(sec) * 1000000000 + nsec;
  }

 private:
  const std::vector<std::uint8_t>& b_;
  const std::string& where_;
  std::size_t pos_ = 0;
};

}  // namespace

Timestamp rosMessageStamp(const RosBag::Message& m, const std::string& where) {
  return rosMessageStamp(std::vector<std::uint8_t>(m.head.begin(), m.head.begin() + std::min<std::size_t>(m.size, 12)),
                         where);
}

Timestamp rosMessageStamp(const std::vector<std::uint8_t>& bytes, const std::string& where) {
  MessageReader r(bytes, where);
  r.u32v("header.seq");
  const std::uint32_t sec = r.u32v("header.stamp"), nsec = r.u32v("header.stamp");
  return MessageReader::stamp(sec, nsec, where);
}

RosImage decodeRosImage(const std::vector<std::uint8_t>& bytes, const std::string& where) {
  MessageReader r(bytes, where);
  RosImage out;
  out.stamp = r.header();
  const std::uint32_t height = r.u32v("height"), width = r.u32v("width");
  const std::string encoding(r.bytes("encoding"));
  const bool big_endian = r.u8("is_bigendian") != 0;
  const std::uint32_t step = r.u32v("step");
  const std::string_view data = r.bytes("data");
  int channels = 0, depth = 1, r_i = 0, b_i = 2;
  if (encoding == "mono8" || encoding == "8UC1")
    channels = 1;
  else if (encoding == "mono16" || encoding == "16UC1")
    channels = 1, depth = 2;
  else if (encoding == "rgb8" || encoding == "8UC3")
    channels = 3;
  else if (encoding == "bgr8")
    channels = 3, r_i = 2, b_i = 0;
  else if (encoding == "rgba8" || encoding == "8UC4")
    channels = 4;
  else if (encoding == "bgra8")
    channels = 4, r_i = 2, b_i = 0;
  else
    throw Error(where,
                "image encoding '" + encoding + "' is not read (mono8, mono16, rgb8, bgr8, rgba8 and bgra8 are)");
  constexpr std::uint32_t kMaxSide = 1u << 15;
  if (width == 0 || height == 0 || width > kMaxSide || height > kMaxSide)
    throw Error(where, fmt::format("image of {}x{} pixels", width, height));
  const std::uint64_t row = static_cast<std::uint64_t>(width) * channels * depth;
  if (step < row)
    throw Error(where,
                fmt::format("step {} is shorter than a row of {} {} pixels ({} bytes)", step, width, encoding, row));
  if (data.size() < static_cast<std::uint64_t>(step) * (height - 1) + row)
    throw Error(where, fmt::format("{} bytes of pixels where {} rows of step {} need {}", data.size(), height, step,
                                   static_cast<std::uint64_t>(step) * height));
  out.image = ImageU8(static_cast<int>(width), static_cast<int>(height));
  const auto* src = reinterpret_cast<const std::uint8_t*>(data.data());
  for (std::uint32_t y = 0; y < height; ++y) {
    const std::uint8_t* s = src + static_cast<std::uint64_t>(y) * step;
    std::uint8_t* d = out.image.row(static_cast<int>(y));
    if (channels == 1 && depth == 1) {
      std::memcpy(d, s, width);
    } else if (channels == 1) {
      const int hi = big_endian ? 0 : 1;  // the high byte of each 16-bit value
      for (std::uint32_t x = 0; x < width; ++x) d[x] = s[2 * x + hi];
    } else {
      // ITU-R BT.601 luma in 8-bit fixed point (weights 77, 150, 29 of 256).
      for (std::uint32_t x = 0; x < width; ++x) {
        const std::uint8_t* p = s + static_cast<std::size_t>(x) * channels;
        d[x] = static_cast<std::uint8_t>((77 * p[r_i] + 150 * p[1] + 29 * p[b_i] + 128) >> 8);
      }
    }
  }
  return out;
}

RosImage decodeRosCompressedImage(const std::vector<std::uint8_t>& bytes, const std::string& where) {
  MessageReader r(bytes, where);
  RosImage out;
  out.stamp = r.header();
  r.bytes("format");
  const std::string_view data = r.bytes("data");
  out.image = decodeImageGray(std::vector<std::uint8_t>(data.begin(), data.end()), where);
  return out;
}

ImuSample decodeRosImu(const std::vector<std::uint8_t>& bytes, const std::string& where) {
  MessageReader r(bytes, where);
  ImuSample s;
  s.t = r.header();
  for (int i = 0; i < 4 + 9; ++i) r.f64("orientation");
  for (int i = 0; i < 3; ++i) s.gyro[i] = r.f64("angular_velocity");
  for (int i = 0; i < 9; ++i) r.f64("angular_velocity_covariance");
  for (int i = 0; i < 3; ++i) s.accel[i] = r.f64("linear_acceleration");
  for (int i = 0; i < 9; ++i) r.f64("linear_acceleration_covariance");
  return s;
}

}  // namespace mcvio
