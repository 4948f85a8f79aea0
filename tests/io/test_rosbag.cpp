// The ROS bag reader against bags written by ROS's own rosbag library
// (tests/data/rosbag/make_fixtures.py, whose docstring gives every value's formula).
#include <gtest/gtest.h>

#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>

#include <fmt/format.h>
#include <cstring>

#include <fstream>
#include <functional>
#include <map>

#include "mcvio/core/error.hpp"
#include "mcvio/io/config.hpp"
#include "mcvio/io/euroc_reader.hpp"
#include "mcvio/io/image_io.hpp"
#include "mcvio/io/rosbag.hpp"
#include "test_support.hpp"

using namespace mcvio;
namespace fs = std::filesystem;

namespace {

constexpr Timestamp kT0 = 1403715273262142976LL;
constexpr int kW = 24, kH = 16, kFrames = 6;

fs::path fixture(const std::string& name) {
  return test::testData("rosbag/" + name);
}

std::string errorOf(const std::function<void()>& f) {
  try {
    f();
  } catch (const Error& e) {
    return e.what();
  }
  return "";
}

// The messages on `topic`, in recorded order.
std::vector<RosBag::Message> on(const RosBag& bag, const std::string& topic) {
  const auto ids = bag.connectionsOn(topic);
  std::vector<RosBag::Message> out;
  for (const auto& m : bag.messages())
    if (std::find(ids.begin(), ids.end(), m.connection) != ids.end()) out.push_back(m);
  return out;
}

int cam0Pixel(int x, int y, int k) {
  return (3 * x + 5 * y + 7 * k) % 256;
}

// A config whose cameras read the fixtures' topics.
Config bagConfig(const std::vector<std::string>& topics) {
  Config c;
  for (std::size_t i = 0; i < topics.size(); ++i) {
    CameraConfig cam;
    cam.name = "cam" + std::to_string(i);
    cam.model = CameraModelType::PinholeRadtan;
    cam.intrinsics = {20, 20, 12, 8};
    cam.distortion = {0, 0, 0, 0};
    cam.width = kW;
    cam.height = kH;
    cam.topic = topics[i];
    cam.folder = cam.name;
    c.cameras.push_back(cam);
  }
  c.imu.gyro_noise_density = 1e-4;
  c.imu.accel_noise_density = 1e-3;
  c.imu.gyro_random_walk = 1e-5;
  c.imu.accel_random_walk = 1e-4;
  c.source = "test config";
  return c;
}

}  // namespace

TEST(RosBag, ReadsRosbagsOwnBagConnectionsAndMessages) {
  const auto bag = RosBag::open(fixture("plain.bag"));
  EXPECT_TRUE(bag->warnings().empty());
  std::map<std::string, std::string> types;
  for (const auto& c : bag->connections()) types[c.topic] = c.type;
  EXPECT_EQ(types["/cam0/image_raw"], "sensor_msgs/Image");
  EXPECT_EQ(types["/cam2/compressed"], "sensor_msgs/CompressedImage");
  EXPECT_EQ(types["/imu0"], "sensor_msgs/Imu");
  EXPECT_EQ(types["/chatter"], "std_msgs/String");
  EXPECT_EQ(on(*bag, "/imu0").size(), 101u);
  for (const char* t : {"/cam0/image_raw", "/cam1/image_raw", "/cam2/compressed", "/cam3/image_raw", "/chatter"})
    EXPECT_EQ(on(*bag, t).size(), static_cast<std::size_t>(kFrames)) << t;
  // Recorded in time order, 2 ms after the stamp (the fixture's recorder latency).
  const auto cam0 = on(*bag, "/cam0/image_raw");
  for (int k = 0; k < kFrames; ++k) EXPECT_EQ(cam0[k].record_time, kT0 + k * 50000000LL + 2000000LL);
}

