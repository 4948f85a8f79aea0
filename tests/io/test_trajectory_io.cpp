#include <gtest/gtest.h>

#include <limits>

#include "mcvio/core/error.hpp"
#include "mcvio/io/point_cloud_io.hpp"
#include "mcvio/io/trajectory_io.hpp"
#include "test_support.hpp"

using namespace mcvio;
namespace fs = std::filesystem;

namespace {

Trajectory helix(int n) {
  Trajectory t;
  for (int i = 0; i < n; ++i) {
    const double s = 0.1 * i;
    t.push_back({1403715273262142976LL + i * 50000000LL,
                 Pose(so3::expQuat(Vec3(0.1 * s, -0.2 * s, s)), Vec3(std::cos(s), std::sin(s), 0.1 * s))});
  }
  return t;
}

void expectSame(const Trajectory& a, const Trajectory& b, double tol, bool same_time = true) {
  ASSERT_EQ(a.size(), b.size());
  for (std::size_t i = 0; i < a.size(); ++i) {
    if (same_time) {
      EXPECT_EQ(a[i].t, b[i].t);
    }
    EXPECT_LT((a[i].pose.p() - b[i].pose.p()).norm(), tol);
    EXPECT_LT(quat::angularDistance(a[i].pose.q(), b[i].pose.q()), tol);
  }
}

}  // namespace

TEST(TrajectoryIo, TumRoundTripKeepsNanoseconds) {
  const auto dir = test::tempDir("traj_tum");
  const Trajectory t = helix(50);
  writeTum(dir / "t.tum", t);
  EXPECT_EQ(detectTrajectoryFormat(dir / "t.tum"), TrajectoryFormat::Tum);
  // 9 decimals of seconds keep the nanoseconds (within double rounding at 1.4e9 s: 0.2 us).
  const Trajectory back = readTrajectory(dir / "t.tum");
  ASSERT_EQ(back.size(), t.size());
  for (std::size_t i = 0; i < t.size(); ++i) EXPECT_LE(std::llabs(back[i].t - t[i].t), 256);
  expectSame(t, back, 1e-8, false);
  fs::remove_all(dir);
}

TEST(TrajectoryIo, KittiAndEurocRoundTrip) {
  const auto dir = test::tempDir("traj_kitti");
  const Trajectory t = helix(20);
  writeKitti(dir / "k.txt", t);
  EXPECT_EQ(detectTrajectoryFormat(dir / "k.txt"), TrajectoryFormat::Kitti);
  const Trajectory k = readTrajectory(dir / "k.txt");
  expectSame(t, k, 1e-8, false);
  EXPECT_EQ(k[3].t, 3 * kNanosPerSecond);  // KITTI poses are indexed
  std::vector<GroundTruthState> states;
  for (const auto& s : t) states.push_back({s.t, s.pose, Vec3(1, 2, 3), Vec3(0.1, 0.2, 0.3), Vec3(-1, -2, -3)});
  writeEurocGroundTruth(dir / "gt.csv", states);
  EXPECT_EQ(detectTrajectoryFormat(dir / "gt.csv"), TrajectoryFormat::EurocCsv);
  const auto gt = readEurocGroundTruth(dir / "gt.csv");
  ASSERT_EQ(gt.size(), states.size());
  EXPECT_EQ(gt[5].t, states[5].t);
  EXPECT_LT((gt[5].bias_accel - Vec3(-1, -2, -3)).norm(), 1e-9);
  expectSame(t, readTrajectory(dir / "gt.csv"), 1e-8);
  fs::remove_all(dir);
}

TEST(TrajectoryIo, VinsCsvWithTrailingComma) {
  const auto dir = test::tempDir("traj_vins");
  test::writeFile(dir / "vio.csv", "1403715273262142976,1,2,3,1,0,0,0,0.1,0.2,0.3,\n1403715273312143104,1,2,4,1,0,0,0,0,0,0,\n");
  const Trajectory t = readTrajectory(dir / "vio.csv");
  ASSERT_EQ(t.size(), 2u);
  EXPECT_EQ(t[1].t, 1403715273312143104LL);
  EXPECT_DOUBLE_EQ(t[1].pose.p().z(), 4.0);
  fs::remove_all(dir);
}

