#include "mcvio/estimator/estimator.hpp"

#include <ceres/ceres.h>
#include <spdlog/spdlog.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <deque>
#include <numeric>
#include <stdexcept>
#include <unordered_map>

#include "mcvio/estimator/camera_rig.hpp"
#include "mcvio/estimator/factors.hpp"
#include "mcvio/estimator/feature_manager.hpp"
#include "mcvio/estimator/marginalization.hpp"
#include "mcvio/imu/imu_interval.hpp"
#include "mcvio/imu/noise_meter.hpp"

namespace mcvio {

namespace {

using PoseBlock = std::array<double, 7>;  // p, q (x y z w)
using SpeedBiasBlock = std::array<double, 9>;

PoseBlock toBlock(const Pose& T) {
  return {T.p().x(), T.p().y(), T.p().z(), T.q().x(), T.q().y(), T.q().z(), T.q().w()};
}
Pose fromBlock(const PoseBlock& b) {
  return Pose(Quat(b[6], b[3], b[4], b[5]).normalized(), Vec3(b[0], b[1], b[2]));
}

struct Frame {
  std::uint64_t id = 0;
  Timestamp t = 0;
  bool keyframe = false;
  PoseBlock pose{};
  SpeedBiasBlock sb{};
  std::unique_ptr<Preintegration> pre;  ///< from the previous window frame to this one
  Pose predicted;                       ///< the IMU prediction before optimisation
  bool at_rest = false;                 ///< zero-velocity update applies
  Vec3 v() const { return {sb[0], sb[1], sb[2]}; }
  Vec3 ba() const { return {sb[3], sb[4], sb[5]}; }
  Vec3 bg() const { return {sb[6], sb[7], sb[8]}; }
  NavState state() const { return {t, fromBlock(pose), v(), ba(), bg()}; }
};

void setState(Frame& f, const NavState& s) {
  f.pose = toBlock(s.T_world_body);
  for (int k = 0; k < 3; ++k) {
    f.sb[k] = s.v_world[k];
    f.sb[3 + k] = s.bias_accel[k];
    f.sb[6 + k] = s.bias_gyro[k];
  }
}

// Copies of parameter blocks in one buffer, in the order they are added: Ceres then meets
// them in that order wherever their originals live (see Estimator::Impl::optimize).
class SolveArena {
 public:
  explicit SolveArena(std::size_t doubles) : values_(doubles) {}
  double* add(double* original, int size) {
    if (used_ + static_cast<std::size_t>(size) > values_.size())
      throw std::logic_error("SolveArena: more than reserved");
    double* copy = values_.data() + used_;
    std::copy(original, original + size, copy);
    used_ += static_cast<std::size_t>(size);
    blocks_.push_back({original, copy, size});
    copy_of_.emplace(original, copy);
    return copy;
  }
  double* copyOf(double* original) const { return copy_of_.at(original); }
  void writeBack() const {
    for (const auto& b : blocks_) std::copy(b.copy, b.copy + b.size, b.original);
  }

 private:
  struct Block {
    double *original, *copy;
    int size;
  };
  std::vector<double> values_;
  std::size_t used_ = 0;
  std::vector<Block> blocks_;
  std::unordered_map<const double*, double*> copy_of_;
};

double cpuMs() { return threadCpuMs(); }

// A start's first state: its oldest history frame's, else its own.
const NavState& firstState(const Initialization& init) {
  return init.history.empty() ? init.state : init.history.front().second;
}

}  // namespace

// The turn about the vertical that takes the start's first attitude to `last`'s: the rotation
// about z nearest to their relative rotation (both have gravity's roll and pitch). Not the
// heading of a body axis: EuRoC's IMU x axis points up, where its heading is whatever the
// tilt makes it.
void continueFrom(Initialization& init, const NavState& last) {
  const NavState& first = firstState(init);
  const Mat3 R = last.T_world_body.q().toRotationMatrix() * first.T_world_body.q().toRotationMatrix().transpose();
  const Quat Rz(Eigen::AngleAxisd(std::atan2(R(1, 0) - R(0, 1), R(0, 0) + R(1, 1)), Vec3::UnitZ()));
  const Vec3 shift = last.T_world_body.p() - Rz * first.T_world_body.p();
  auto move = [&](NavState& s) {
    s.T_world_body = Pose((Rz * s.T_world_body.q()).normalized(), Rz * s.T_world_body.p() + shift);
    s.v_world = Rz * s.v_world;
  };
  for (auto& h : init.history) move(h.second);
  move(init.state);
}

struct Estimator::Impl {
  Config config;
  EstimatorOptions opt;
  CameraRig rig;
  const std::vector<int>& cameras;  // config indices per slot
  const std::vector<double>& focal;  // per slot
  std::vector<PoseBlock> ext;       // T_body_cam per slot (estimated when enabled)
  std::vector<double> td;           // time offset corrections per slot
  std::unique_ptr<ceres::Manifold> pose_manifold{makePoseManifold()};
  std::unique_ptr<ceres::LossFunction> loss;

  InitSource init_source;
  bool initialized = false;
  std::deque<std::unique_ptr<Frame>> window;
  std::uint64_t next_frame_id = 1;
  FeatureManager features;
  std::deque<ImuSample> imu;
  Timestamp last_frame_t = std::numeric_limits<Timestamp>::min();
  int dropped_imu = 0, implausible_imu = 0, dropped_frames = 0, resets = 0;
  std::optional<Timestamp> bridging_since;  ///< the start of the IMU gap being bridged on vision
  // (removed, kept) by the outlier test among the newest frame's landmarks, for the last frames.
  static constexpr std::size_t kOutlierFrames = 5;
  std::deque<std::pair<int, int>> outlier_history;
  std::optional<NavState> last_good;  // the newest state that passed the failure tests

  // The marginalization prior and the blocks it is over.
  std::unique_ptr<ceres::CostFunction> prior;
  std::vector<double*> prior_blocks;
  // The initial state prior, while its frame is in the window.
  std::unique_ptr<ceres::CostFunction> state_prior;
  std::uint64_t state_prior_frame = 0;

  ImuNoiseMeter noise_meter;
  mutable bool noise_raised_said = false;
  std::optional<Timestamp> blind_since;
  bool blind_grace_used = false;  // the blind spell's one frame of new corners past its limit
  std::vector<NavState> finalized_keyframes;
  std::vector<MapPoint> finalized_points;

  // IMU-rate propagation from the newest estimate.
  std::optional<NavState> prop;
  std::optional<ImuSample> prop_last;
  // Set after a reset, while nothing is estimated: the propagation carries the last good
  // estimate on the IMU alone, until this time (max_blind_time_s after the cameras last
  // anchored it) or the new start, whichever comes first.
  std::optional<Timestamp> dead_reckon_until;

