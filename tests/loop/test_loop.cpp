// Loop closure: the gravity-turned descriptor, the four-degree-of-freedom pose from points,
// the pose graph, and the loop closer on a rig that drives a course twice with a drifting
// odometry.
#include <gtest/gtest.h>

#include <cmath>
#include <random>

#include "mcvio/loop/absolute_pose.hpp"
#include "mcvio/loop/descriptor.hpp"
#include "mcvio/loop/loop_closer.hpp"
#include "mcvio/loop/pose_graph.hpp"

namespace mcvio {
namespace {

Mat3 rotZ(double psi) {
  return Eigen::AngleAxisd(psi, Vec3::UnitZ()).toRotationMatrix();
}

// Value noise: random grey levels on an 6-px lattice, bilinear between them, so the texture
// has structure at the pattern's scale and no two places alike.
ImageU8 texture(int w, int h, unsigned seed) {
  std::mt19937 rng(seed);
  std::uniform_int_distribution<int> grey(0, 255);
  const int cell = 6, gw = w / cell + 2, gh = h / cell + 2;
  std::vector<double> g(static_cast<std::size_t>(gw * gh));
  for (auto& v : g) v = grey(rng);
  ImageU8 im(w, h);
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x) {
      const double fx = x / double(cell), fy = y / double(cell);
      const int ix = static_cast<int>(fx), iy = static_cast<int>(fy);
      const double ax = fx - ix, ay = fy - iy;
      auto G = [&](int i, int j) { return g[static_cast<std::size_t>(j * gw + i)]; };
      im.at(x, y) = static_cast<std::uint8_t>((1 - ay) * ((1 - ax) * G(ix, iy) + ax * G(ix + 1, iy)) +
                                              ay * ((1 - ax) * G(ix, iy + 1) + ax * G(ix + 1, iy + 1)));
    }
  return im;
}

// The image turned by theta about (cx, cy), bilinear: content at v from the centre moves to R v.
ImageU8 turned(const ImageU8& src, double theta, double cx, double cy) {
  ImageU8 out(src.width, src.height, 0);
  const double c = std::cos(theta), s = std::sin(theta);
  for (int y = 0; y < src.height; ++y)
    for (int x = 0; x < src.width; ++x) {
      const double dx = x - cx, dy = y - cy;
      const double sx = cx + c * dx + s * dy, sy = cy - s * dx + c * dy;  // R^T v
      const int ix = static_cast<int>(std::floor(sx)), iy = static_cast<int>(std::floor(sy));
      if (ix < 0 || iy < 0 || ix + 1 >= src.width || iy + 1 >= src.height) continue;
      const double ax = sx - ix, ay = sy - iy;
      out.at(x, y) =
          static_cast<std::uint8_t>(std::lround((1 - ay) * ((1 - ax) * src.at(ix, iy) + ax * src.at(ix + 1, iy)) +
                                                ay * ((1 - ax) * src.at(ix, iy + 1) + ax * src.at(ix + 1, iy + 1))));
    }
  return out;
}

TEST(LoopDescriptor, TurnedWithGravityAViewRolledBy50DegreesDescribesTheSameCorner) {
  const ImageU8 im = texture(200, 200, 3);
  const double theta = 50 * M_PI / 180;
  const ImageU8 rolled = turned(im, theta, 100, 100);
  const Vec2 centre(100, 100);
  const Vec2 down(0, 1), down_rolled(-std::sin(theta), std::cos(theta));  // R (0, 1)
  const auto a = describe(im, centre, down);
  const auto b = describe(rolled, centre, down_rolled);
  const auto b_unturned = describe(rolled, centre, down);
  const auto other = describe(im, Vec2(60, 140), down);
  ASSERT_TRUE(a && b && b_unturned && other);
  // Bilinear resampling moves a 5 x 5 mean by a grey level or two, and a comparison flips
  // only where its two means were that close: a few per cent of the 256 bits. Unrelated
  // patches differ in about half (128 +- 8 for independent bits).
  EXPECT_LT(hamming(*a, *b), 30);
  EXPECT_GT(hamming(*a, *b_unturned), 80) << "the pattern must turn with gravity";
  EXPECT_GT(hamming(*a, *other), 96);
  EXPECT_EQ(hamming(*a, *a), 0);
}

TEST(LoopDescriptor, NoDescriptorWhereThePatternLeavesTheImageOrDownIsNotAUnitVector) {
  const ImageU8 im = texture(100, 80, 5);
  EXPECT_TRUE(describe(im, Vec2(kDescriptorRadiusPx, kDescriptorRadiusPx), Vec2(0, 1)));
  EXPECT_FALSE(describe(im, Vec2(kDescriptorRadiusPx - 1, 40), Vec2(0, 1)));
  EXPECT_FALSE(describe(im, Vec2(50, 80 - kDescriptorRadiusPx), Vec2(0, 1)));
  EXPECT_FALSE(describe(im, Vec2(50, 40), Vec2(0, 2)));
  EXPECT_FALSE(describe(im, Vec2(std::nan(""), 40), Vec2(0, 1)));
}

// A front camera and a back camera whose bearings reach 100 degrees off its axis (a fisheye:
// z < 0 for some), body z up.
std::vector<Pose> twoCameraRig() {
  const Mat3 R_front = (Mat3() << 0, 0, 1, -1, 0, 0, 0, -1, 0).finished();  // camera z along body x
  const Mat3 R_back = rotZ(M_PI) * R_front;
  return {Pose(R_front, Vec3(0.1, 0, 0)), Pose(R_back, Vec3(-0.1, 0, 0.02))};
}

std::vector<PointBearing> viewsOf(const Pose& T_world_body, const std::vector<Pose>& rig, int n, std::mt19937& rng) {
  std::uniform_real_distribution<double> u(-1, 1);
  std::vector<PointBearing> out;
  while (static_cast<int>(out.size()) < n) {
    const int slot = static_cast<int>(out.size() % rig.size());
    Vec3 dir(u(rng), u(rng), u(rng));
    if (dir.norm() > 1 || dir.norm() < 0.2) continue;
    dir.normalize();
    if (slot == 1 && dir.z() > -0.17) continue;  // the back camera: up to 100 deg off its axis
    if (slot == 0 && dir.z() < 0.2) continue;
    const double depth = 2 + 6 * (u(rng) + 1) / 2;
    const Vec3 p_cam = dir * depth;
    const Pose T_world_cam = T_world_body * rig[static_cast<std::size_t>(slot)];
    out.push_back({T_world_cam * p_cam, dir, slot});
  }
  return out;
}

TEST(LoopAbsolutePose, RecoversTheHeadingAndPositionAmongOutliersWithBearingsBehindTheImagePlane) {
  std::mt19937 rng(11);
  const auto rig = twoCameraRig();
  const Mat3 tilt = Eigen::AngleAxisd(0.1, Vec3::UnitX()).toRotationMatrix() *
                    Eigen::AngleAxisd(-0.05, Vec3::UnitY()).toRotationMatrix();
  const Pose truth(rotZ(0.6) * tilt, Vec3(3, -2, 1.5));
  auto cs = viewsOf(truth, rig, 60, rng);
  int behind = 0;
  for (const auto& c : cs) behind += c.bearing.z() < 0;
  ASSERT_GT(behind, 5);
  // 40 % outliers: points moved anywhere within 5 m.
  std::uniform_real_distribution<double> u(-5, 5);
  std::vector<bool> outlier(cs.size(), false);
  for (std::size_t i = 0; i < cs.size(); i += 5) {
    cs[i].p_world += Vec3(u(rng), u(rng), u(rng));
    outlier[i] = true;
    if (i + 2 < cs.size()) {
      cs[i + 2].p_world += Vec3(u(rng), u(rng), u(rng));
      outlier[i + 2] = true;
    }
  }
  // The odometry's attitude: the right roll and pitch, the heading 25 degrees off (drift).
  const Quat attitude(rotZ(0.6 - 0.44) * tilt);
  AbsolutePoseOptions o;
  const auto r = solveAbsolutePose4Dof(cs, rig, attitude, o);
  ASSERT_TRUE(r);
  EXPECT_LT((r->T_world_body.p() - truth.p()).norm(), 1e-6);
  EXPECT_LT(quat::angularDistance(r->T_world_body.q(), truth.q()), 1e-7);
  for (std::size_t i = 0; i < cs.size(); ++i) {
    if (!outlier[i]) {
      EXPECT_TRUE(r->inlier[i]) << i;
    }
  }
  int flagged = 0;
  for (std::size_t i = 0; i < cs.size(); ++i) flagged += outlier[i] && r->inlier[i];
  EXPECT_LE(flagged, 1);  // a point moved along its own ray stays consistent
}

TEST(LoopAbsolutePose, WithNoiseTheErrorIsThatOfTheBearings) {
  std::mt19937 rng(12);
  const auto rig = twoCameraRig();
  const Pose truth(rotZ(-1.2), Vec3(-1, 4, 0.5));
  auto cs = viewsOf(truth, rig, 40, rng);
  // 1 px at a 460 px focal length: 2.2 mrad per bearing.
  std::normal_distribution<double> n(0, 1.0 / 460);
  for (auto& c : cs) c.bearing = (c.bearing + Vec3(n(rng), n(rng), n(rng)) / std::sqrt(2.0)).normalized();
  AbsolutePoseOptions o;
  o.inlier_angle_rad = 4 * 2.2e-3;
  const auto r = solveAbsolutePose4Dof(cs, rig, Quat(rotZ(-1.0)), o);
  ASSERT_TRUE(r);
  EXPECT_EQ(r->inliers, 40);
  // 40 bearings of 2.2 mrad on points 2-8 m away: the position to ~ 5 m * 2.2e-3 / sqrt(40)
  // per axis (2 mm), the heading to ~ 0.4 mrad; bounds at about five times that.
  EXPECT_LT((r->T_world_body.p() - truth.p()).norm(), 0.01);
  EXPECT_LT(quat::angularDistance(r->T_world_body.q(), truth.q()), 2e-3);
}

TEST(LoopAbsolutePose, TooFewPointsOrPointsThatAgreeOnNothingGiveNoPose) {
  std::mt19937 rng(13);
  const auto rig = twoCameraRig();
  auto cs = viewsOf(Pose(), rig, 10, rng);
  AbsolutePoseOptions o;
  o.min_inliers = 20;
  EXPECT_FALSE(solveAbsolutePose4Dof(cs, rig, Quat::Identity(), o));
  auto junk = viewsOf(Pose(), rig, 60, rng);
  std::uniform_real_distribution<double> u(-10, 10);
  for (auto& c : junk) c.p_world = Vec3(u(rng), u(rng), u(rng));
  EXPECT_FALSE(solveAbsolutePose4Dof(junk, rig, Quat::Identity(), o));
}

// A square course of 4 x 10 m at 1 m per keyframe: the truth, and an odometry that turns
// 0.05 degrees too far at each keyframe (2 degrees a lap), gains 1 % in scale and climbs 2 mm
// a metre — a poor visual-inertial odometry, within the pose graph's default drift model.
struct Course {
  std::vector<Pose> truth, odometry;
};
Course squareCourse(int laps) {
  Course c;
  const Mat3 tilt = Eigen::AngleAxisd(0.05, Vec3::UnitY()).toRotationMatrix();
  Vec3 p_true = Vec3::Zero(), p_odom = Vec3::Zero();
  double heading_true = 0, heading_odom = 0;
  for (int lap = 0; lap < laps; ++lap)
    for (int side = 0; side < 4; ++side)
      for (int step = 0; step < 10; ++step) {
        c.truth.emplace_back(rotZ(heading_true) * tilt, p_true);
        c.odometry.emplace_back(rotZ(heading_odom) * tilt, p_odom);
        const double turn = step == 9 ? M_PI / 2 : 0;
        p_true += rotZ(heading_true) * Vec3(1, 0, 0);
        p_odom += rotZ(heading_odom) * Vec3(1.01, 0, 0.002);
        heading_true += turn;
        heading_odom += turn + 0.05 * M_PI / 180;
      }
  return c;
}

// The course's odometry as the graph's nodes, a second apart.
void addCourse(PoseGraph& g, const Course& c) {
  for (std::size_t i = 0; i < c.odometry.size(); ++i)
    g.addNode(static_cast<Timestamp>(i + 1) * 1'000'000'000, c.odometry[i]);
}

TEST(LoopPoseGraph, ALoopEdgeTakesTheDriftOutOfTheCourse) {
  const Course c = squareCourse(1);
  PoseGraph g;
  addCourse(g, c);
  const int last = g.size() - 1;
  const double drift_before = (g.pose(last).p() - c.truth[static_cast<std::size_t>(last)].p()).norm();
  EXPECT_DOUBLE_EQ(g.optimize(), 0.0) << "no loop, nothing to solve";
  // The last keyframe seen from the first: the truth's relative pose, in the first's world.
  const Pose T_0_last = c.truth[0].inverse() * c.truth[static_cast<std::size_t>(last)];
  g.addLoop(0, last, c.odometry[0] * T_0_last);
  g.optimize();
  const double drift_after = (g.pose(last).p() - c.truth[static_cast<std::size_t>(last)].p()).norm();
  EXPECT_GT(drift_before, 0.2);
  // The loop is exact; what is left is the odometry's own error spread along the course
  // against the loop's sigma: a few centimetres of 0.5 m and more.
  EXPECT_LT(drift_after, 0.05 * drift_before);
  EXPECT_LT((g.pose(0).p() - c.odometry[0].p()).norm(), 1e-12) << "the first keyframe holds the gauge";
  // Along the course the odometry's error is spread, not removed (one loop tells where the
  // end is, not the shape in between): every keyframe nearer the truth than the odometry's
  // worst by a third at least.
  double worst = 0, worst_odometry = 0;
  for (int i = 0; i < g.size(); ++i) {
    worst = std::max(worst, (g.pose(i).p() - c.truth[static_cast<std::size_t>(i)].p()).norm());
    worst_odometry =
        std::max(worst_odometry,
                 (c.odometry[static_cast<std::size_t>(i)].p() - c.truth[static_cast<std::size_t>(i)].p()).norm());
  }
  EXPECT_LT(worst, 0.67 * worst_odometry);
  // Roll and pitch are the odometry's.
  const Mat3 R = g.pose(last).R(), R0 = c.odometry[static_cast<std::size_t>(last)].R();
  EXPECT_NEAR(R.col(2).z(), R0.col(2).z(), 1e-12);
}

TEST(LoopPoseGraph, AWrongLoopIsDroppedAndTheRightOneKept) {
  const Course c = squareCourse(1);
  PoseGraph g;
  addCourse(g, c);
  const int last = g.size() - 1;
  g.addLoop(0, last, c.odometry[0] * (c.truth[0].inverse() * c.truth[static_cast<std::size_t>(last)]));
  // A place recognised wrongly: keyframe 25 put 3 m and 40 degrees from where it was.
  const Pose wrong = c.odometry[0] * (c.truth[0].inverse() * c.truth[25]) * Pose(Quat(rotZ(0.7)), Vec3(3, 0, 0));
  g.addLoop(0, 25, wrong);
  g.optimize();
  EXPECT_EQ(g.loops(), 1u);
  EXPECT_EQ(g.droppedLoops(), 1u);
  const double before =
      (c.odometry[static_cast<std::size_t>(last)].p() - c.truth[static_cast<std::size_t>(last)].p()).norm();
  EXPECT_LT((g.pose(last).p() - c.truth[static_cast<std::size_t>(last)].p()).norm(), 0.05 * before);
}

TEST(LoopPoseGraph, ALoopThatAgreesWithTheOdometryMovesNothing) {
  const Course c = squareCourse(1);
  PoseGraph g;
  addCourse(g, c);
  g.addLoop(3, 30, c.odometry[30]);
  g.optimize();
  for (int i = 0; i < g.size(); ++i) {
    EXPECT_LT((g.correction(i).p()).norm(), 1e-9);
    EXPECT_LT(quat::angularDistance(g.correction(i).q(), Quat::Identity()), 1e-9);
  }
  EXPECT_EQ(g.nodeAtOrBefore(0), -1);
  EXPECT_EQ(g.nodeAtOrBefore(1'500'000'000), 0);
  EXPECT_EQ(g.nodeAtOrBefore(1'000'000'000'000), g.size() - 1);
  EXPECT_THROW(g.addNode(5, Pose()), std::invalid_argument);
  EXPECT_THROW(g.addLoop(0, 1000, Pose()), std::out_of_range);
}

// Landmarks on the walls around the square course, each with a descriptor of its own; the
// rig's two cameras see those in their field of view. The odometry's landmarks are where the
// odometry would have put them: the true point moved by the drift of the keyframe they are
// placed from.
TEST(LoopCloser, OnTheSecondLapItRecognisesThePlacesAndTheCorrectedCourseIsNearTheTruth) {
  const Course c = squareCourse(2);
  std::mt19937 rng(21);
  std::uniform_real_distribution<double> u(0, 1);
  struct Landmark {
    Vec3 p;
    Descriptor d;
  };
  std::vector<Landmark> world;
  for (int i = 0; i < 3000; ++i) {
    // Walls 3 m outside the square (the course is the square 0..10 x 0..10 m, turning left).
    const double s = u(rng) * 4, z = -1 + 3 * u(rng);
    const int side = static_cast<int>(s);
    const double a = (s - side) * 16 - 3;
    const Vec3 p = side == 0   ? Vec3(a, -3, z)
                   : side == 1 ? Vec3(13, a, z)
                   : side == 2 ? Vec3(a, 13, z)
                               : Vec3(-3, a, z);
    Landmark l{p, {}};
    for (auto& w : l.d.bits) w = (static_cast<std::uint64_t>(rng()) << 32) | rng();
    world.push_back(l);
  }
  // The body: x forward, z up; camera 0 looks right of the path (at the walls outside), camera 1 left.
  const Mat3 R_right = rotZ(-M_PI / 2) * (Mat3() << 0, 0, 1, -1, 0, 0, 0, -1, 0).finished();
  const std::vector<Pose> rig = {Pose(R_right, Vec3(0, -0.05, 0)), Pose(rotZ(M_PI) * R_right, Vec3(0, 0.05, 0))};
  LoopCloser lc(LoopOptions{}, rig);
  std::normal_distribution<double> noise(0, 0.5 / 460);
  std::size_t placed = 0;  // landmarks with positions handed over
  for (std::size_t k = 0; k < c.truth.size(); ++k) {
    LoopKeyframe kf;
    kf.t = static_cast<Timestamp>(k) * 2'000'000'000;  // 2 s a keyframe: the second lap starts 80 s in
    kf.T_world_body = c.odometry[k];
    const Pose drift = c.odometry[k] * c.truth[k].inverse();
    for (std::size_t slot = 0; slot < rig.size(); ++slot) {
      const Pose T_cam_world = (c.truth[k] * rig[slot]).inverse();
      for (const auto& l : world) {
        const Vec3 p_cam = T_cam_world * l.p;
        if (p_cam.z() < 0.5 || p_cam.z() > 12 || std::abs(p_cam.x()) > p_cam.z() ||
            std::abs(p_cam.y()) > 0.7 * p_cam.z())
          continue;
        LoopKeyframe::Point pt;
        pt.slot = static_cast<int>(slot);
        pt.bearing = (p_cam.normalized() + Vec3(noise(rng), noise(rng), noise(rng))).normalized();
        pt.descriptor = l.d;
        for (int flip = 0; flip < 10; ++flip) pt.descriptor.bits[rng() % 4] ^= std::uint64_t{1} << (rng() % 64);
        pt.has_position = u(rng) < 0.7;
        pt.p_world = drift * l.p;
        placed += pt.has_position;
        kf.points.push_back(pt);
      }
    }
    lc.add(kf);
  }
  lc.finish();
  EXPECT_GE(lc.closures().size(), 20u) << "most second-lap keyframes see the place they passed";
  // The database keeps a descriptor (32 bytes) and a float position (12) per placed landmark,
  // and a keyframe's time and origin: what an hour's run must hold. The points without
  // positions and the bearings are not kept.
  EXPECT_GE(lc.databaseBytes(), 44 * placed);
  EXPECT_LE(lc.databaseBytes(), 44 * placed + 128 * c.truth.size());
  // The odometry ends 0.47 m and 4 degrees off; corrected, within a few centimetres.
  const std::size_t last = c.truth.size() - 1;
  const double before = (c.odometry[last].p() - c.truth[last].p()).norm();
  const Pose corrected = lc.correctionAt(static_cast<Timestamp>(last) * 2'000'000'000) * c.odometry[last];
  const double after = (corrected.p() - c.truth[last].p()).norm();
  EXPECT_GT(before, 0.4);
  EXPECT_LT(after, 0.1 * before);
  EXPECT_LT(quat::angularDistance(corrected.q(), c.truth[last].q()),
            0.1 * quat::angularDistance(c.odometry[last].q(), c.truth[last].q()));
}

}  // namespace
}  // namespace mcvio
