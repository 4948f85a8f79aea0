#pragma once
// Feature tracks without rendering, for back-end tests: a built-in scenario's trajectory,
// cameras and IMU (synthesized, or a replayed flight's own real IMU); landmarks on the walls,
// floor and ceiling of a room around the path (a convex room: nothing occludes); each camera
// keeps up to `max_features` tracks like a tracker (a track ends when its point leaves the
// image, or at random with `track_loss` per frame, and a new id starts when a point is picked
// up again), with Gaussian pixel noise, independent per frame or correlated along a track.
// Optionally the rig stands still first (`stand_s`).
#include <functional>
#include <map>
#include <random>
#include <stdexcept>

#include "mcvio/frontend/frontend.hpp"
#include "mcvio/sim/imu_synth.hpp"
#include "mcvio/sim/scenario.hpp"
#include "mcvio/sim/trajectory.hpp"

namespace mcvio::test {

struct SyntheticVio {
  Config config;
  std::vector<ImuSample> imu;
  std::vector<GroundTruthState> truth;  ///< at the IMU samples
  std::vector<FrontendFrame> frames;
  std::vector<Vec3> points;
};

struct SyntheticVioOptions {
  std::string scenario = "euroc-like";
  double duration_s = 20.0;
  double pixel_noise = 0.5;
  /// Frame-to-frame correlation of a track's pixel noise (AR(1)): 0, independent every frame;
  /// near 1, as a real tracker's error, which changes little between frames (a still image's
  /// tracks stand still).
  double noise_correlation = 0.0;
  int max_features = 150;
  double track_loss = 0.02;
  double time_offset_s = 0.0;  ///< images taken this much after their stamps (IMU clock)
  std::uint64_t seed = 3;
  /// Whether camera c delivers an image at t seconds from the start (default: always).
  std::function<bool(int camera, double t)> camera_on;
  /// A camera that sees the points as if they were infinitely far (their directions from
  /// where the rig started): its tracks turn with the rig but have no parallax. -1: none.
  int camera_at_infinity = -1;
  /// The rig stands still at the motion's first pose for this long, then sets off smoothly
  /// (its speed eased in over `takeoff_s`). Synthesized IMUs only: a real IMU has its own
  /// stand.
  double stand_s = 0.0;
  double takeoff_s = 2.0;
  /// The synthesized IMU's white noise this many times the densities the config states (a
  /// drone's rotors shaking the IMU beyond its datasheet).
  double imu_noise_scale = 1.0;
};

// The motion delayed by a stand: the pose at t is the motion's at tau(t), tau = 0 for t <
// stand, then eased in (tau' = smoothstep over takeoff_s: no jump in velocity or
// acceleration), then t - stand - takeoff / 2. Refitted as a spline through 20 Hz samples,
// still exactly at rest where the samples are one pose.
inline sim::PoseSpline withStand(const sim::PoseSpline& motion, Timestamp t0, double duration_s, double stand_s,
                                 double takeoff_s) {
  const auto tau = [&](double t) {
    if (t <= stand_s) return 0.0;
    const double u = (t - stand_s) / takeoff_s;
    if (u < 1) return takeoff_s * (u * u * u - 0.5 * u * u * u * u);
    return t - stand_s - 0.5 * takeoff_s;
  };
  std::vector<std::pair<Timestamp, Pose>> samples;
  for (double t = -0.2; t <= duration_s + 0.2; t += 0.05)
    samples.emplace_back(t0 + fromSeconds(t), motion.pose(t0 + fromSeconds(tau(t))));
  return sim::PoseSpline::fit(samples, fromSeconds(0.05));
}

inline SyntheticVio makeSyntheticVio(const SyntheticVioOptions& o) {
  SyntheticVio out;
  sim::Scenario sc = sim::loadScenario(o.scenario);
  out.config = sim::scenarioConfig(sc);
  // No solver time budget: a test's estimate must not depend on how loaded or how slow (a
  // sanitizer build) the machine is. With the 40 ms budget two runs of the same samples
  // differed by 3e-5 m of ATE on a loaded CI machine under ASan.
  out.config.estimator = offlineOptions(out.config.estimator);
  Timestamp t0 = fromSeconds(1000.0);
  sim::PoseSpline traj;
  if (sc.imu_source == "real") {  // a recorded flight with its own IMU, on its clock
    if (o.stand_s > 0) throw std::invalid_argument("stand_s needs a synthesized IMU");
    sim::RealImuFlight flight = sim::loadRealImuFlight(sc, o.duration_s + 0.5);
    t0 = flight.t0;
    traj = std::move(flight.trajectory);
    out.imu = std::move(flight.imu);
    out.truth = std::move(flight.truth);
  } else {
    sim::TrajectorySpec spec = sc.trajectory;
    if (spec.type == "replay") spec.file = sim::resolveDataPath(spec.file, sc.base_dir).string();
    traj = sim::makeTrajectory(spec, t0, o.duration_s + 1.0, sc.base_dir);
    if (o.stand_s > 0) traj = withStand(traj, t0, o.duration_s + 1.0, o.stand_s, o.takeoff_s);
    sim::ImuSynthOptions io = sc.imu_synth;
    io.seed = o.seed;
    ImuConfig shaken = out.config.imu;
    shaken.accel_noise_density *= o.imu_noise_scale;
    shaken.gyro_noise_density *= o.imu_noise_scale;
    const auto imu = sim::synthesizeImu(traj, t0, t0 + fromSeconds(o.duration_s + 0.5), shaken, io);
    out.imu = imu.samples;
    out.truth = imu.truth;
  }

  // The room: the trajectory's bounding box grown by 2.5 m, floor at z = 0.
  Vec3 lo = Vec3::Constant(1e9), hi = Vec3::Constant(-1e9);
  for (const auto& s : out.truth) {
    lo = lo.cwiseMin(s.T_world_body.p());
    hi = hi.cwiseMax(s.T_world_body.p());
  }
  lo -= Vec3(2.5, 2.5, 0);
  hi += Vec3(2.5, 2.5, 0);
  lo.z() = 0.0;
  hi.z() = std::max(hi.z() + 1.5, 3.0);
  std::mt19937 rng(static_cast<unsigned>(o.seed));
  std::uniform_real_distribution<double> uni(0, 1);
  const Vec3 ext = hi - lo;
  const double areas[3] = {ext.y() * ext.z(), ext.x() * ext.z(), ext.x() * ext.y()};
  const double total = 2 * (areas[0] + areas[1] + areas[2]);
  const int n_points = static_cast<int>(total * 25);  // 25 points per square metre
  for (int i = 0; i < n_points; ++i) {
    double r = uni(rng) * total / 2;
    int axis = r < areas[0] ? 0 : r < areas[0] + areas[1] ? 1 : 2;
    Vec3 p(lo.x() + uni(rng) * ext.x(), lo.y() + uni(rng) * ext.y(), lo.z() + uni(rng) * ext.z());
    p[axis] = uni(rng) < 0.5 ? lo[axis] : hi[axis];
    out.points.push_back(p);
  }

  std::vector<CameraModelPtr> models;
  for (const auto& c : out.config.cameras) models.push_back(c.makeModel());
  std::normal_distribution<double> noise(0, o.pixel_noise);
  std::uint64_t next_id = 1;
  std::vector<std::map<int, std::uint64_t>> tracks(models.size());  // point -> feature id
  std::vector<std::map<std::uint64_t, Vec2>> track_noise(models.size());  // feature id -> its current pixel error
  const double rate = out.config.cameras.front().rate_hz > 0 ? out.config.cameras.front().rate_hz : 20.0;
  for (int k = 0;; ++k) {
    const double ts = k / rate;
    if (ts > o.duration_s) break;
    const Timestamp t = t0 + fromSeconds(ts);
    FrontendFrame frame;
    frame.t = t;
    for (std::size_t c = 0; c < models.size(); ++c) {
      if (o.camera_on && !o.camera_on(static_cast<int>(c), ts)) {
        tracks[c].clear();
        continue;
      }
      const Pose T_wc = traj.pose(t + fromSeconds(o.time_offset_s)) * out.config.cameras[c].T_body_cam;
      const Pose T_cw = T_wc.inverse();
      const bool infinite = static_cast<int>(c) == o.camera_at_infinity;
      const Vec3 start = traj.pose(t0).p();
      std::map<int, Vec2> visible;
      for (std::size_t i = 0; i < out.points.size(); ++i) {
        const Vec3 x = infinite ? Vec3(T_cw.q() * (out.points[i] - start)) : Vec3(T_cw * out.points[i]);
        if (x.z() < 0.2 || x.norm() > 15.0) continue;
        const auto px = models[c]->project(x);
        if (px && models[c]->inImage(*px, 8.0)) visible[static_cast<int>(i)] = *px;
      }
      // Continue tracks, end lost ones, then fill up to the budget in random order.
      std::map<int, std::uint64_t> kept;
      for (const auto& [pid, id] : tracks[c])
        if (visible.count(pid) && uni(rng) > o.track_loss) kept[pid] = id;
      std::vector<int> candidates;
      for (const auto& [pid, px] : visible)
        if (!kept.count(pid)) candidates.push_back(pid);
      std::shuffle(candidates.begin(), candidates.end(), rng);
      for (int pid : candidates) {
        if (static_cast<int>(kept.size()) >= o.max_features) break;
        kept[pid] = next_id++;
      }
      tracks[c] = kept;
      std::map<std::uint64_t, Vec2> next_noise;
      CameraFeatures cf;
      cf.camera = static_cast<int>(c);
      cf.t = t;
      for (const auto& [pid, id] : kept) {
        Feature f;
        f.id = id;
        const Vec2 fresh(noise(rng), noise(rng));
        const auto prev = track_noise[c].find(id);
        const double rho = o.noise_correlation;
        const Vec2 err = prev == track_noise[c].end() ? fresh : Vec2(rho * prev->second + std::sqrt(1 - rho * rho) * fresh);
        next_noise[id] = err;
        f.pixel = visible[pid] + err;
        const auto b = models[c]->unproject(f.pixel);
        if (!b) continue;
        f.bearing = *b;
        cf.features.push_back(f);
      }
      track_noise[c] = std::move(next_noise);
      frame.cameras.push_back(std::move(cf));
    }
    out.frames.push_back(std::move(frame));
  }
  return out;
}

}  // namespace mcvio::test