  Impl(const Config& c, std::vector<int> cams)
      : config(c), opt(c.estimator), rig(CameraRig::fromConfig(c, std::move(cams))), cameras(rig.cameras), focal(rig.focal) {
    for (const Pose& T : rig.T_body_cam) {
      ext.push_back(toBlock(T));
      td.push_back(0.0);
    }
    // Residuals are in units of the pixel noise; the Cauchy scale is given in pixels.
    loss = std::make_unique<ceres::CauchyLoss>(opt.cauchy_scale_px / opt.pixel_noise_px);
  }

  int slotOf(int camera) const { return rig.slotOf(camera); }

  Frame* frameById(std::uint64_t id) {
    for (auto& f : window)
      if (f->id == id) return f.get();
    return nullptr;
  }

  CameraPoseFn cameraPose() {
    return [this](std::uint64_t frame, int slot) {
      const Frame* f = frameById(frame);
      return fromBlock(f->pose) * fromBlock(ext[static_cast<std::size_t>(slot)]);
    };
  }

  // ---- IMU ------------------------------------------------------------------------------
  // The noise model of a new interval: the configured densities, raised to the samples' own
  // where those show more (estimator.imu_noise_from_data). Said once, when first raised.
  ImuConfig imuNoise() const {
    if (!opt.imu_noise_from_data) return config.imu;
    const ImuConfig n = noiseFromData(config.imu, noise_meter);
    if (!noise_raised_said && (n.accel_noise_density != config.imu.accel_noise_density ||
                               n.gyro_noise_density != config.imu.gyro_noise_density)) {
      noise_raised_said = true;
      spdlog::info("estimator: the IMU's samples show more noise than configured: accelerometer {:.3g} m/s^2/sqrt(Hz) "
                   "(imu.accelerometer_noise_density {:.3g}), gyroscope {:.3g} rad/s/sqrt(Hz) "
                   "(imu.gyroscope_noise_density {:.3g}); the preintegration uses the larger "
                   "(estimator.imu_noise_from_data)",
                   noise_meter.accelDensity().value_or(0), config.imu.accel_noise_density,
                   noise_meter.gyroDensity().value_or(0), config.imu.gyro_noise_density);
    }
    return n;
  }
  // `uncovered` per step (uncoveredSteps): the steps an IMU gap leaves to guesswork.
  std::unique_ptr<Preintegration> preintegrate(const std::vector<ImuSample>& s, const std::vector<bool>& uncovered,
                                               const Vec3& ba, const Vec3& bg) const {
    auto pre = std::make_unique<Preintegration>(s.front(), ba, bg, imuNoise());
    for (std::size_t k = 1; k < s.size(); ++k) pre->add(s[k], uncovered[k - 1]);
    return pre;
  }
  std::unique_ptr<Preintegration> preintegrate(Timestamp t0, Timestamp t1, const Vec3& ba, const Vec3& bg,
                                               double* max_gap) const {
    const auto s = imuInterval(imu, t0, t1, max_gap);
    return preintegrate(s, uncoveredSteps(imu, s, opt.max_imu_gap_s), ba, bg);
  }

  void pruneImu() {
    // Keep what the newest frame's next interval and the propagation need.
    const Timestamp keep = window.empty() ? last_frame_t : window.back()->t;
    while (imu.size() > 2 && imu[1].t <= keep) imu.pop_front();
  }

  static void propagateStep(NavState& s, const ImuSample& a, const ImuSample& b, double g) {
    const double dt = toSeconds(b.t - a.t);
    if (dt <= 0) return;
    const Vec3 gw(0, 0, -g);
    const Vec3 w = 0.5 * (a.gyro + b.gyro) - s.bias_gyro;
    const Quat q0 = s.T_world_body.q();
    const Quat q1 = (q0 * so3::expQuat(w * dt)).normalized();
    const Vec3 acc = 0.5 * (q0 * (a.accel - s.bias_accel) + q1 * (b.accel - s.bias_accel)) + gw;
    const Vec3 p = s.T_world_body.p() + s.v_world * dt + 0.5 * acc * dt * dt;
    s.v_world += acc * dt;
    s.T_world_body = Pose(q1, p);
    s.t = b.t;
  }

  void resetPropagation() {
    prop.reset();
    prop_last.reset();
    dead_reckon_until.reset();
    if (initialized && !window.empty()) propagateFrom(window.back()->state());
  }

  // The propagation restarted at `s`, carried over the samples already buffered after it.
  void propagateFrom(const NavState& s) {
    const auto start = imuInterval(imu, s.t, s.t);
    if (start.empty()) return;
    prop = s;
    prop_last = start.front();
    for (const auto& x : imu)
      if (x.t > prop->t && !advancePropagation(x)) return;
  }

  // One sample's step of the propagation; false (and the propagation ended) where a dead
  // reckoning runs past its time or over a gap in the samples.
  bool advancePropagation(const ImuSample& x) {
    const bool gap = toSeconds(x.t - prop_last->t) > opt.max_imu_gap_s;
    if (dead_reckon_until && (gap || x.t > *dead_reckon_until)) {
      if (gap)
        spdlog::warn("estimator: the IMU-rate output stops at t={}: nothing estimated since the reset, and an IMU gap "
                     "follows", formatSeconds(prop->t));
      else
        spdlog::warn("estimator: the IMU-rate output stops at t={}: nothing estimated since the reset, and the IMU "
                     "alone is trusted for {:.1f} s after the cameras last saw (estimator.max_blind_time_s)",
                     formatSeconds(prop->t), opt.max_blind_time_s);
      prop.reset();
      prop_last.reset();
      dead_reckon_until.reset();
      return false;
    }
    propagateStep(*prop, *prop_last, x, config.imu.gravity_magnitude);
    prop_last = x;
    return true;
  }

