#pragma once
// ROS 1 bags (format 2.0, what `rosbag record` writes) without ROS: the records are scanned
// once at opening, so an unindexed bag (a recording cut off) reads as well as an indexed one;
// message payloads are read on demand. Chunks may be stored plain, bz2 or lz4 compressed.
// Beside the container, the three message types a VIO needs are decoded here:
// sensor_msgs/Image, sensor_msgs/CompressedImage and sensor_msgs/Imu (ROS 1 serialisation,
// little-endian).
#include <array>
#include <cstdint>
#include <filesystem>
#include <functional>
#include <memory>
#include <string>
#include <vector>

#include "mcvio/core/image.hpp"
#include "mcvio/core/sensor.hpp"
#include "mcvio/core/time.hpp"

namespace mcvio {

class RosBag {
 public:
  struct Connection {
    std::uint32_t id = 0;
    std::string topic, type, md5sum;
  };
  /// Where one message's bytes are: a chunk of the file and a place inside its (decompressed)
  /// records.
  struct Message {
    std::uint32_t connection = 0;
    Timestamp record_time = 0;  ///< when the recorder received it (not the sensor's stamp)
    std::uint32_t chunk = 0;    ///< index into the bag's chunks
    std::uint64_t offset = 0;   ///< of the payload, in the chunk's decompressed records
    std::uint32_t size = 0;
    /// The payload's first bytes (fewer if it is shorter), kept by the scan: a std_msgs/Header's
    /// seq and stamp, so that the stamps of a compressed bag need no second decompression.
    std::array<std::uint8_t, 12> head{};
  };

  /// Called by the scan for each message of the types asked for, with its payload (m.size
  /// bytes) while its chunk is in memory: a compressed bag's messages needed at opening (the
  /// IMU's) then cost no second decompression. In recorded order, except for messages met
  /// before their connection's record (a damaged bag whose index names it at the end), visited
  /// when the scan ends.
  /// `bag` is the bag as far as it is scanned (where() works).
  using Visitor =
      std::function<void(const RosBag& bag, const Connection& c, const Message& m, const std::uint8_t* payload)>;

  /// Scans the bag. Throws mcvio::Error naming the file when it is not a bag of format 2.0, or
  /// is damaged before its first message. Damage after that is a warning (warnings()) and
  /// loses only what it must: a recording cut off is read to its last whole record; a chunk
  /// that does not decompress, or the records after a damaged one inside a chunk, are skipped
  /// and the chunks after them read. `visit` sees the messages whose connection's type is in
  /// `visit_types`; what it throws ends the scan and leaves open().
  static std::shared_ptr<const RosBag> open(const std::filesystem::path& path,
                                            const std::vector<std::string>& visit_types = {},
                                            const Visitor& visit = {});

  const std::filesystem::path& path() const { return path_; }
  const std::vector<Connection>& connections() const { return connections_; }
  /// Every message, in the order recorded.
  const std::vector<Message>& messages() const { return messages_; }
  const std::vector<std::string>& warnings() const { return warnings_; }
  /// The connection with this id, or null when the scan met no record of it (one lost with a
  /// damaged chunk).
  const Connection* findConnection(std::uint32_t id) const;
  /// The connection with this id; throws if there is none.
  const Connection& connection(std::uint32_t id) const;
  /// Ids of the connections on `topic` (a bag may hold several, one per publisher).
  std::vector<std::uint32_t> connectionsOn(const std::string& topic) const;

  /// The message's payload. Thread-safe. Throws mcvio::Error naming the file and the byte
  /// where the message lies when it cannot be read.
  std::vector<std::uint8_t> read(const Message& m) const { return read(m, m.size); }
  /// Its first `limit` bytes (all, if it is shorter).
  std::vector<std::uint8_t> read(const Message& m, std::uint64_t limit) const;
  /// "FILE, topic T, message at t=... s" for messages about one message.
  std::string where(const Message& m) const;

 private:
  struct Chunk {
    enum class Compression { None, Bz2, Lz4 } compression = Compression::None;
    std::uint64_t data_pos = 0;   ///< where its (compressed) records start in the file
    std::uint64_t data_size = 0;  ///< of the stored (compressed) records
    std::uint64_t size = 0;       ///< of the decompressed records
  };
  std::filesystem::path path_;
  std::uint64_t file_size_ = 0;
  std::vector<Connection> connections_;
  std::vector<Message> messages_;
  std::vector<Chunk> chunks_;
  std::vector<std::string> warnings_;

  struct Cache;  // the file, and the last few decompressed chunks behind a mutex
  class Fields;  // a record header's fields
  std::shared_ptr<Cache> cache_;

  void scan(const std::vector<std::string>& visit_types, const Visitor& visit);
  // The visits of the messages of the chunk just scanned, from `first` on; `records` its
  // decompressed records, or null for a plain chunk (read from the file).
  void visitChunk(std::size_t first, const std::uint8_t* records, const std::vector<std::string>& types,
                  const Visitor& visit, std::vector<std::size_t>& unvisited);
  std::uint64_t scanRecords(const std::uint8_t* data, std::uint64_t size, std::uint32_t chunk);
  void damagedChunk(const Chunk& c, std::uint64_t at);
  // `payload`: the record's data where the caller has it (a connection's must be given), else
  // null and `head` the first bytes of it.
  void addRecord(const Fields& f, const std::uint8_t* payload, std::uint64_t size, std::uint32_t chunk,
                 std::uint64_t offset, const std::uint8_t* head = nullptr);
  std::vector<std::uint8_t> decompress(const Chunk& c) const;
};

/// Decoded sensor_msgs messages. `where` names the message in errors.
struct RosImage {
  Timestamp stamp = 0;  ///< header.stamp
  ImageU8 image;        ///< converted to 8-bit grey
};
/// The header.stamp of a message that begins with a std_msgs/Header (its first 12 bytes do).
Timestamp rosMessageStamp(const std::vector<std::uint8_t>& bytes, const std::string& where);
/// The same from the head the scan kept.
Timestamp rosMessageStamp(const RosBag::Message& m, const std::string& where);
/// sensor_msgs/Image: mono8 / 8UC1, mono16 / 16UC1 (the high byte), rgb8, bgr8, rgba8, bgra8
/// (converted to grey). Bayer and other encodings are refused with their name.
RosImage decodeRosImage(const std::vector<std::uint8_t>& bytes, const std::string& where);
/// sensor_msgs/CompressedImage: PNG, JPEG and the other formats readImageGray decodes.
RosImage decodeRosCompressedImage(const std::vector<std::uint8_t>& bytes, const std::string& where);
/// sensor_msgs/Imu: the angular velocity and linear acceleration, stamped by header.stamp.
ImuSample decodeRosImu(const std::vector<std::uint8_t>& bytes, const std::string& where);

}  // namespace mcvio