TEST(RosBag, DecodesImagesOfEveryEncodingToTheFixturesPixels) {
  const auto bag = RosBag::open(fixture("plain.bag"));
  const auto cam0 = on(*bag, "/cam0/image_raw"), cam1 = on(*bag, "/cam1/image_raw");
  const auto cam2 = on(*bag, "/cam2/compressed"), cam3 = on(*bag, "/cam3/image_raw");
  for (int k = 0; k < kFrames; ++k) {
    const RosImage mono = decodeRosImage(bag->read(cam0[k]), "cam0");
    const RosImage png = decodeRosCompressedImage(bag->read(cam2[k]), "cam2");
    const RosImage mono16 = decodeRosImage(bag->read(cam3[k]), "cam3");
    const RosImage bgr = decodeRosImage(bag->read(cam1[k]), "cam1");
    EXPECT_EQ(mono.stamp, kT0 + k * 50000000LL);
    EXPECT_EQ(bgr.stamp, kT0 + k * 50000000LL + 500000);
    EXPECT_EQ(png.stamp, mono.stamp);
    EXPECT_EQ(rosMessageStamp(bag->read(cam0[k], 12), "cam0"), mono.stamp);
    EXPECT_EQ(rosMessageStamp(cam0[k], "cam0"), mono.stamp);  // from the head the scan kept
    // The colour image's grey against OpenCV's conversion (BT.601 in 14-bit fixed point, where
    // ours is 8-bit: the two round apart by at most one grey level).
    cv::Mat colour(kH, kW, CV_8UC3), grey;
    for (int y = 0; y < kH; ++y)
      for (int x = 0; x < kW; ++x)
        colour.at<cv::Vec3b>(y, x) = cv::Vec3b((11 * x + k) % 256, (13 * y + 2 * k) % 256, (17 * x + 19 * y) % 256);
    cv::cvtColor(colour, grey, cv::COLOR_BGR2GRAY);
    ASSERT_EQ(mono.image.width, kW);
    ASSERT_EQ(mono.image.height, kH);
    ASSERT_EQ(bgr.image.width, kW);
    int worst = 0;
    for (int y = 0; y < kH; ++y)
      for (int x = 0; x < kW; ++x) {
        ASSERT_EQ(mono.image.at(x, y), cam0Pixel(x, y, k)) << x << "," << y;
        ASSERT_EQ(png.image.at(x, y), (cam0Pixel(x, y, k) + 1) % 256);
        ASSERT_EQ(mono16.image.at(x, y), cam0Pixel(x, y, k));  // the high byte of 256 v + 7
        worst = std::max(worst, std::abs(int(bgr.image.at(x, y)) - int(grey.at<std::uint8_t>(y, x))));
      }
    EXPECT_LE(worst, 1) << "frame " << k;
  }
}

TEST(RosBag, DecodesImuSamplesExactly) {
  const auto bag = RosBag::open(fixture("plain.bag"));
  const auto imu = on(*bag, "/imu0");
  for (int n = 0; n < static_cast<int>(imu.size()); ++n) {
    const int i = n - 20;
    const ImuSample s = decodeRosImu(bag->read(imu[n]), "imu");
    EXPECT_EQ(s.t, kT0 + i * 5000000LL);
    // float64 on both sides: the same double the writer computed.
    EXPECT_EQ(s.gyro, Vec3(0.01 * i, -0.02, 0.03 + 1e-4 * i));
    EXPECT_EQ(s.accel, Vec3(0.1, 9.81, -0.2 + 1e-3 * i));
  }
}

TEST(RosBag, CompressedChunksGiveTheSameMessages) {
  const auto plain = RosBag::open(fixture("plain.bag"));
  for (const char* name : {"bz2.bag", "lz4.bag"}) {
    const auto bag = RosBag::open(fixture(name));
    EXPECT_TRUE(bag->warnings().empty()) << name;
    ASSERT_EQ(bag->messages().size(), plain->messages().size()) << name;
    for (std::size_t i = 0; i < bag->messages().size(); ++i) {
      const auto& a = bag->messages()[i];
      const auto& b = plain->messages()[i];
      ASSERT_EQ(a.record_time, b.record_time);
      ASSERT_EQ(bag->connection(a.connection).topic, plain->connection(b.connection).topic);
      ASSERT_EQ(bag->read(a), plain->read(b)) << name << " message " << i;
      ASSERT_EQ(a.head, b.head);
    }
  }
}