  // `s` carried forward to time t on the IMU alone (its biases held), where the buffer still
  // covers [s.t, t] without a gap; else `s` as it is. A start after a reset continues from
  // this: the rig moved and turned while nothing was estimated (the blind spell's end, the
  // initializer's frames). The gyro knows the turn well over any such time; the
  // accelerometer's position drifts with the square of it, so the position is carried for
  // max_blind_time_s at most (the IMU-only time the estimator trusts itself) and held after.
  // Both cameras black for 5 / 8 s, the run read with one alignment over the reset: simulated
  // IMU 1.78 / 2.41 m off held, 0.036 / 1.36 m so; the real V1_01 IMU 0.42 / 0.65 m held,
  // 0.40 / 0.99 m carried all the way, 0.40 / 0.56 m so — and its heading 39 / 76 deg off
  // held, 2.6 / 2.8 deg carried (docs/estimator.md).
  NavState deadReckoned(const NavState& s, Timestamp t) const {
    if (t <= s.t || imu.empty() || imu.front().t > s.t || imu.back().t < t) return s;
    double gap = 0;
    const auto turn = preintegrate(s.t, t, s.bias_accel, s.bias_gyro, &gap);
    if (gap > opt.max_imu_gap_s) return s;
    Vec3 p, v;
    Quat q;
    turn->predict(s.T_world_body.p(), s.T_world_body.q(), s.v_world, p, q, v);
    const Timestamp t_held = s.t + fromSeconds(opt.max_blind_time_s);
    if (t > t_held) {  // the position and velocity of t_held, the attitude of t
      Quat q_held;
      preintegrate(s.t, t_held, s.bias_accel, s.bias_gyro, nullptr)
          ->predict(s.T_world_body.p(), s.T_world_body.q(), s.v_world, p, q_held, v);
    }
    NavState out = s;
    out.t = t;
    out.T_world_body = Pose(q.normalized(), p);
    out.v_world = v;
    return out;
  }

  // ---- window management ---------------------------------------------------------------
  void reset(const std::string& reason, Timestamp t) {
    if (!reason.empty()) spdlog::warn("estimator reset at t={}: {}", formatSeconds(t), reason);
    // The cameras last anchored the estimate at the blind spell's start, if there was one.
    std::optional<Timestamp> seen_at = blind_since;
    if (!seen_at && last_good) seen_at = last_good->t;
    for (const auto& f : window)
      if (f->keyframe) finalized_keyframes.push_back(f->state());
    window.clear();
    features.clear();
    prior.reset();
    prior_blocks.clear();
    state_prior.reset();
    blind_since.reset();
    blind_grace_used = false;
    bridging_since.reset();
    outlier_history.clear();
    initialized = false;
    ++resets;
    // The IMU-rate output goes on from the last good estimate, flagged, until the new start.
    resetPropagation();
    if (last_good && seen_at) {
      dead_reckon_until = *seen_at + fromSeconds(opt.max_blind_time_s);
      propagateFrom(*last_good);
    }
  }

  // Rotation-compensated parallax between two frames, in pixels at each camera's focal
  // length: the mean over each camera's landmarks seen in both, and the largest of those
  // means (cameras with at least 8 such landmarks). The largest, not the mean over all:
  // with a camera facing a far wall beside one facing a near scene, the mean over all would
  // space keyframes by the far one and leave the near one's parallax unused.
  double parallaxPx(const Frame& key, const Frame& cur) {
    const Pose Tk = fromBlock(key.pose), Tc = fromBlock(cur.pose);
    std::vector<double> sum(cameras.size(), 0.0);
    std::vector<int> n(cameras.size(), 0);
    for (const auto& [id, l] : features.landmarks()) {
      const Observation* ok = nullptr;
      const Observation* oc = nullptr;
      for (const auto& o : l.obs) {
        if (o.frame == key.id) ok = &o;
        if (o.frame == cur.id) oc = &o;
      }
      if (!ok || !oc) continue;
      const auto c = static_cast<std::size_t>(l.camera);
      const Quat q_bc = fromBlock(ext[c]).q();
      // The current bearing rotated into the key camera's orientation: only translation
      // leaves parallax.
      const Vec3 b = (Tk.q() * q_bc).conjugate() * ((Tc.q() * q_bc) * oc->bearing);
      sum[c] += focal[c] * (b - ok->bearing).norm();
      ++n[c];
    }
    double best = 0.0, all = 0.0;
    int total = 0;
    for (std::size_t c = 0; c < sum.size(); ++c) {
      all += sum[c];
      total += n[c];
      if (n[c] >= 8) best = std::max(best, sum[c] / n[c]);
    }
    if (best == 0.0 && total > 0) best = all / total;  // no camera with enough: all together
    return best;
  }

  // Per camera slot: landmarks tracked into frame f (seen before it), optionally only those
  // with a depth.
  std::vector<int> trackedPerCamera(const Frame& f, bool with_depth) const {
    std::vector<int> n(cameras.size(), 0);
    for (const auto& [id, l] : features.landmarks())
      if ((l.has_depth || !with_depth) && l.obs.size() >= 2 && l.obs.back().frame == f.id)
        ++n[static_cast<std::size_t>(l.camera)];
    return n;
  }

  // Landmarks first seen in frame f, per camera slot.
  std::vector<int> newPerCamera(const Frame& f) const {
    std::vector<int> n(cameras.size(), 0);
    for (const auto& [id, l] : features.landmarks())
      if (l.obs.size() == 1 && l.obs.front().frame == f.id) ++n[static_cast<std::size_t>(l.camera)];
    return n;
  }

  // Drops the second-newest frame (not a keyframe): its IMU interval merges into the newest.
  void dropSecondNewest() {
    Frame& prev = *window[window.size() - 2];
    Frame& cur = *window.back();
    std::vector<ImuSample> s = prev.pre->samples();
    const auto& more = cur.pre->samples();
    s.insert(s.end(), more.begin() + 1, more.end());
    std::vector<bool> uncovered = prev.pre->uncoveredSteps();
    const auto& more_uncovered = cur.pre->uncoveredSteps();
    uncovered.insert(uncovered.end(), more_uncovered.begin(), more_uncovered.end());
    const Frame& before = *window[window.size() - 3];
    cur.pre = preintegrate(s, uncovered, before.ba(), before.bg());
    features.removeFrame(prev.id, cameraPose());
    window.erase(window.end() - 2);
  }

  // ---- optimisation --------------------------------------------------------------------
  std::vector<double> cameraWeights() const {
    std::vector<int> n(cameras.size(), 0);
    for (const auto& [id, l] : features.landmarks())
      if (l.has_depth && l.obs.size() >= 2) ++n[static_cast<std::size_t>(l.camera)];
    const int n_max = *std::max_element(n.begin(), n.end());
    std::vector<double> alpha(cameras.size(), 1.0);
    if (opt.camera_weights && n_max > 0)
      for (std::size_t c = 0; c < n.size(); ++c) alpha[c] = std::pow(static_cast<double>(n[c]) / n_max, 2.0);
    return alpha;
  }

  BearingTiming timing(const Observation& o, const Frame& f) const {
    return {toSeconds(o.t_image - f.t), o.velocity};
  }