TEST(TrajectoryIo, ReadsPublishedFiles) {
  MCVIO_REQUIRE_SHARED(gt, "euroc/groundtruth/MH_01_easy.txt");
  const Trajectory t = readTrajectory(gt);
  EXPECT_GT(t.size(), 30000u);  // 200 Hz over ~180 s
  MCVIO_REQUIRE_SHARED(desk, "eval/tum_fr2_desk");
  for (const auto& e : fs::directory_iterator(desk)) {
    if (e.path().extension() != ".txt") continue;
    EXPECT_GT(readTrajectory(e.path()).size(), 100u) << e.path();
  }
  // fr2/desk's ground truth repeats one stamp (rows 10862-10863): both rows are kept.
  const Trajectory fr2 = readTrajectory(desk / "fr2_desk_groundtruth.txt");
  int repeats = 0;
  for (std::size_t i = 1; i < fr2.size(); ++i) repeats += fr2[i].t == fr2[i - 1].t;
  EXPECT_EQ(repeats, 1);
}

TEST(TrajectoryIo, ErrorsNameFileAndLine) {
  const auto dir = test::tempDir("traj_bad");
  test::writeFile(dir / "bad.tum", "# t x y z qx qy qz qw\n1.0 0 0 0 0 0 0 1\n2.0 0 0 0 0 0 1\n");
  try {
    readTrajectory(dir / "bad.tum", TrajectoryFormat::Tum);
    FAIL();
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("bad.tum:3"), std::string::npos) << e.what();
  }
  test::writeFile(dir / "q.tum", "1.0 0 0 0 0 0 0 2\n");
  EXPECT_THROW(readTrajectory(dir / "q.tum"), Error);
  test::writeFile(dir / "back.tum", "2.0 0 0 0 0 0 0 1\n1.0 0 0 0 0 0 0 1\n");
  EXPECT_THROW(readTrajectory(dir / "back.tum"), Error);
  EXPECT_THROW(readTrajectory(dir / "absent.tum"), Error);
  fs::remove_all(dir);
}

// Found by fuzz/fuzz_tables.cpp: a stamp past int64 nanoseconds (the year 2262) overflowed
// while it was scaled; now it is an error naming the line.
TEST(TrajectoryIo, AStampBeyondTheNanosecondRangeIsAnError) {
  const auto dir = test::tempDir("traj_range");
  for (const char* stamp : {"4444110500000", "9223372036.9", "-1e12"}) {
    test::writeFile(dir / "far.tum", std::string("1.0 0 0 0 0 0 0 1\n") + stamp + " 0 0 0 0 0 0 1\n");
    try {
      readTrajectory(dir / "far.tum", TrajectoryFormat::Tum);
      FAIL() << stamp;
    } catch (const Error& e) {
      EXPECT_NE(std::string(e.what()).find("far.tum:2"), std::string::npos) << e.what();
      EXPECT_NE(std::string(e.what()).find("beyond the range"), std::string::npos) << e.what();
    }
  }
  // The largest stamp that fits still reads exactly.
  test::writeFile(dir / "edge.tum", "9223372035.123456789 0 0 0 0 0 0 1\n");
  EXPECT_EQ(readTrajectory(dir / "edge.tum").at(0).t, 9223372035123456789LL);
  fs::remove_all(dir);
}