TEST(RosBag, ACutOffRecordingKeepsTheMessagesBeforeTheCut) {
  const std::string bytes = test::readFile(fixture("plain.bag"));
  const auto full = RosBag::open(fixture("plain.bag"));
  const fs::path dir = test::tempDir("rosbag_cut");
  // Where the chunks end and the index (connections, chunk infos) begins: the bag header's
  // index_pos, the first field after its op.
  std::uint64_t index_pos = 0;
  const auto at = bytes.find("index_pos=");
  ASSERT_NE(at, std::string::npos);
  std::memcpy(&index_pos, bytes.data() + at + 10, 8);
  ASSERT_GT(index_pos, 0.8 * static_cast<double>(bytes.size()));
  for (const double part : {0.3, 0.6, 0.9 * static_cast<double>(index_pos) / static_cast<double>(bytes.size())}) {
    const fs::path cut = dir / "cut.bag";
    const auto n = static_cast<std::size_t>(part * static_cast<double>(bytes.size()));
    std::ofstream(cut, std::ios::binary).write(bytes.data(), static_cast<std::streamsize>(n));
    const auto bag = RosBag::open(cut);
    ASSERT_EQ(bag->warnings().size(), 1u) << part;
    EXPECT_NE(bag->warnings()[0].find("cut off"), std::string::npos) << bag->warnings()[0];
    EXPECT_NE(bag->warnings()[0].find(cut.string()), std::string::npos) << bag->warnings()[0];
    // Every whole message before the cut, each the same as in the whole bag.
    ASSERT_GT(bag->messages().size(), 0u);
    ASSERT_LT(bag->messages().size(), full->messages().size());
    EXPECT_GT(bag->messages().size(),
              static_cast<std::size_t>((part - 0.12) * static_cast<double>(full->messages().size())))
        << part;
    for (std::size_t i = 0; i < bag->messages().size(); ++i)
      ASSERT_EQ(bag->read(bag->messages()[i]), full->read(full->messages()[i]));
  }
  // A compressed chunk cut off is lost whole (its records cannot be told apart without the end of
  // its stream); the chunks before it are read. A dataset opened from the cut bag keeps them.
  const std::string lz4 = test::readFile(fixture("lz4.bag"));
  const fs::path cut_lz4 = dir / "cut_lz4.bag";
  std::ofstream(cut_lz4, std::ios::binary).write(lz4.data(), static_cast<std::streamsize>(lz4.size() / 2));
  const auto half = RosBag::open(cut_lz4);
  ASSERT_EQ(half->warnings().size(), 1u);
  EXPECT_NE(half->warnings()[0].find("the file ends inside a compressed chunk"), std::string::npos)
      << half->warnings()[0];
  ASSERT_GT(half->messages().size(), full->messages().size() / 3);
  ASSERT_LT(half->messages().size(), full->messages().size());
  for (std::size_t i = 0; i < half->messages().size(); ++i)
    ASSERT_EQ(half->read(half->messages()[i]), full->read(full->messages()[i]));
  const EurocDataset ds = EurocDataset::open(cut_lz4, bagConfig({""}));
  EXPECT_GE(ds.frames().size(), 2u);
  EXPECT_LT(ds.frames().size(), static_cast<std::size_t>(kFrames));
  EXPECT_EQ(ds.warnings().size(), 1u);
  // Cut inside the index: every message is there, the warning still says where it ends.
  const fs::path cut = dir / "cut_index.bag";
  std::ofstream(cut, std::ios::binary).write(bytes.data(), static_cast<std::streamsize>(bytes.size() - 20));
  const auto bag = RosBag::open(cut);
  EXPECT_EQ(bag->messages().size(), full->messages().size());
  ASSERT_EQ(bag->warnings().size(), 1u);
  EXPECT_NE(bag->warnings()[0].find("cut off"), std::string::npos) << bag->warnings()[0];
}