  std::unique_ptr<ceres::CostFunction> bearingFactor(const Landmark& l, std::size_t k, double sqrt_w) {
    const Observation& h = l.obs.front();
    const Observation& o = l.obs[k];
    return std::make_unique<BearingFactor>(h.bearing, o.bearing, sqrt_w, timing(h, *frameById(h.frame)),
                                           timing(o, *frameById(o.frame)));
  }

  double sqrtWeight(int slot, const std::vector<double>& alpha) const {
    return focal[static_cast<std::size_t>(slot)] / opt.pixel_noise_px * std::sqrt(alpha[static_cast<std::size_t>(slot)]);
  }

  struct SolveStats {
    int iterations = 0;
    double wall_ms = 0, cpu_ms = 0;
  };

  // The landmarks the solve uses: triangulated, seen twice or more; per camera at most
  // max_landmarks_per_camera, those seen in the most frames (the best constrained) first.
  std::vector<Landmark*> solvedLandmarks() {
    std::vector<std::vector<Landmark*>> per_camera(cameras.size());
    for (auto& [id, l] : features.landmarks())
      if (l.has_depth && l.obs.size() >= 2) per_camera[static_cast<std::size_t>(l.camera)].push_back(&l);
    std::vector<Landmark*> out;
    const std::size_t cap = opt.max_landmarks_per_camera > 0 ? static_cast<std::size_t>(opt.max_landmarks_per_camera) : SIZE_MAX;
    for (auto& v : per_camera) {
      if (v.size() > cap) {
        std::nth_element(v.begin(), v.begin() + static_cast<std::ptrdiff_t>(cap), v.end(), [](const Landmark* a, const Landmark* b) {
          return a->obs.size() != b->obs.size() ? a->obs.size() > b->obs.size() : a->id < b->id;
        });
        v.resize(cap);
      }
      out.insert(out.end(), v.begin(), v.end());
    }
    return out;
  }

  SolveStats optimize(bool settle = false) {
    SolveStats st;
    const double w0 = wallMs(), c0 = cpuMs();
    ceres::Problem::Options po;
    po.cost_function_ownership = ceres::DO_NOT_TAKE_OWNERSHIP;
    po.loss_function_ownership = ceres::DO_NOT_TAKE_OWNERSHIP;
    po.manifold_ownership = ceres::DO_NOT_TAKE_OWNERSHIP;
    po.enable_fast_removal = false;
    ceres::Problem problem(po);
    std::vector<std::unique_ptr<ceres::CostFunction>> costs;
    // The solve works on copies laid out in one buffer: frames in the window's order, the
    // calibration, then the landmarks. Ceres orders each elimination group by address, and
    // the Schur complement's sums follow; the originals' addresses are the heap's, which
    // differ from run to run, and so did the last bits of every estimate.
    std::vector<std::pair<Landmark*, double>> landmarks;  // with their factors' weights
    const auto alpha = cameraWeights();
    for (Landmark* lp : solvedLandmarks())
      if (const double w = sqrtWeight(lp->camera, alpha); w > 0) landmarks.emplace_back(lp, w);
    SolveArena arena(window.size() * 16 + cameras.size() * 8 + landmarks.size());
    auto* ordering = new ceres::ParameterBlockOrdering;
    const auto block = [&](double* original, int size, ceres::Manifold* manifold, int group) {
      double* copy = arena.add(original, size);
      problem.AddParameterBlock(copy, size, manifold);
      ordering->AddElementToGroup(copy, group);
      return copy;
    };
    for (auto& f : window) {
      block(f->pose.data(), 7, pose_manifold.get(), 1);
      block(f->sb.data(), 9, nullptr, 1);
    }
    for (std::size_t c = 0; c < cameras.size(); ++c) {
      double* e = block(ext[c].data(), 7, pose_manifold.get(), 1);
      double* d = block(&td[c], 1, nullptr, 1);
      if (!opt.estimate_extrinsics) problem.SetParameterBlockConstant(e);
      if (!opt.estimate_time_offset) problem.SetParameterBlockConstant(d);
    }
    for (auto& [l, w] : landmarks) block(&l->inv_depth, 1, nullptr, 0);
    const auto at = [&](double* original) { return arena.copyOf(original); };
    if (prior) {
      std::vector<double*> blocks;
      for (double* b : prior_blocks) blocks.push_back(at(b));
      problem.AddResidualBlock(prior.get(), nullptr, blocks);
    }
    for (auto& f : window)
      if (f->at_rest) {
        costs.push_back(std::unique_ptr<ceres::CostFunction>(ZeroVelocityFactor::create(0.01)));
        problem.AddResidualBlock(costs.back().get(), nullptr, at(f->sb.data()));
      }
    if (state_prior && window.front()->id == state_prior_frame)
      problem.AddResidualBlock(state_prior.get(), nullptr, at(window.front()->pose.data()),
                               at(window.front()->sb.data()));
    for (std::size_t k = 1; k < window.size(); ++k) {
      Frame& a = *window[k - 1];
      Frame& b = *window[k];
      costs.push_back(std::unique_ptr<ceres::CostFunction>(ImuFactor::create(*b.pre)));
      problem.AddResidualBlock(costs.back().get(), nullptr, at(a.pose.data()), at(a.sb.data()), at(b.pose.data()),
                               at(b.sb.data()));
    }
    for (auto& [lp, w] : landmarks) {
      Landmark& l = *lp;
      Frame* host = frameById(l.obs.front().frame);
      const auto slot = static_cast<std::size_t>(l.camera);
      for (std::size_t k = 1; k < l.obs.size(); ++k) {
        Frame* target = frameById(l.obs[k].frame);
        costs.push_back(bearingFactor(l, k, w));
        problem.AddResidualBlock(costs.back().get(), loss.get(), at(host->pose.data()), at(target->pose.data()),
                                 at(ext[slot].data()), at(&l.inv_depth), at(&td[slot]));
      }
    }
    ceres::Solver::Options so;
    so.linear_solver_type = ceres::DENSE_SCHUR;
    so.linear_solver_ordering.reset(ordering);
    so.trust_region_strategy_type = ceres::DOGLEG;
    so.max_num_iterations = opt.max_iterations;
    // Warm-started from the last frame's solution, the window is usually within a percent of
    // its optimum after one step; the hand-over from the initializer is not, and converges
    // to Ceres' default tolerance.
    so.function_tolerance = settle ? 1e-6 : opt.function_tolerance;
    so.max_solver_time_in_seconds = opt.max_solver_time_s;
    so.num_threads = opt.num_threads;
    so.minimizer_progress_to_stdout = false;
    so.logging_type = ceres::SILENT;
    ceres::Solver::Summary summary;
    ceres::Solve(so, &problem, &summary);
    arena.writeBack();
    st.iterations = static_cast<int>(summary.iterations.size());
    st.wall_ms = wallMs() - w0;
    st.cpu_ms = cpuMs() - c0;
    return st;
  }

