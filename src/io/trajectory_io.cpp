#include "mcvio/io/trajectory_io.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <cstdio>
#include <fstream>

#include "mcvio/core/error.hpp"
#include "mcvio/io/csv.hpp"

namespace fs = std::filesystem;

namespace mcvio {

std::string_view trajectoryFormatName(TrajectoryFormat f) {
  switch (f) {
    case TrajectoryFormat::Tum: return "tum";
    case TrajectoryFormat::EurocCsv: return "euroc";
    case TrajectoryFormat::Kitti: return "kitti";
  }
  return "unknown";
}

std::optional<TrajectoryFormat> parseTrajectoryFormat(std::string_view n) {
  if (n == "tum") return TrajectoryFormat::Tum;
  if (n == "euroc" || n == "vins" || n == "csv") return TrajectoryFormat::EurocCsv;
  if (n == "kitti") return TrajectoryFormat::Kitti;
  return std::nullopt;
}

TrajectoryFormat detectTrajectoryFormat(const fs::path& path) {
  TableReader r(path, TableReader::Separator::Whitespace);
  if (!r.next()) throw Error(path.string(), "no data rows: cannot tell the trajectory format");
  std::ifstream in(path);
  std::string line;
  for (std::size_t i = 0; i < r.line(); ++i) std::getline(in, line);
  if (line.find(',') != std::string::npos) return TrajectoryFormat::EurocCsv;
  if (r.size() == 8) return TrajectoryFormat::Tum;
  if (r.size() == 12) return TrajectoryFormat::Kitti;
  throw Error(r.where(), "cannot tell the trajectory format from a row of " + std::to_string(r.size()) +
                             " values (TUM has 8, KITTI 12; EuRoC/VINS are comma-separated)");
}

namespace {

// Position in columns p0..p0+2; quaternion w, x, y, z in the given columns. A quaternion
// far from unit length means a wrong column layout, not rounding: refuse it.
Pose poseFromColumns(const TableReader& r, std::size_t p0, std::size_t w, std::size_t x, std::size_t y, std::size_t z) {
  const Vec3 p(r.number(p0, "x"), r.number(p0 + 1, "y"), r.number(p0 + 2, "z"));
  const Quat q(r.number(w, "qw"), r.number(x, "qx"), r.number(y, "qy"), r.number(z, "qz"));
  if (std::abs(q.norm() - 1.0) > 1e-2) throw Error(r.where(), "quaternion norm " + std::to_string(q.norm()) + " is not 1");
  return Pose(q, p);
}

// Stamps must not go backwards. Equal stamps are kept (real ground truth has them: TUM
// fr2/desk repeats 1311868229.5760); evaluation decides how to associate them.
void checkNotDecreasing(const TableReader& r, Timestamp prev, Timestamp t, bool first) {
  if (!first && t < prev)
    throw Error(r.where(), "timestamp " + formatSeconds(t) + " s goes back before the previous row's " + formatSeconds(prev) + " s");
}

}  // namespace

Trajectory readTrajectory(const fs::path& path, std::optional<TrajectoryFormat> format) {
  const TrajectoryFormat f = format ? *format : detectTrajectoryFormat(path);
  Trajectory out;
  if (f == TrajectoryFormat::EurocCsv) {
    for (const auto& s : readEurocGroundTruth(path)) out.push_back({s.t, s.T_world_body});
    return out;
  }
  TableReader r(path, TableReader::Separator::Whitespace);
  while (r.next()) {
    StampedPose sp;
    if (f == TrajectoryFormat::Tum) {
      r.expectFields(8, 8, "t x y z qx qy qz qw");
      sp.t = r.secondsAsNanos(0, "t");
      sp.pose = poseFromColumns(r, 1, 7, 4, 5, 6);
    } else {
      r.expectFields(12, 12, "r11 r12 r13 tx r21 r22 r23 ty r31 r32 r33 tz");
      Mat4 T = Mat4::Identity();
      for (int i = 0; i < 12; ++i) T(i / 4, i % 4) = r.number(i, "matrix");
      sp.pose = Pose::fromMatrix(T);
      sp.t = static_cast<Timestamp>(out.size()) * kNanosPerSecond;
    }
    checkNotDecreasing(r, out.empty() ? 0 : out.back().t, sp.t, out.empty());
    out.push_back(sp);
  }
  return out;
}

std::vector<GroundTruthState> readEurocGroundTruth(const fs::path& path) {
  TableReader r(path, TableReader::Separator::Comma);
  std::vector<GroundTruthState> out;
  while (r.next()) {
    r.expectFields(8, 17, "t[ns], p xyz, q wxyz[, v xyz, b_w xyz, b_a xyz]");
    GroundTruthState s;
    s.t = r.integer(0, "timestamp [ns]");
    s.T_world_body = poseFromColumns(r, 1, 4, 5, 6, 7);
    if (r.size() >= 11) s.v_world = Vec3(r.number(8, "vx"), r.number(9, "vy"), r.number(10, "vz"));
    if (r.size() >= 14) s.bias_gyro = Vec3(r.number(11, "bwx"), r.number(12, "bwy"), r.number(13, "bwz"));
    if (r.size() >= 17) s.bias_accel = Vec3(r.number(14, "bax"), r.number(15, "bay"), r.number(16, "baz"));
    checkNotDecreasing(r, out.empty() ? 0 : out.back().t, s.t, out.empty());
    out.push_back(s);
  }
  return out;
}

std::optional<Pose> poseAt(const std::vector<GroundTruthState>& states, Timestamp t) {
  if (states.empty() || t < states.front().t || t > states.back().t) return std::nullopt;
  auto it = std::lower_bound(states.begin(), states.end(), t, [](const GroundTruthState& s, Timestamp x) { return s.t < x; });
  if (it->t == t || it == states.begin()) return it->T_world_body;
  const auto& a = *(it - 1);
  const double f = static_cast<double>(t - a.t) / static_cast<double>(it->t - a.t);
  return interpolate(a.T_world_body, it->T_world_body, f);
}

namespace {
std::FILE* openForWrite(const fs::path& path) {
  if (path.has_parent_path()) fs::create_directories(path.parent_path());
  std::FILE* f = std::fopen(path.string().c_str(), "w");
  if (!f) throw Error(path.string(), "cannot write file");
  return f;
}
void closeChecked(std::FILE* f, const fs::path& path) {
  if (std::fclose(f) != 0) throw Error(path.string(), "write failed");
}
}  // namespace

void writeTum(const fs::path& path, const Trajectory& traj) {
  std::FILE* f = openForWrite(path);
  std::fprintf(f, "# timestamp[s] tx ty tz qx qy qz qw\n");
  for (const auto& s : traj) {
    const Quat& q = s.pose.q();
    const Vec3& p = s.pose.p();
    std::fprintf(f, "%s %.9f %.9f %.9f %.9f %.9f %.9f %.9f\n", formatSeconds(s.t).c_str(), p.x(), p.y(), p.z(), q.x(),
                 q.y(), q.z(), q.w());
  }
  closeChecked(f, path);
}

void writeKitti(const fs::path& path, const Trajectory& traj) {
  std::FILE* f = openForWrite(path);
  for (const auto& s : traj) {
    const Mat4 T = s.pose.matrix();
    for (int i = 0; i < 12; ++i) std::fprintf(f, i ? " %.9e" : "%.9e", T(i / 4, i % 4));
    std::fprintf(f, "\n");
  }
  closeChecked(f, path);
}

const char* const kEurocStateHeader =
    "#timestamp [ns],p_RS_R_x [m],p_RS_R_y [m],p_RS_R_z [m],q_RS_w [],q_RS_x [],q_RS_y [],q_RS_z [],"
    "v_RS_R_x [m s^-1],v_RS_R_y [m s^-1],v_RS_R_z [m s^-1],b_w_RS_S_x [rad s^-1],b_w_RS_S_y [rad s^-1],"
    "b_w_RS_S_z [rad s^-1],b_a_RS_S_x [m s^-2],b_a_RS_S_y [m s^-2],b_a_RS_S_z [m s^-2]";

// (fmt, not a fixed buffer: a diverged estimate's 1e300 m takes 300 digits at %.9f.)
std::string eurocStateRow(const GroundTruthState& s) {
  const Quat& q = s.T_world_body.q();
  const Vec3& p = s.T_world_body.p();
  return fmt::format(
      "{},{:.9f},{:.9f},{:.9f},{:.9f},{:.9f},{:.9f},{:.9f},{:.9f},{:.9f},{:.9f},{:.9e},{:.9e},{:.9e},{:.9e},{:.9e},{:."
      "9e}",
      s.t, p.x(), p.y(), p.z(), q.w(), q.x(), q.y(), q.z(), s.v_world.x(), s.v_world.y(), s.v_world.z(),
      s.bias_gyro.x(), s.bias_gyro.y(), s.bias_gyro.z(), s.bias_accel.x(), s.bias_accel.y(), s.bias_accel.z());
}

void writeEurocGroundTruth(const fs::path& path, const std::vector<GroundTruthState>& states) {
  std::FILE* f = openForWrite(path);
  std::fprintf(f, "%s\n", kEurocStateHeader);
  for (const auto& s : states) std::fprintf(f, "%s\n", eurocStateRow(s).c_str());
  closeChecked(f, path);
}

}  // namespace mcvio