// Found by fuzz/fuzz_tables.cpp (a colour of 275 was cast to a byte); the rest of the same
// family by reading the reader again: what a PLY header or vertex claims is checked before use.
TEST(PointCloudIo, BadValuesAndCountsAreErrorsNamingTheVertex) {
  const auto dir = test::tempDir("ply_bad");
  const std::string head = "ply\nformat ascii 1.0\nelement vertex 2\nproperty float x\nproperty float y\nproperty float z\n";
  const std::string colour = "property uchar red\nproperty uchar green\nproperty uchar blue\nend_header\n";
  auto error = [&](const std::string& text) {
    test::writeFile(dir / "c.ply", text);
    try {
      readPly(dir / "c.ply");
    } catch (const Error& e) {
      return std::string(e.what());
    }
    return std::string("no error");
  };
  EXPECT_NE(error(head + colour + "0 0 0 1 2 3\n1 1 1 275 0 0\n").find("c.ply:12: colour 275"), std::string::npos);
  EXPECT_NE(error(head + colour + "0 0 0 1 2 3\n1 nan 1 0 0 0\n").find("c.ply:12: vertex line has fewer than 6 numbers"),
            std::string::npos);
  std::string binary = "ply\nformat binary_little_endian 1.0\nelement vertex 2\nproperty double x\nproperty double y\n"
                       "property double z\nend_header\n";
  const double xyz[6] = {0, 0, 0, 1, std::numeric_limits<double>::quiet_NaN(), 1};
  binary.append(reinterpret_cast<const char*>(xyz), sizeof xyz);
  EXPECT_NE(error(binary).find("c.ply: vertex 1: property 'y' is not a finite number"), std::string::npos) << error(binary);
  EXPECT_NE(error("ply\nformat ascii 1.0\nelement vertex many\n").find("c.ply:3: element line needs"), std::string::npos);
  // A binary header claiming more vertices than the file holds: refused before anything is
  // allocated for them.
  EXPECT_NE(error("ply\nformat binary_little_endian 1.0\nelement vertex 1000000000000\nproperty double x\n"
                  "property double y\nproperty double z\nend_header\n" + std::string(48, '\0'))
                .find("lists 1000000000000 vertices of 24 bytes, the file holds 48 bytes"),
            std::string::npos);
  // Colours written by mcvio itself still read back (the round trip below), and 0..255 in
  // an ASCII file as floats too.
  test::writeFile(dir / "ok.ply", head + colour + "0 0 0 0 127.0 255\n1 1 1 3 2 1\n");
  const PointCloud ok = readPly(dir / "ok.ply");
  ASSERT_EQ(ok.colors.size(), 2u);
  EXPECT_EQ(ok.colors[0], (std::array<std::uint8_t, 3>{0, 127, 255}));
  fs::remove_all(dir);
}

TEST(PointCloudIo, PlyRoundTripAsciiAndBinary) {
  const auto dir = test::tempDir("ply");
  PointCloud c;
  for (int i = 0; i < 100; ++i) {
    c.points.emplace_back(0.1 * i, -0.2 * i, std::sin(i));
    c.colors.push_back({std::uint8_t(i), std::uint8_t(2 * i), 7});
    c.times.push_back(1600000000.0 + 0.05 * i);  // a landmark's host time, seconds since the epoch
  }
  for (bool ascii : {true, false}) {
    const fs::path p = dir / (ascii ? "a.ply" : "b.ply");
    writePly(p, c, ascii);
    const PointCloud r = readPly(p);
    ASSERT_EQ(r.points.size(), c.points.size());
    ASSERT_EQ(r.colors.size(), c.colors.size());
    ASSERT_EQ(r.times.size(), c.times.size());
    for (std::size_t i = 0; i < c.points.size(); ++i) {
      EXPECT_LE((r.points[i] - c.points[i]).norm(), ascii ? 1e-8 : 0.0);  // binary is exact
      EXPECT_EQ(r.colors[i], c.colors[i]);
      EXPECT_EQ(r.times[i], c.times[i]);  // 17 significant digits round-trip a double
    }
  }
  // A binary file cut short is reported, not padded.
  fs::resize_file(dir / "b.ply", fs::file_size(dir / "b.ply") - 10);
  try {
    readPly(dir / "b.ply");
    FAIL();
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("truncated"), std::string::npos) << e.what();
  }
  test::writeFile(dir / "x.ply", "not a ply\n");
  EXPECT_THROW(readPly(dir / "x.ply"), Error);
  fs::remove_all(dir);
}