TEST(RosBag, ADamagedChunkLosesOnlyItsOwnMessages) {
  const auto full = RosBag::open(fixture("plain.bag"));
  const fs::path dir = test::tempDir("rosbag_damaged");
  // A message record's header length inside the second chunk made huge: the rest of that chunk
  // cannot be found, the chunks after it are read. python's rosbag writes a message header's
  // fields op, conn, time; the record begins 4 bytes before its first field's length.
  std::string plain = test::readFile(fixture("plain.bag"));
  const std::string op_message("\x04\x00\x00\x00op=\x02", 8);
  const auto first_chunk = plain.find("compression=none");
  const auto second_chunk = plain.find("compression=none", first_chunk + 1);
  ASSERT_NE(second_chunk, std::string::npos);
  const auto record = plain.find(op_message, second_chunk) - 4;
  const std::uint32_t huge = 0x7fffffff;
  std::memcpy(plain.data() + record, &huge, 4);
  std::ofstream(dir / "damaged.bag", std::ios::binary).write(plain.data(), static_cast<std::streamsize>(plain.size()));
  const auto bag = RosBag::open(dir / "damaged.bag");
  ASSERT_EQ(bag->warnings().size(), 1u);
  EXPECT_NE(bag->warnings()[0].find("a damaged record"), std::string::npos) << bag->warnings()[0];
  EXPECT_NE(bag->warnings()[0].find("the chunks after it are read"), std::string::npos) << bag->warnings()[0];
  EXPECT_LT(bag->messages().size(), full->messages().size());
  EXPECT_GT(bag->messages().size(), full->messages().size() - 20);  // chunks of ~2 kB hold a few messages
  // Every message read is one of the whole bag's, the same bytes.
  std::size_t j = 0;
  for (const auto& m : bag->messages()) {
    auto same = [&](const RosBag::Message& f) {
      return f.record_time == m.record_time &&
             full->connection(f.connection).topic == bag->connection(m.connection).topic;
    };
    while (j < full->messages().size() && !same(full->messages()[j])) ++j;
    ASSERT_LT(j, full->messages().size());
    EXPECT_EQ(bag->read(m), full->read(full->messages()[j]));
  }
  EXPECT_EQ(bag->messages().back().record_time, full->messages().back().record_time);

  // A bz2 chunk whose stream is corrupt (its CRC fails) is skipped; the others are read.
  std::string bz2 = test::readFile(fixture("bz2.bag"));
  const auto stream = bz2.find("BZh", bz2.find("compression=bz2"));
  ASSERT_NE(stream, std::string::npos);
  bz2[stream + 40] = static_cast<char>(bz2[stream + 40] ^ 0x55);
  std::ofstream(dir / "corrupt.bag", std::ios::binary).write(bz2.data(), static_cast<std::streamsize>(bz2.size()));
  const auto corrupt = RosBag::open(dir / "corrupt.bag");
  ASSERT_EQ(corrupt->warnings().size(), 1u);
  EXPECT_NE(corrupt->warnings()[0].find("bz2 data does not decompress"), std::string::npos) << corrupt->warnings()[0];
  EXPECT_LT(corrupt->messages().size(), full->messages().size());
  EXPECT_GT(corrupt->messages().size(), full->messages().size() - 20);
  EXPECT_EQ(corrupt->messages().back().record_time, full->messages().back().record_time);
  // The lost chunk was the first: it held the connections' records, which the index at the
  // end repeats. The dataset still has the IMU samples and images of every later chunk.
  const EurocDataset ds = EurocDataset::open(dir / "corrupt.bag", bagConfig({""}));
  EXPECT_GT(ds.imu().size(), 101u - 20u);
  EXPECT_LT(ds.imu().size(), 101u);
  EXPECT_GE(ds.frames().size(), static_cast<std::size_t>(kFrames - 1));
  for (std::size_t i = 1; i < ds.imu().size(); ++i) ASSERT_GT(ds.imu()[i].t, ds.imu()[i - 1].t);
}

TEST(RosBag, WhatIsNotABagIsNamed) {
  const fs::path dir = test::tempDir("rosbag_bad");
  test::writeFile(dir / "text.bag", "hello, world\n");
  test::writeFile(dir / "old.bag", "#ROSBAG V1.2\nrest");
  test::writeFile(dir / "empty.bag", "");
  EXPECT_NE(errorOf([&] { RosBag::open(dir / "text.bag"); }).find("text.bag: not a ROS bag"), std::string::npos);
  EXPECT_NE(errorOf([&] { RosBag::open(dir / "old.bag"); }).find("format 1.2"), std::string::npos);
  EXPECT_NE(errorOf([&] { RosBag::open(dir / "empty.bag"); }).find("empty.bag: not a ROS bag"), std::string::npos);
  EXPECT_NE(errorOf([&] { RosBag::open(dir / "absent.bag"); }).find("absent.bag: bag file not found"),
            std::string::npos);
  // The magic line and then garbage: the first record is not the bag header.
  test::writeFile(dir / "garbage.bag", std::string("#ROSBAG V2.0\n") + std::string(64, '\x07'));
  EXPECT_NE(errorOf([&] { RosBag::open(dir / "garbage.bag"); }).find("garbage.bag"), std::string::npos);
}

