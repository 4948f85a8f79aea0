// ROS bags as `--dataset FILE.bag` meets them: the scan of any bytes, then every message read
// and decoded by its connection's type, as the dataset reader decodes the IMU and images.
#include "fuzz_support.hpp"
#include "mcvio/io/rosbag.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const auto path = mcvio::fuzz::inputFile(data, size, ".bag");
  mcvio::fuzz::expectOnlyMcvioErrors([&] {
    const auto bag = mcvio::RosBag::open(path);
    for (const auto& m : bag->messages()) {
      if (m.size > size * 64 + (1u << 20)) mcvio::fuzz::finding("a message far larger than the bag");
      const auto* c = bag->findConnection(m.connection);
      const std::string type = c ? c->type : "";
      mcvio::fuzz::expectOnlyMcvioErrors([&] {
        const auto bytes = bag->read(m);
        if (bytes.size() != m.size) mcvio::fuzz::finding("read() gave another size than the scan found");
        mcvio::RosImage im;
        if (type == "sensor_msgs/Imu")
          mcvio::decodeRosImu(bytes, "message");
        else if (type == "sensor_msgs/Image")
          im = mcvio::decodeRosImage(bytes, "message");
        else if (type == "sensor_msgs/CompressedImage")
          im = mcvio::decodeRosCompressedImage(bytes, "message");
        if (im.image.pixels.size() !=
            static_cast<std::size_t>(im.image.width) * static_cast<std::size_t>(im.image.height))
          mcvio::fuzz::finding("decoded image's size does not match its pixels");
        mcvio::rosMessageStamp(bag->read(m, 12), "message");
      });
    }
  });
  return 0;
}