  // The angle between observation `o` of landmark `l` and the ray to its point X (world),
  // in pixels at the camera's focal length.
  double reprojectionErrorPx(const Landmark& l, const Observation& o, const Vec3& X, const CameraPoseFn& pose) const {
    const Vec3 x = (pose(o.frame, l.camera).inverse() * X).normalized();
    return focal[static_cast<std::size_t>(l.camera)] * (x - o.bearing).norm();
  }

  // The median reprojection error of the newest frame's landmarks with depth [px at the
  // focal length]; 0 with fewer than 10 of them (no telling).
  double newestMedianErrorPx() {
    std::vector<double> errs;
    const auto pose = cameraPose();
    const std::uint64_t newest = window.back()->id;
    for (const auto& [id, l] : features.landmarks()) {
      if (!l.has_depth || l.obs.size() < 2 || l.obs.back().frame != newest) continue;
      errs.push_back(reprojectionErrorPx(l, l.obs.back(), features.worldPoint(l, pose), pose));
    }
    if (errs.size() < 10) return 0;
    const auto mid = errs.begin() + static_cast<std::ptrdiff_t>(errs.size() / 2);
    std::nth_element(errs.begin(), mid, errs.end());
    return *mid;
  }

  // Removes landmarks behind or too close to their host, and those whose reprojection
  // error somewhere exceeds the threshold.
  // Returns how many landmarks with depth seen in the newest frame it removed for their
  // reprojection error and kept: the failure test's evidence. A depth out of range is
  // triangulation's failure, not the state's: a landmark that pixel noise triangulated with no
  // baseline (a stand) goes behind the camera or to infinity when the first frames in motion
  // see it (synthetic tracks on the real V1_01 IMU, 16 seeds x 30 s: 12 of the 33 landmarks
  // of a takeoff's 5 frames, all such, and "vision and the IMU disagree" reset it).
  std::pair<int, int> removeOutliers() {
    int removed = 0, kept = 0;
    const std::uint64_t newest = window.empty() ? 0 : window.back()->id;
    const auto pose = cameraPose();
    const double min_inv = 1.0 / opt.max_depth_m, max_inv = 1.0 / opt.min_depth_m;
    for (auto it = features.landmarks().begin(); it != features.landmarks().end();) {
      Landmark& l = it->second;
      bool bad = false, out_of_range = false;
      if (l.has_depth) {
        if (!(l.inv_depth > min_inv && l.inv_depth < max_inv)) {
          bad = out_of_range = true;
        } else {
          const Vec3 X = features.worldPoint(l, pose);
          for (std::size_t k = 1; k < l.obs.size() && !bad; ++k)
            bad = reprojectionErrorPx(l, l.obs[k], X, pose) > opt.outlier_threshold_px;
        }
      }
      if (l.has_depth && l.obs.back().frame == newest && !out_of_range) ++(bad ? removed : kept);
      it = bad ? features.landmarks().erase(it) : std::next(it);
    }
    return {removed, kept};
  }

  void repropagateIfNeeded() {
    for (std::size_t k = 1; k < window.size(); ++k) {
      const Frame& a = *window[k - 1];
      Frame& b = *window[k];
      if (b.pre->needsRepropagation(a.ba(), a.bg())) b.pre->repropagate(a.ba(), a.bg());
    }
  }

  // ---- marginalization -----------------------------------------------------------------
  void marginalizeOldest() {
    Frame& old = *window.front();
    Frame& next = *window[1];
    Marginalizer m;
    for (auto& f : window) m.setManifold(f->pose.data(), 7, pose_manifold.get());
    for (auto& e : ext) m.setManifold(e.data(), 7, pose_manifold.get());
    std::vector<std::unique_ptr<ceres::CostFunction>> costs;
    if (prior) m.addResidual(prior.get(), nullptr, prior_blocks);
    if (state_prior && old.id == state_prior_frame) m.addResidual(state_prior.get(), nullptr, {old.pose.data(), old.sb.data()});
    costs.push_back(std::unique_ptr<ceres::CostFunction>(ImuFactor::create(*next.pre)));
    m.addResidual(costs.back().get(), nullptr, {old.pose.data(), old.sb.data(), next.pose.data(), next.sb.data()});
    std::set<double*> drop = {old.pose.data(), old.sb.data()};
    const auto alpha = cameraWeights();
    for (auto& [id, l] : features.landmarks()) {
      if (!l.has_depth || l.obs.size() < 2 || l.obs.front().frame != old.id) continue;
      const double w = sqrtWeight(l.camera, alpha);
      if (w <= 0) continue;
      const auto slot = static_cast<std::size_t>(l.camera);
      for (std::size_t k = 1; k < l.obs.size(); ++k) {
        Frame* target = frameById(l.obs[k].frame);
        if (!target->keyframe) continue;  // only keyframes enter the prior
        costs.push_back(bearingFactor(l, k, w));
        m.addResidual(costs.back().get(), loss.get(),
                      {old.pose.data(), target->pose.data(), ext[slot].data(), &l.inv_depth, &td[slot]});
      }
      drop.insert(&l.inv_depth);
    }
    m.marginalize(drop);
    prior.reset(m.makePriorFactor());
    prior_blocks = m.keptBlocks();
    if (state_prior && old.id == state_prior_frame) state_prior.reset();
    // The final estimates of what leaves.
    finalized_keyframes.push_back(old.state());
    const auto pose = cameraPose();
    for (const auto& [id, l] : features.landmarks())
      if (l.has_depth && l.obs.front().frame == old.id && l.obs.size() >= 3)
        finalized_points.push_back({l.id, l.camera, static_cast<int>(l.obs.size()), features.worldPoint(l, pose), old.t});
    features.removeFrame(old.id, pose);
    window.pop_front();
  }