TEST(RosBag, DamagedMessagesAreRefusedWithTheirName) {
  const auto bag = RosBag::open(fixture("plain.bag"));
  auto bytes = bag->read(on(*bag, "/cam0/image_raw")[0]);
  // Cut inside the pixels.
  auto cut = bytes;
  cut.resize(bytes.size() - 10);
  EXPECT_NE(errorOf([&] { decodeRosImage(cut, "img"); }).find("img: the message ends after"), std::string::npos);
  // A wider image than its pixels: the layout after the header is height, width.
  auto wide = bytes;
  const std::size_t header = 4 + 8 + 4 + 4;  // seq, stamp, frame_id "cam0"
  const std::uint32_t width = 4000;
  std::memcpy(wide.data() + header + 4, &width, 4);
  EXPECT_NE(errorOf([&] { decodeRosImage(wide, "img"); }).find("step 24 is shorter than a row"), std::string::npos);
  // An encoding we do not read.
  auto bayer = bytes;
  std::memcpy(bayer.data() + header + 8 + 4, "bay", 3);  // "mono8" -> "bayo8"
  EXPECT_NE(errorOf([&] { decodeRosImage(bayer, "img"); }).find("encoding 'bayo8' is not read"), std::string::npos);
  // Nanoseconds beyond a second.
  auto late = bytes;
  const std::uint32_t nsec = 1500000000u;
  std::memcpy(late.data() + 8, &nsec, 4);
  EXPECT_NE(errorOf([&] { decodeRosImage(late, "img"); }).find("1500000000 nanoseconds"), std::string::npos);
  auto short_imu = bag->read(on(*bag, "/imu0")[0]);
  short_imu.resize(short_imu.size() - 8);  // without the last covariance entry
  EXPECT_NE(errorOf([&] { decodeRosImu(short_imu, "imu"); }).find("imu: the message ends after"), std::string::npos);
}

TEST(RosBagDataset, ABagGivesTheStreamItsFolderWouldGive) {
  const Config cfg = bagConfig({"/cam0/image_raw", "/cam1/image_raw"});
  const EurocDataset bag = EurocDataset::open(fixture("plain.bag"), cfg);
  EXPECT_FALSE(bag.hasGroundTruth());
  EXPECT_TRUE(bag.warnings().empty()) << bag.warnings()[0];

  // The same data as an EuRoC folder.
  const fs::path dir = test::tempDir("rosbag_folder");
  const auto raw = RosBag::open(fixture("plain.bag"));
  std::string imu = "#timestamp [ns],w_x,w_y,w_z,a_x,a_y,a_z\n";
  for (const auto& m : on(*raw, "/imu0")) {
    const ImuSample s = decodeRosImu(raw->read(m), "imu");
    imu += fmt::format("{},{:.17g},{:.17g},{:.17g},{:.17g},{:.17g},{:.17g}\n", s.t, s.gyro.x(), s.gyro.y(), s.gyro.z(),
                       s.accel.x(), s.accel.y(), s.accel.z());
  }
  test::writeFile(dir / "mav0/imu0/data.csv", imu);
  for (int c = 0; c < 2; ++c) {
    std::string csv = "#timestamp [ns],filename\n";
    for (const auto& m : on(*raw, "/cam" + std::to_string(c) + "/image_raw")) {
      const RosImage im = decodeRosImage(raw->read(m), "img");
      csv += fmt::format("{},{}.png\n", im.stamp, im.stamp);
      writePng(dir / fmt::format("mav0/cam{}/data/{}.png", c, im.stamp), im.image);
    }
    test::writeFile(dir / fmt::format("mav0/cam{}/data.csv", c), csv);
  }
  const EurocDataset folder = EurocDataset::open(dir, cfg);

  ASSERT_EQ(bag.imu().size(), folder.imu().size());
  for (std::size_t i = 0; i < bag.imu().size(); ++i) {
    EXPECT_EQ(bag.imu()[i].t, folder.imu()[i].t);
    EXPECT_EQ(bag.imu()[i].gyro, folder.imu()[i].gyro);
    EXPECT_EQ(bag.imu()[i].accel, folder.imu()[i].accel);
  }
  ASSERT_EQ(bag.frames().size(), static_cast<std::size_t>(kFrames));  // cam1's 0.5 ms within the tolerance
  ASSERT_EQ(folder.frames().size(), bag.frames().size());
  for (std::size_t f = 0; f < bag.frames().size(); ++f) {
    EXPECT_EQ(bag.frames()[f].t, folder.frames()[f].t);
    for (int c = 0; c < 2; ++c) {
      const auto& a = bag.frames()[f].images[c];
      const auto& b = folder.frames()[f].images[c];
      ASSERT_TRUE(a && b);
      EXPECT_EQ(a->t, b->t);
      EXPECT_EQ(a->image.get()->pixels, b->image.get()->pixels);
      EXPECT_NE(a->image.source().find("topic /cam" + std::to_string(c) + "/image_raw, image stamped t="),
                std::string::npos)
          << a->image.source();
    }
  }
  EXPECT_EQ(bag.events().size(), folder.events().size());
}

