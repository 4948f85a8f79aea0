#include "mcvio/sim/trajectory.hpp"

#include <cmath>

#include "mcvio/core/error.hpp"
#include "mcvio/io/trajectory_io.hpp"

namespace mcvio::sim {

namespace {

// Orientation of a body moving along `forward` with its z axis along `up` (re-orthogonalised).
Mat3 frameFrom(const Vec3& forward, const Vec3& up) {
  const Vec3 z = up.normalized();
  Vec3 x = forward - forward.dot(z) * z;
  if (x.norm() < 1e-9) x = Vec3::UnitX() - z.x() * z;
  x.normalize();
  Mat3 R;
  R.col(0) = x;
  R.col(1) = z.cross(x);
  R.col(2) = z;
  return R;
}

// A rounded rectangle of half-sizes (hx, hy) and corner radius r, walked by arc length.
struct LoopPath {
  double hx, hy, r;
  double length() const { return 4 * (hx - r) + 4 * (hy - r) + 2 * M_PI * r; }
  // Point and unit tangent at arc length s (counter-clockwise, starting mid-bottom edge and
  // ending there: the bottom edge is two half segments, the first and the last).
  void at(double s, Vec2& p, Vec2& t) const {
    s = std::fmod(s, length());
    if (s < 0) s += length();
    const double ex = 2 * (hx - r), ey = 2 * (hy - r), arc = 0.5 * M_PI * r;
    const double segs[9] = {ex / 2, arc, ey, arc, ex, arc, ey, arc, ex / 2};
    const Vec2 corners[4] = {{hx - r, -hy + r}, {hx - r, hy - r}, {-hx + r, hy - r}, {-hx + r, -hy + r}};
    int k = 0;
    while (k < 8 && s > segs[k]) s -= segs[k++];
    switch (k) {
      case 0: p = {s, -hy}; t = {1, 0}; return;
      case 8: p = {-hx + r + std::min(s, ex / 2), -hy}; t = {1, 0}; return;
      case 2: p = {hx, -hy + r + s}; t = {0, 1}; return;
      case 4: p = {hx - r - s, hy}; t = {-1, 0}; return;
      case 6: p = {-hx, hy - r - s}; t = {0, -1}; return;
      default: {
        const int c = k / 2;  // corner index 0..3
        const double a = -0.5 * M_PI + c * 0.5 * M_PI + s / r;
        p = corners[c] + r * Vec2(std::cos(a), std::sin(a));
        t = Vec2(-std::sin(a), std::cos(a));
        return;
      }
    }
  }
};

Pose figureEight(const TrajectorySpec& s, double t) {
  // Lissajous 1:2 with a period set by the speed; the drone tilts with its acceleration.
  const double L = 6.0 * std::max(s.size.x(), s.size.y());  // rough path length
  const double w = 2 * M_PI * s.speed / L;
  const double ax = s.size.x(), ay = s.size.y(), az = s.size.z();
  const Vec3 p = s.center + Vec3(ax * std::sin(w * t), ay * std::sin(2 * w * t), az * std::sin(0.5 * w * t));
  const Vec3 v(ax * w * std::cos(w * t), 2 * ay * w * std::cos(2 * w * t), 0.5 * az * w * std::cos(0.5 * w * t));
  const Vec3 a(-ax * w * w * std::sin(w * t), -4 * ay * w * w * std::sin(2 * w * t), -0.25 * az * w * w * std::sin(0.5 * w * t));
  const Vec3 thrust = a + Vec3(0, 0, 9.81);  // a multirotor's z axis follows its thrust
  // Heading follows the velocity but lags by a yaw wobble, so the rotation is not planar.
  const Vec3 heading = Eigen::AngleAxisd(0.3 * std::sin(0.7 * w * t), Vec3::UnitZ()) * v;
  return Pose(frameFrom(heading, thrust), p);
}

Pose handheld(const TrajectorySpec& s, double t) {
  const LoopPath path{s.size.x(), s.size.y(), s.corner_radius};
  Vec2 p2, t2;
  path.at(s.speed * t, p2, t2);
  // Walking: 2 Hz steps bob the head 2.5 cm; the head looks around +-30 degrees and nods.
  const Vec3 p = s.center + Vec3(p2.x(), p2.y(), 0.025 * std::sin(2 * M_PI * 2.0 * t) + s.size.z() * std::sin(0.3 * t));
  const double yaw = std::atan2(t2.y(), t2.x()) + 0.5 * std::sin(2 * M_PI * 0.15 * t);
  const double pitch = 0.12 * std::sin(2 * M_PI * 0.23 * t + 1.0);
  const double roll = 0.05 * std::sin(2 * M_PI * 1.0 * t);
  const Mat3 R = (Eigen::AngleAxisd(yaw, Vec3::UnitZ()) * Eigen::AngleAxisd(pitch, Vec3::UnitY()) *
                  Eigen::AngleAxisd(roll, Vec3::UnitX())).toRotationMatrix();
  return Pose(R, p);
}

Pose groundRobot(const TrajectorySpec& s, double t) {
  const LoopPath path{s.size.x(), s.size.y(), s.corner_radius};
  Vec2 p2, t2;
  path.at(s.speed * t, p2, t2);
  // Small vibration in roll/pitch from the floor.
  const Mat3 R = (Eigen::AngleAxisd(std::atan2(t2.y(), t2.x()), Vec3::UnitZ()) *
                  Eigen::AngleAxisd(0.01 * std::sin(2 * M_PI * 3.1 * t), Vec3::UnitY()) *
                  Eigen::AngleAxisd(0.01 * std::sin(2 * M_PI * 2.3 * t), Vec3::UnitX())).toRotationMatrix();
  return Pose(R, s.center + Vec3(p2.x(), p2.y(), 0.0));
}

}  // namespace

PoseSpline makeTrajectory(const TrajectorySpec& spec, Timestamp t0, double duration_s, const std::filesystem::path& base_dir) {
  const Duration dt = fromSeconds(spec.knot_spacing_s);
  if (dt <= 0) throw Error("trajectory.knot_spacing_s", "must be positive");
  if (spec.type == "replay") {
    std::filesystem::path file = spec.file;
    if (file.is_relative() && !base_dir.empty()) file = base_dir / file;
    const Trajectory traj = readTrajectory(file);
    if (traj.size() < 4) throw Error(file.string(), "too few poses to replay");
    const Timestamp first = traj.front().t + fromSeconds(spec.start_offset_s);
    const Timestamp last = first + fromSeconds(duration_s);
    if (last > traj.back().t)
      throw Error(file.string(), "trajectory covers " + std::to_string(toSeconds(traj.back().t - first)) +
                                     " s after the start offset, the scenario needs " + std::to_string(duration_s) + " s");
    // Fit over a margin around the used span, then shift the time to start at t0.
    std::vector<std::pair<Timestamp, Pose>> samples;
    for (const auto& sp : traj)
      if (sp.t >= first - 4 * dt && sp.t <= last + 4 * dt) samples.emplace_back(sp.t - first + t0, sp.pose);
    return PoseSpline::fit(samples, dt);
  }
  Pose (*motion)(const TrajectorySpec&, double) = nullptr;
  if (spec.type == "figure-eight") motion = figureEight;
  else if (spec.type == "handheld") motion = handheld;
  else if (spec.type == "ground-robot") motion = groundRobot;
  else throw Error("trajectory.type", "unknown trajectory '" + spec.type + "' (figure-eight, handheld, ground-robot, replay)");
  // Control poses straight from the analytic motion, one knot before t0 to two after the end.
  std::vector<Pose> control;
  const int n = static_cast<int>(std::ceil(duration_s / spec.knot_spacing_s)) + 4;
  for (int k = 0; k < n; ++k) control.push_back(motion(spec, (k - 1) * spec.knot_spacing_s));
  return PoseSpline(t0 - dt, dt, std::move(control));
}

}  // namespace mcvio::sim