  // ---- failure detection ---------------------------------------------------------------
  std::string detectFailure(const Frame& f, double max_gap) {
    if (max_gap > opt.max_imu_gap_s) {
      // An IMU gap the cameras can carry (estimator.max_imu_bridge_s): the frame's interval
      // carries the unknown motion's noise (Preintegration::add), so vision sets its motion,
      // which it can where one camera alone has enough landmarks to place the frame.
      if (max_gap > opt.longestCarriedImuGap())
        return fmt::format("IMU gap of {:.3f} s before this frame (more than estimator.{} = {})", max_gap,
                           opt.longestCarriedImuGapKey(), opt.longestCarriedImuGap());
      const std::vector<int> seen = trackedPerCamera(f, true);
      const int most = *std::max_element(seen.begin(), seen.end());
      if (most < opt.min_tracked_landmarks)
        return fmt::format("IMU gap of {:.3f} s before this frame (more than estimator.max_imu_gap_s = {}) and too few "
                           "landmarks to bridge it on vision ({} in the best camera, estimator.min_tracked_landmarks = {})",
                           max_gap, opt.max_imu_gap_s, most, opt.min_tracked_landmarks);
    }
    if (f.ba().norm() > opt.max_accel_bias)
      return fmt::format("accelerometer bias {:.2f} m/s^2 beyond estimator.max_accel_bias", f.ba().norm());
    if (f.bg().norm() > opt.max_gyro_bias)
      return fmt::format("gyroscope bias {:.3f} rad/s beyond estimator.max_gyro_bias", f.bg().norm());
    const Pose T = fromBlock(f.pose);
    const double dp = (T.p() - f.predicted.p()).norm();
    if (dp > opt.max_position_jump_m)
      return fmt::format("position jumped {:.2f} m from the IMU prediction (estimator.max_position_jump_m)", dp);
    const double dr = quat::angularDistance(T.q(), f.predicted.q()) * 180.0 / M_PI;
    if (dr > opt.max_rotation_jump_deg)
      return fmt::format("rotation jumped {:.1f} deg from the IMU prediction (estimator.max_rotation_jump_deg)", dr);
    // Vision rejected: the outlier test keeps throwing away what the cameras see, because the
    // state no longer fits them (the IMU carried it off; vision alone would have stopped it).
    if (outlier_history.size() == kOutlierFrames) {
      int removed = 0, total = 0;
      for (const auto& [r, k] : outlier_history) removed += r, total += r + k;
      if (total >= 30 && removed > opt.max_outlier_share * total)
        return fmt::format("the outlier test rejected {} of the {} landmarks of the last {} frames (more than "
                           "estimator.max_outlier_share = {}): vision and the IMU disagree",
                           removed, total, kOutlierFrames, opt.max_outlier_share);
    }
    return {};
  }

  // Whether every camera has fewer than min_tracked_landmarks in `per_camera`.
  bool fewInEveryCamera(const std::vector<int>& per_camera) const {
    return std::all_of(per_camera.begin(), per_camera.end(), [&](int k) { return k < opt.min_tracked_landmarks; });
  }

  // The blind spell's clock, run by each frame that passed the other failure tests; `blind`:
  // too few tracked features (seen before, with or without depth) in every camera. The reason
  // once the spell is longer than max_blind_time_s, else empty.
  std::string blindSpellFailure(const Frame& f, bool blind) {
    if (!blind) {
      blind_since.reset();
      blind_grace_used = false;
    } else if (!blind_since) {
      blind_since = f.t;
    } else if (toSeconds(f.t - *blind_since) > opt.max_blind_time_s) {
      // The first frame back from a black-out holds only new corners, which no earlier frame
      // saw: the cameras see, and the next frame says whether they track. It gets that frame
      // once per blind spell (a 3 s black-out on the helmet's 24.5 Hz cameras ended on the
      // frame that passed the limit, and reset).
      if (blind_grace_used || fewInEveryCamera(newPerCamera(f)))
        return fmt::format("fewer than {} tracked landmarks in every camera for {:.1f} s (estimator.max_blind_time_s)",
                           opt.min_tracked_landmarks, toSeconds(f.t - *blind_since));
      blind_grace_used = true;
    }
    return {};
  }

  // Says when the estimate starts to run on vision across an IMU gap and, at the first frame
  // the IMU covers again, how long that was.
  void noteBridging(Timestamp prev_t, double uncovered_s) {
    if (uncovered_s > 0 && !bridging_since) {
      bridging_since = prev_t;
      spdlog::warn("estimator: IMU gap after t={}: the cameras carry the estimate until the IMU is back",
                   formatSeconds(prev_t));
    } else if (uncovered_s == 0 && bridging_since) {
      spdlog::info("estimator: IMU gap bridged on vision from t={} to t={} ({:.3f} s)", formatSeconds(*bridging_since),
                   formatSeconds(prev_t), toSeconds(prev_t - *bridging_since));
      bridging_since.reset();
    }
  }

  // ---- per frame -----------------------------------------------------------------------
  Timestamp stateTime(const FrontendFrame& frame) const { return rig.stateTime(frame); }

  void addObservations(Frame& f, const FrontendFrame& frame) {
    for (const auto& cf : frame.cameras) {
      const int slot = slotOf(cf.camera);
      if (slot < 0) continue;
      const Timestamp t_img = cf.t;  // on the IMU clock (the configured offset is the reader's)
      for (const auto& ft : cf.features) {
        if (!ft.bearing.allFinite() || ft.bearing.norm() < 0.5) continue;
        features.add(f.id, slot, ft.id, ft.bearing, ft.pixel, t_img);
      }
    }
  }

  // Zero-velocity detection: the images do not move (rotation removed, against the previous
  // frame), the IMU is quiet and the estimate is already slow. Without it a standing rig,
  // whose features never get parallax to be triangulated, drifts on the IMU alone.
  bool atRest(const Frame& cur) {
    // (Across an IMU gap the samples are held or interpolated: quiet, but not at rest.)
    if (window.size() < 2 || cur.v().norm() > 0.2 || cur.pre->uncoveredTime() > 0) return false;
    const Frame& prev = *window[window.size() - 2];
    int common = 0;
    for (const auto& [id, l] : features.landmarks())
      if (l.obs.size() >= 2 && l.obs.back().frame == cur.id && l.obs[l.obs.size() - 2].frame == prev.id) ++common;
    if (common < 20 || parallaxPx(prev, cur) > 0.3) return false;
    // The IMU since the previous window frame (the buffer before it is gone).
    const ImuStats st = imuStats(cur.pre->samples());
    if (st.count < 5) return false;
    return st.gyro_std < config.initializer.static_max_gyro_std && st.accel_std < config.initializer.static_max_accel_std;
  }