TEST(RosBagDataset, TopicsDefaultToEurocsAndAWrongOneListsTheBagsTopics) {
  // Not set: /cam0/image_raw and /imu0, EuRoC's names.
  const EurocDataset ds = EurocDataset::open(fixture("lz4.bag"), bagConfig({""}));
  EXPECT_EQ(ds.frames().size(), static_cast<std::size_t>(kFrames));
  EXPECT_EQ(ds.imu().size(), 101u);

  const std::string missing = errorOf([] { EurocDataset::open(fixture("plain.bag"), bagConfig({"/left/image_raw"})); });
  EXPECT_NE(missing.find("no topic '/left/image_raw' (cameras[0].topic)"), std::string::npos) << missing;
  EXPECT_NE(missing.find("/cam0/image_raw, /cam1/image_raw, /cam2/compressed, /cam3/image_raw"), std::string::npos)
      << missing;
  const std::string wrong_type = errorOf([] { EurocDataset::open(fixture("plain.bag"), bagConfig({"/chatter"})); });
  EXPECT_NE(wrong_type.find("topic '/chatter' (cameras[0].topic) carries std_msgs/String"), std::string::npos)
      << wrong_type;
  Config no_imu = bagConfig({""});
  no_imu.imu.topic = "/imu1";
  const std::string imu = errorOf([&] { EurocDataset::open(fixture("plain.bag"), no_imu); });
  EXPECT_NE(imu.find("no topic '/imu1' (imu.topic); the bag's sensor_msgs/Imu topics: /imu0"), std::string::npos)
      << imu;
  // A compressed topic is a camera like any other; the image it carries is checked against
  // the calibration when decoded.
  const EurocDataset png = EurocDataset::open(fixture("bz2.bag"), bagConfig({"/cam2/compressed"}));
  EXPECT_EQ(decodeCalibratedImage(*png.frames()[2].images[0], png.config().cameras[0])->at(3, 4),
            (cam0Pixel(3, 4, 2) + 1) % 256);
}

TEST(RosBagDataset, GroundTruthComesFromTheFileNamed) {
  const fs::path dir = test::tempDir("rosbag_gt");
  std::string csv = "#timestamp,p_x,p_y,p_z,q_w,q_x,q_y,q_z,v_x,v_y,v_z,bw_x,bw_y,bw_z,ba_x,ba_y,ba_z\n";
  for (int i = 0; i < 3; ++i)
    csv += fmt::format("{},{},0,1,1,0,0,0,0.5,0,0,0,0,0,0,0,0\n", kT0 + i * 5000000LL, 0.0025 * i);
  test::writeFile(dir / "gt.csv", csv);
  EXPECT_FALSE(EurocDataset::open(fixture("plain.bag"), bagConfig({""})).hasGroundTruth());
  EurocReaderOptions ro;
  ro.groundtruth = dir / "gt.csv";
  const EurocDataset ds = EurocDataset::open(fixture("plain.bag"), bagConfig({""}), ro);
  ASSERT_EQ(ds.groundTruth().size(), 3u);
  EXPECT_EQ(ds.groundTruth()[2].t, kT0 + 10000000LL);
  EXPECT_DOUBLE_EQ(ds.groundTruth()[2].T_world_body.p().x(), 0.005);
  ro.groundtruth = dir / "absent.csv";
  EXPECT_NE(errorOf([&] { EurocDataset::open(fixture("plain.bag"), bagConfig({""}), ro); }).find("absent.csv"),
            std::string::npos);
}

TEST(RosBagDataset, ImuStampsGoingBackwardsAreNamed) {
  const std::string e = errorOf([] { EurocDataset::open(fixture("imu_backwards.bag"), bagConfig({""})); });
  EXPECT_NE(e.find("imu_backwards.bag, topic /imu0, message recorded at t="), std::string::npos) << e;
  EXPECT_NE(e.find("IMU timestamp 1403715273.277142977 s is not after the previous sample's 1403715273.282142976 s"),
            std::string::npos)
      << e;
}