  // The first window: the initializer's earlier frames (if any), then this one, each with
  // its state; a prior on the oldest fixes the gauge.
  void startWindow(const Initialization& init, const FrontendFrame& frame, Timestamp t) {
    std::vector<std::pair<const FrontendFrame*, NavState>> frames;
    for (const auto& [f, s] : init.history) frames.push_back({&f, s});
    NavState last = init.state;
    last.t = t;
    frames.push_back({&frame, last});
    for (std::size_t k = 0; k < frames.size(); ++k) {
      auto f = std::make_unique<Frame>();
      f->id = next_frame_id++;
      f->t = frames[k].second.t;
      f->keyframe = true;
      setState(*f, frames[k].second);
      f->predicted = frames[k].second.T_world_body;
      if (!window.empty()) {
        f->pre = preintegrate(window.back()->t, f->t, window.back()->ba(), window.back()->bg(), nullptr);
      }
      addObservations(*f, *frames[k].first);
      window.push_back(std::move(f));
    }
    const NavState& s0 = frames.front().second;
    state_prior.reset(
        StatePriorFactor::create(s0.T_world_body, s0.v_world, s0.bias_accel, s0.bias_gyro, init.sigmas));
    state_prior_frame = window.front()->id;
    if (window.size() > 1) {
      FeatureManager::Limits lim = triangulationLimits();
      features.triangulate(cameraPose(), lim);
      optimize(/*settle=*/true);
      removeOutliers();
    }
  }

  FeatureManager::Limits triangulationLimits() const {
    FeatureManager::Limits lim;
    lim.min_depth = opt.min_depth_m;
    lim.max_depth = opt.max_depth_m;
    const double f_max = *std::max_element(focal.begin(), focal.end());
    lim.min_parallax_rad = opt.min_triangulation_parallax_px / f_max;
    lim.max_ray_error_rad = opt.outlier_threshold_px / f_max;
    return lim;
  }

  EstimatorFrameResult addFrame(const FrontendFrame& frame) {
    const double w0 = wallMs(), c0 = cpuMs();
    EstimatorFrameResult res;
    const Timestamp t = stateTime(frame);
    res.t = t;
    res.tracked.assign(cameras.size(), 0);
    if (t <= last_frame_t) {
      ++dropped_frames;
      spdlog::warn("estimator: frame at t={} is not after the previous one (t={}); dropped", formatSeconds(t),
                   formatSeconds(last_frame_t));
      return res;
    }
    if (imu.empty() || imu.front().t > t) {
      last_frame_t = t;
      return res;  // no IMU before this frame yet
    }
    if (!initialized) {
      last_frame_t = t;
      // Not inside or at the end of an IMU gap: the first interval would fail at once.
      const bool covered = std::any_of(imu.rbegin(), imu.rend(), [&](const ImuSample& s) {
        return s.t <= t && toSeconds(t - s.t) <= opt.max_imu_gap_s;
      });
      if (!covered) return res;
      std::optional<Initialization> init = init_source ? init_source(t, frame, imu) : std::nullopt;
      if (!init) return res;
      // A start after a reset comes in the initializer's world frame; it continues from the
      // last good estimate, carried on the IMU to the start's first frame, so that the output
      // neither jumps back to where the rig was when nothing was estimated any more nor turns.
      if (last_good && init->source != "groundtruth") continueFrom(*init, deadReckoned(*last_good, firstState(*init).t));
      startWindow(*init, frame, t);
      initialized = true;
      res.initialized = res.just_initialized = true;
      res.init_source = init->source;
      res.state = window.back()->state();
      res.keyframe = true;
      spdlog::info("estimator initialised at t={} ({})", formatSeconds(t), init->source);
      resetPropagation();
      pruneImu();
      res.wall_ms = wallMs() - w0;
      res.cpu_ms = cpuMs() - c0;
      return res;
    }
    // Preintegrate and predict.
    const Frame& last = *window.back();
    double max_gap = 0;
    auto f = std::make_unique<Frame>();
    f->id = next_frame_id++;
    f->t = t;
    f->pre = preintegrate(last.t, t, last.ba(), last.bg(), &max_gap);
    const double uncovered_s = f->pre->uncoveredTime();  // this frame's own, before a merge
    const Timestamp prev_t = last.t;
    Vec3 p, v;
    Quat q;
    const Pose Tl = fromBlock(last.pose);
    f->pre->predict(Tl.p(), Tl.q(), last.v(), p, q, v);
    f->predicted = Pose(q, p);
    setState(*f, {t, f->predicted, v, last.ba(), last.bg()});
    last_frame_t = t;
    addObservations(*f, frame);
    window.push_back(std::move(f));
    Frame& cur = *window.back();

    // Keyframe: enough rotation-compensated parallax against the last keyframe, too few
    // tracks to rely on, or max_keyframe_interval_s since the last one. Without that limit a
    // stand made no keyframe: each dropped frame's interval was re-integrated with the next
    // (0.24 ms more per frame for each second stood), the tracks begun during the stand kept
    // only their newest observation (a turnover of 2 % a frame counted as blind after 8 s,
    // and reset), and after 120 s the takeoff's first frames hung on one 120 s interval
    // (jumped 1 m, reset). In motion keyframes come sooner (euroc-like, helmet: the same
    // bits with the limit).
    const Frame* last_key = nullptr;
    for (auto it = window.rbegin() + 1; it != window.rend(); ++it)
      if ((*it)->keyframe) {
        last_key = it->get();
        break;
      }
    const std::vector<int> per_camera = trackedPerCamera(cur, false);
    const int tracked = std::accumulate(per_camera.begin(), per_camera.end(), 0);
    cur.at_rest = atRest(cur);  // against the previous frame, before it may go
    cur.keyframe = !last_key || tracked < opt.keyframe_min_tracked || parallaxPx(*last_key, cur) >= opt.keyframe_parallax_px ||
                   (opt.max_keyframe_interval_s > 0 && toSeconds(cur.t - last_key->t) >= opt.max_keyframe_interval_s);
    // Leaving rest, the last frame at rest stays, as a keyframe. Before the time limit a stand
    // made no keyframe, and each frame at rest gave way to the next, its zero-velocity factor
    // with it: at the takeoff the window was [the keyframe before the stand, the newest frame],
    // the newest frame's velocity one IMU interval over the whole stand away, and the IMU's
    // accelerometer bias, which a stand does not show, carried it off (synthetic tracks on the
    // real V1_01 IMU, 4 s stand: 4 cm/s off within 0.2 s, and "vision and the IMU disagree"
    // reset it on 6 of 8 seeds). Kept, the motion starts from a frame held at rest, one frame
    // interval back (with the limit the last keyframe is at most 0.5 s back; the rule still
    // gains 0.1-0.3 cm on 5 of those seeds).
    if (window.size() >= 3 && window[window.size() - 2]->at_rest && !cur.at_rest)
      window[window.size() - 2]->keyframe = true;
    if (window.size() >= 3 && !window[window.size() - 2]->keyframe) dropSecondNewest();

    features.triangulate(cameraPose(), triangulationLimits());

    SolveStats st = optimize();
    // Warm-started, the solve stops when a step changes the whole window's cost by less than
    // 1 %; a newest frame that the IMU's prediction left off (a real IMU's error) hardly shows
    // in that cost under the robust loss, and one step leaves it off. Where its landmarks
    // say so, the solve goes on to convergence (the real V1_01 IMU trusted at its datasheet's
    // noise: on 3 % of the frames; at the noise its samples show, 0-2.5 %, changing the ATE
    // by 0.02 cm at most; the synthesized IMUs of euroc-like and the helmet: never).
    if (opt.settle_error_px == 0 || newestMedianErrorPx() > opt.settle_error_px) {
      const SolveStats more = optimize(/*settle=*/true);
      st.iterations += more.iterations;
      st.wall_ms += more.wall_ms;
      st.cpu_ms += more.cpu_ms;
      res.settled = true;
    }
    res.optimized = true;
    res.iterations = st.iterations;
    res.solve_wall_ms = st.wall_ms;
    res.solve_cpu_ms = st.cpu_ms;
    // At rest the zero-velocity factor holds the state, and the only landmarks with depth are
    // the few that pixel noise triangulated with no baseline: what the outlier test rejects of
    // them says nothing about vision and the IMU, and the failure test pools only frames in
    // motion (synthetic tracks on the real V1_01 IMU, standing: 3-8 such landmarks a frame, 13
    // of 43 rejected over 5 frames, and "vision and the IMU disagree" reset it 2.5 s into the
    // stand).
    const auto outliers = removeOutliers();
    if (cur.at_rest) outlier_history.clear();
    else outlier_history.push_back(outliers);
    if (outlier_history.size() > kOutlierFrames) outlier_history.pop_front();
    repropagateIfNeeded();

    Frame& newest = *window.back();
    res.tracked = trackedPerCamera(newest, true);
    std::string failure = detectFailure(newest, max_gap);
    if (failure.empty()) {
      res.blind = fewInEveryCamera(trackedPerCamera(newest, false));
      failure = blindSpellFailure(newest, res.blind);
    }
    if (!failure.empty()) {
      res.failure = failure;
      res.state = newest.state();
      reset(failure, t);
      res.wall_ms = wallMs() - w0;
      res.cpu_ms = cpuMs() - c0;
      return res;
    }
    noteBridging(prev_t, uncovered_s);
    res.imu_bridged_s = uncovered_s;
    res.initialized = true;
    res.keyframe = newest.keyframe;
    res.at_rest = newest.at_rest;
    res.accel_noise_density = newest.pre->noise().accel_noise_density;
    res.gyro_noise_density = newest.pre->noise().gyro_noise_density;
    res.state = newest.state();
    last_good = res.state;
    int kf = 0;
    for (const auto& w : window) kf += w->keyframe;
    if (newest.keyframe && kf > opt.window_size) marginalizeOldest();
    for (const auto& [id, l] : features.landmarks()) res.landmarks += l.has_depth;
    resetPropagation();
    pruneImu();
    res.wall_ms = wallMs() - w0;
    res.cpu_ms = cpuMs() - c0;
    return res;
  }

  std::optional<ImuRateState> addImu(const ImuSample& s) {
    if (!imu.empty() && s.t <= imu.back().t) {
      if (++dropped_imu <= 5 || dropped_imu % 1000 == 0)
        spdlog::warn("estimator: IMU sample at t={} is not after the previous one (t={}); dropped ({} so far)",
                     formatSeconds(s.t), formatSeconds(imu.back().t), dropped_imu);
      return std::nullopt;
    }
    // Non-finite or beyond the sensor's range (imu.gyroscope_range, imu.accelerometer_range):
    // one such sample integrated would throw the state kilometres off, and the IMU prediction
    // it spoils is what the failure test compares with.
    if (const std::string why = config.imu.implausible(s.gyro, s.accel); !why.empty()) {
      if (++implausible_imu <= 5 || implausible_imu % 1000 == 0)
        spdlog::warn("estimator: IMU sample at t={} dropped: {} ({} so far)", formatSeconds(s.t), why, implausible_imu);
      return std::nullopt;
    }
    imu.push_back(s);
    noise_meter.add(s);
    if (!initialized) {
      // Keep a bounded history for the next initialisation attempt.
      while (imu.size() > 2 && toSeconds(imu.back().t - imu.front().t) > 30.0) imu.pop_front();
    }
    if (!prop || !prop_last || s.t <= prop->t || !advancePropagation(s)) return std::nullopt;
    return ImuRateState{*prop, dead_reckon_until.has_value() || blind_since.has_value()};
  }
};

Estimator::Estimator(const Config& config, std::vector<int> cameras)
    : impl_(std::make_unique<Impl>(config, std::move(cameras))) {}
Estimator::~Estimator() = default;
void Estimator::setInitSource(InitSource source) { impl_->init_source = std::move(source); }
std::optional<ImuRateState> Estimator::addImu(const ImuSample& s) { return impl_->addImu(s); }
EstimatorFrameResult Estimator::addFrame(const FrontendFrame& frame) { return impl_->addFrame(frame); }
bool Estimator::initialized() const { return impl_->initialized; }
std::optional<Vec3> Estimator::gyroBias() const {
  if (!impl_->initialized || impl_->window.empty()) return std::nullopt;
  return impl_->window.back()->bg();
}
std::vector<NavState> Estimator::takeFinalizedKeyframes() { return std::exchange(impl_->finalized_keyframes, {}); }
std::vector<NavState> Estimator::windowKeyframes() const {
  std::vector<NavState> out;
  for (const auto& f : impl_->window)
    if (f->keyframe) out.push_back(f->state());
  return out;
}
std::vector<MapPoint> Estimator::takeFinalizedPoints() { return std::exchange(impl_->finalized_points, {}); }
std::vector<MapPoint> Estimator::windowPoints() const {
  std::vector<MapPoint> out;
  if (!impl_->initialized) return out;
  const auto pose = impl_->cameraPose();
  for (const auto& [id, l] : impl_->features.landmarks())
    if (l.has_depth && l.obs.size() >= 3)
      if (const Frame* host = impl_->frameById(l.obs.front().frame))
        out.push_back({l.id, l.camera, static_cast<int>(l.obs.size()), impl_->features.worldPoint(l, pose), host->t});
  return out;
}
int Estimator::resets() const { return impl_->resets; }
std::vector<double> Estimator::timeOffsets() const { return impl_->td; }
std::vector<Pose> Estimator::extrinsics() const {
  std::vector<Pose> out;
  for (const auto& e : impl_->ext) out.push_back(fromBlock(e));
  return out;
}

}  // namespace mcvio
