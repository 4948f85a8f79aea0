#include "mcvio/pipeline/pipeline.hpp"

#include "run_loop.hpp"

#include <fmt/format.h>
#include <spdlog/spdlog.h>

#include <atomic>
#include <chrono>
#include <condition_variable>
#include <cstdio>
#include <exception>
#include <map>
#include <mutex>
#include <nlohmann/json.hpp>
#include <thread>
#include <variant>

#include "mcvio/core/bounded_queue.hpp"
#include "mcvio/core/error.hpp"
#include "mcvio/estimator/initialization/initializer.hpp"
#include "mcvio/eval/cloud_eval.hpp"
#include "mcvio/eval/trajectory_eval.hpp"
#include "mcvio/frontend/frontend.hpp"
#include "mcvio/io/calibration_import.hpp"
#include "mcvio/io/euroc_reader.hpp"
#include "mcvio/io/point_cloud_io.hpp"
#include "mcvio/io/trajectory_io.hpp"

namespace mcvio {

namespace fs = std::filesystem;

StreamFault parseStreamFault(const std::string& text, const Config& config) {
  std::vector<std::string> parts;
  std::size_t start = 0;
  for (std::size_t i = 0; i <= text.size(); ++i)
    if (i == text.size() || text[i] == ':') {
      parts.push_back(text.substr(start, i - start));
      start = i + 1;
    }
  auto number = [&](const std::string& s) {
    try {
      std::size_t used = 0;
      const double v = std::stod(s, &used);
      if (used == s.size()) return v;
    } catch (const std::exception&) {
    }
    throw Error("--fault " + text, "'" + s + "' is not a number of seconds");
  };
  StreamFault f;
  if (parts.size() == 3 && parts[0] == "imu-gap") {
    f.kind = StreamFault::Kind::ImuGap;
    f.from_s = number(parts[1]);
    f.to_s = number(parts[2]);
  } else if (parts.size() == 4 && (parts[0] == "drop" || parts[0] == "black" || parts[0] == "freeze")) {
    f.kind = parts[0] == "drop"    ? StreamFault::Kind::DropCamera
             : parts[0] == "black" ? StreamFault::Kind::BlackCamera
                                   : StreamFault::Kind::FreezeCamera;
    f.camera = -1;
    for (std::size_t c = 0; c < config.cameras.size(); ++c)
      if (config.cameras[c].name == parts[1] || std::to_string(c) == parts[1]) f.camera = static_cast<int>(c);
    if (f.camera < 0) throw Error("--fault " + text, "no camera '" + parts[1] + "' in the config");
    f.from_s = number(parts[2]);
    f.to_s = number(parts[3]);
  } else {
    throw Error("--fault " + text, "expected drop:CAM:FROM:TO, black:CAM:FROM:TO, freeze:CAM:FROM:TO or imu-gap:FROM:TO");
  }
  if (!(f.to_s > f.from_s)) throw Error("--fault " + text, "the span must end after it starts");
  return f;
}

std::optional<NavState> groundTruthAt(const std::vector<GroundTruthState>& gt, Timestamp t) {
  if (gt.empty() || t < gt.front().t || t > gt.back().t) return std::nullopt;
  auto it = std::lower_bound(gt.begin(), gt.end(), t, [](const GroundTruthState& s, Timestamp x) { return s.t < x; });
  NavState s;
  s.t = t;
  if (it->t == t || it == gt.begin()) {
    s.T_world_body = it->T_world_body;
    s.v_world = it->v_world;
  } else {
    const auto& a = *(it - 1);
    // Interpolate across at most two rows of a 20 Hz ground truth (EuRoC's recomputed one has
    // rows 50.0001 ms apart), not across a gap in it.
    if (toSeconds(it->t - a.t) > 0.1) return std::nullopt;
    const double f = static_cast<double>(t - a.t) / static_cast<double>(it->t - a.t);
    s.T_world_body = interpolate(a.T_world_body, it->T_world_body, f);
    s.v_world = a.v_world + f * (it->v_world - a.v_world);
  }
  s.bias_accel = it->bias_accel;
  s.bias_gyro = it->bias_gyro;
  return s;
}

std::string RunSummary::json() const {
  auto stat = [](const Summary& s) { return nlohmann::json{{"median", s.median}, {"p95", s.p95}, {"mean", s.mean}}; };
  nlohmann::json j;
  j["dataset"] = dataset;
  if (!groundtruth.empty()) j["groundtruth"] = groundtruth;
  j["frontend"] = frontend;
  j["frontend_profile"] = frontend_profile.empty() ? nlohmann::json(nullptr) : nlohmann::json(frontend_profile);
  j["cameras"] = cameras;
  j["frames"] = frames;
  j["estimated_frames"] = estimated_frames;
  j["keyframes"] = keyframes;
  j["optimizations"] = optimizations;
  j["initialized_at_s"] = initialized_at_s ? nlohmann::json(*initialized_at_s) : nlohmann::json(nullptr);
  j["init_source"] = init_source;
  j["dropped_frames"] = dropped_frames;
  j["repeated_images"] = repeated_images;
  j["failures"] = failures;
  j["imu_gaps_bridged"] = imu_gaps_bridged;
  j["imu_bridged_s"] = imu_bridged_s;
  j["blind_spells"] = blind_spells;
  j["blind_s"] = blind_s;
  j["rest_spells"] = rest_spells;
  j["rest_s"] = rest_s;
  j["imu_noise_density"] = {{"accelerometer", {{"configured", accel_noise_configured}, {"used_median", accel_noise_used}}},
                            {"gyroscope", {{"configured", gyro_noise_configured}, {"used_median", gyro_noise_used}}},
                            {"raised", imuNoiseRaised()}};
  j["duration_s"] = duration_s;
  j["wall_s"] = wall_s;
  j["realtime_factor"] = realtime_factor;
  j["frontend_cpu_ms_per_frame"] = stat(frontend_cpu_ms_per_frame);
  j["frontend_wall_ms_per_frame"] = stat(frontend_wall_ms_per_frame);
  nlohmann::json per_cam = nlohmann::json::array();
  for (std::size_t c = 0; c < frontend_cpu_ms_per_camera.size(); ++c)
    per_cam.push_back({{"camera", cameras[c]}, {"cpu_ms", stat(frontend_cpu_ms_per_camera[c])}});
  j["frontend_per_camera"] = per_cam;
  j["backend_ms_per_optimization"] = stat(backend_ms_per_optimization);
  j["backend_cpu_ms_per_optimization"] = stat(backend_cpu_ms_per_optimization);
  j["backend_ms_per_frame"] = stat(backend_ms_per_frame);
  j["latency_ms"] = stat(latency_ms);
  if (ate_rmse_m) {
    j["ate_rmse_m"] = *ate_rmse_m;
    j["ate_pairs"] = ate_pairs;
    j["ate_alignment"] = "posyaw";
    nlohmann::json seg = nlohmann::json::array();
    for (const auto& g : ate_stretches)
      seg.push_back({{"from_s", g.from_s}, {"to_s", g.to_s}, {"rmse_m", g.rmse_m}, {"pairs", g.pairs}});
    j["ate_stretches"] = seg;
  }
  j["map_points"] = map_points;
  if (cloud)
    j["cloud"] = {{"points", cloud->points},
                  {"registered", cloud->registered},
                  {"registered_share", cloud->points ? double(cloud->registered) / double(cloud->points) : 0.0},
                  {"unaligned", cloud->unaligned},
                  {"max_dist_m", kCloudMaxDistM},
                  {"rmse_m", cloud->rmse_m},
                  {"median_m", cloud->median_m},
                  {"icp", {{"registered", cloud->icp_registered}, {"rmse_m", cloud->icp_rmse_m}}}};
  if (loop)
    j["loop"] = {{"keyframes", loop->keyframes},
                 {"closures", loop->closures},
                 {"rejected", loop->rejected},
                 {"dropped", loop->dropped},
                 {"solve_ms", loop->solve_ms},
                 {"database_mb", loop->database_mb},
                 {"ate_rmse_m", loop->ate_rmse_m ? nlohmann::json(*loop->ate_rmse_m) : nlohmann::json(nullptr)}};
  else
    j["loop"] = nullptr;
  return j.dump(2);
}

namespace {

using Clock = std::chrono::steady_clock;

// A line-buffered text output that is flushed as it goes (kept if the run stops early).
class StreamFile {
 public:
  StreamFile() = default;
  explicit StreamFile(const fs::path& path) : path_(path), f_(std::fopen(path.string().c_str(), "w")) {
    if (!f_) throw Error(path.string(), "cannot write file");
  }
  StreamFile(const StreamFile&) = delete;
  StreamFile& operator=(const StreamFile&) = delete;
  ~StreamFile() {
    if (f_) std::fclose(f_);
  }
  template <typename... A>
  void line(fmt::format_string<A...> f, A&&... a) {
    if (!f_) return;
    const std::string s = fmt::format(f, std::forward<A>(a)...);
    std::fputs(s.c_str(), f_);
    std::fputc('\n', f_);
    std::fflush(f_);
  }

 private:
  fs::path path_;
  std::FILE* f_ = nullptr;
};

std::string tumLine(Timestamp t, const Pose& T_world_body) {
  const Quat& q = T_world_body.q();
  const Vec3& p = T_world_body.p();
  return fmt::format("{} {:.6f} {:.6f} {:.6f} {:.9f} {:.9f} {:.9f} {:.9f}", formatSeconds(t), p.x(), p.y(), p.z(),
                     q.x(), q.y(), q.z(), q.w());
}
std::string tumLine(const NavState& s) {
  return tumLine(s.t, s.T_world_body);
}

struct FrameMsg {
  FrontendFrame features;
  MultiCameraFrame images;  // kept for loop closure's descriptors (released once used), else empty
  Clock::time_point arrival;
  double frontend_wall_ms = 0, frontend_cpu_ms = 0;
};
using BackendItem = std::variant<ImuSample, FrameMsg>;
struct SourceItem {
  SensorEvent event;
  Clock::time_point arrival;
};

bool inSpan(Timestamp t, Timestamp t0, const StreamFault& f) {
  const double s = toSeconds(t - t0);
  return s >= f.from_s && s < f.to_s;
}

// A frame's front-end figures by camera slot (the run's camera order); zero where a camera
// delivered nothing.
struct FrameCameras {
  std::vector<double> cpu_ms;
  std::vector<int> features;
  std::vector<bool> present;

  FrameCameras(const FrontendFrame& frame, const std::vector<int>& cams)
      : cpu_ms(cams.size(), 0), features(cams.size(), 0), present(cams.size(), false) {
    for (const auto& cf : frame.cameras) {
      const auto slot = static_cast<std::size_t>(std::find(cams.begin(), cams.end(), cf.camera) - cams.begin());
      cpu_ms[slot] = cf.cpu_ms;
      features[slot] = static_cast<int>(cf.features.size());
      present[slot] = true;
    }
  }
};

// The outputs written as the run goes, flushed per line (kept if it stops early); none
// without an output folder.
class RunFiles {
 public:
  RunFiles(const fs::path& out, const std::vector<std::string>& cameras) : out_(out) {
    if (out.empty()) return;
    fs::create_directories(out);
    traj_ = std::make_unique<StreamFile>(out / "trajectory.tum");
    traj_imu_ = std::make_unique<StreamFile>(out / "trajectory_imu.tum");
    vio_ = std::make_unique<StreamFile>(out / "vio.csv");
    states_ = std::make_unique<StreamFile>(out / "states.csv");
    timing_ = std::make_unique<StreamFile>(out / "timing.csv");
    traj_->line("# timestamp[s] tx ty tz qx qy qz qw  (body in the world, every frame)");
    traj_imu_->line("# timestamp[s] tx ty tz qx qy qz qw  (IMU-rate propagation from the newest estimate)");
    vio_->line("#timestamp[ns],p_x,p_y,p_z,q_w,q_x,q_y,q_z,v_x,v_y,v_z");
    states_->line("{}", kEurocStateHeader);
    std::string head = "t_s,frontend_wall_ms,frontend_cpu_ms";
    for (const auto& n : cameras) head += ",cpu_ms_" + n + ",features_" + n + ",tracked_" + n;
    head += ",backend_wall_ms,backend_cpu_ms,solve_wall_ms,solve_cpu_ms,iterations,keyframe,landmarks,latency_ms";
    timing_->line("{}", head);
  }

  // An IMU-rate state, with a mark where a stretch of dead reckoning begins or ends.
  void imuRate(const ImuRateState& s) {
    if (!traj_imu_) return;
    if (s.dead_reckoned && !dead_reckoning_)
      traj_imu_->line("# t={}: dead reckoning: the cameras do not anchor the estimate (every camera blind, or a "
                      "reset); the lines below are the IMU's alone, for estimator.max_blind_time_s at most",
                      formatSeconds(s.state.t));
    else if (!s.dead_reckoned && dead_reckoning_)
      traj_imu_->line("# t={}: the cameras anchor the estimate again", formatSeconds(s.state.t));
    dead_reckoning_ = s.dead_reckoned;
    traj_imu_->line("{}", tumLine(s.state));
  }

  // Marked in both trajectories, so that mcvio eval aligns each stretch of either on its own.
  void reset(Timestamp t, const std::string& reason) {
    for (auto* f : {traj_.get(), traj_imu_.get(), states_.get()})
      if (f)
        f->line("# reset at t={}: {}; the poses below are a new start (mcvio eval aligns them on their own)",
                formatSeconds(t), reason);
  }

  void estimate(const NavState& s) {
    if (!traj_) return;
    traj_->line("{}", tumLine(s));
    const Quat& q = s.T_world_body.q();
    const Vec3& p = s.T_world_body.p();
    const Vec3& v = s.v_world;
    vio_->line("{},{:.6f},{:.6f},{:.6f},{:.9f},{:.9f},{:.9f},{:.9f},{:.6f},{:.6f},{:.6f}", s.t, p.x(), p.y(), p.z(), q.w(),
               q.x(), q.y(), q.z(), v.x(), v.y(), v.z());
    states_->line("{}", eurocStateRow({s.t, s.T_world_body, s.v_world, s.bias_gyro, s.bias_accel}));
  }

  // A frame's stage times and feature counts.
  void timing(const FrameMsg& msg, const FrameCameras& cams, const EstimatorFrameResult& r, double latency_ms) {
    if (!timing_) return;
    std::string row = fmt::format("{},{:.3f},{:.3f}", formatSeconds(r.t), msg.frontend_wall_ms, msg.frontend_cpu_ms);
    for (std::size_t c = 0; c < cams.cpu_ms.size(); ++c)
      row += fmt::format(",{:.3f},{},{}", cams.cpu_ms[c], cams.features[c], c < r.tracked.size() ? r.tracked[c] : 0);
    row += fmt::format(",{:.3f},{:.3f},{:.3f},{:.3f},{},{},{},{:.3f}", r.wall_ms, r.cpu_ms, r.solve_wall_ms, r.solve_cpu_ms,
                       r.iterations, r.keyframe ? 1 : 0, r.landmarks, latency_ms);
    timing_->line("{}", row);
  }

  // The outputs of the run's end: the keyframes' and landmarks' final estimates, the summary.
  void endOfRun(const std::vector<NavState>& keyframes, const std::vector<MapPoint>& points, const RunSummary& summary) {
    if (out_.empty()) return;
    StreamFile kf(out_ / "keyframes.tum");
    kf.line("# timestamp[s] tx ty tz qx qy qz qw  (keyframes, final estimates)");
    for (const auto& k : keyframes) kf.line("{}", tumLine(k));
    // Coloured by camera (as the report draws them) and stamped with their host frame's time,
    // which tells a reader which stretch between resets, so which world frame, a point is in.
    PointCloud cloud;
    for (const auto& p : points) {
      cloud.points.push_back(p.p_world);
      cloud.colors.push_back(cameraColor(p.camera));
      cloud.times.push_back(toSeconds(p.t_host));
    }
    writePly(out_ / "points.ply", cloud);
    StreamFile js(out_ / "summary.json");
    js.line("{}", summary.json());
  }

  // Loop closure's outputs: every frame's pose carried into the corrected world (with the
  // odometry's reset lines) and the loops found.
  void loopClosure(const Trajectory& corrected, const std::vector<Timestamp>& resets,
                   const std::vector<LoopClosure>& loops) {
    if (out_.empty()) return;
    StreamFile traj(out_ / "trajectory_loop.tum");
    traj.line(
        "# timestamp[s] tx ty tz qx qy qz qw  (body in the world, every frame, corrected by loop closure's pose "
        "graph)");
    std::size_t next_reset = 0;
    for (const auto& s : corrected) {
      while (next_reset < resets.size() && resets[next_reset] <= s.t)
        traj.line("# reset at t={}: the poses below are a new start (mcvio eval aligns them on their own)",
                  formatSeconds(resets[next_reset++]));
      traj.line("{}", tumLine(s.t, s.pose));
    }
    StreamFile csv(out_ / "loops.csv");
    csv.line("t_s,t_match_s,matches,inliers,shift_m,turn_deg");
    for (const auto& l : loops)
      csv.line("{},{},{},{},{:.4f},{:.3f}", formatSeconds(l.t), formatSeconds(l.t_match), l.matches, l.inliers,
               l.shift_m, l.turn_deg);
  }

 private:
  fs::path out_;
  std::unique_ptr<StreamFile> traj_, traj_imu_, vio_, states_, timing_;
  bool dead_reckoning_ = false;  // the IMU-rate output's last line was dead reckoning
};

// The estimator's final keyframes and landmarks, taken after every frame (loop closure wants
// them as they come) and kept for the end of the run.
struct FinalEstimates {
  std::vector<NavState> keyframes, new_keyframes;
  std::vector<MapPoint> points, new_points;
  void take(Estimator& e) {
    new_points = e.takeFinalizedPoints();
    new_keyframes = e.takeFinalizedKeyframes();
    points.insert(points.end(), new_points.begin(), new_points.end());
    keyframes.insert(keyframes.end(), new_keyframes.begin(), new_keyframes.end());
  }
};

// What the summary counts frame by frame: frames, stage times, the estimate and its resets,
// IMU gaps bridged on vision, blind spells, stretches at rest.
class RunTally {
 public:
  RunTally(RunSummary& summary, std::size_t cameras, Timestamp t_begin)
      : s_(summary), t_begin_(t_begin), fe_cam_(cameras) {}

  void frame(const FrameMsg& msg, const FrameCameras& cams, const EstimatorFrameResult& r, double latency_ms) {
    ++s_.frames;
    fe_cpu_.push_back(msg.frontend_cpu_ms);
    fe_wall_.push_back(msg.frontend_wall_ms);
    be_frame_.push_back(r.wall_ms);
    latency_.push_back(latency_ms);
    for (std::size_t c = 0; c < cams.present.size(); ++c)
      if (cams.present[c]) fe_cam_[c].push_back(cams.cpu_ms[c]);
    if (r.optimized) {
      ++s_.optimizations;
      be_opt_.push_back(r.solve_wall_ms);
      be_opt_cpu_.push_back(r.solve_cpu_ms);
      if (r.accel_noise_density > 0) accel_noise_.push_back(r.accel_noise_density), gyro_noise_.push_back(r.gyro_noise_density);
    }
    if (r.just_initialized && !s_.initialized_at_s) {
      s_.initialized_at_s = toSeconds(r.t - t_begin_);
      s_.init_source = r.init_source;
    }
    // A gap counts as bridged once the IMU covers a frame again (or the data ends in it);
    // one that ends in a reset is a failure.
    if (r.imu_bridged_s > 0) {
      bridging_s_ += r.imu_bridged_s;
    } else if (bridging_s_ > 0) {
      if (r.failure.empty()) ++s_.imu_gaps_bridged, s_.imu_bridged_s += bridging_s_;
      bridging_s_ = 0;
    }
    // A blind spell runs from the last frame that saw (the previous estimated one) to the
    // first that tracks again or the reset that ends it.
    if (r.blind && r.optimized) {
      if (!in_blind_) in_blind_ = true, blind_from_ = last_estimated_t_, ++s_.blind_spells;
      if (!r.failure.empty()) s_.blind_s += toSeconds(r.t - blind_from_), in_blind_ = false;
    } else if (in_blind_) {
      if (r.optimized) s_.blind_s += toSeconds(r.t - blind_from_);
      in_blind_ = false;
    }
    if (r.at_rest && r.initialized) {
      if (!in_rest_) in_rest_ = true, ++s_.rest_spells;
      s_.rest_s += toSeconds(r.t - last_estimated_t_);
    } else {
      in_rest_ = false;
    }
    if (r.initialized || !r.failure.empty()) last_estimated_t_ = r.t;
    if (!r.failure.empty()) {
      s_.failures.push_back(fmt::format("t={}: {}", formatSeconds(r.t), r.failure));
      resets_.push_back(r.t);
    }
    if (r.initialized) {
      ++s_.estimated_frames;
      estimate_.push_back({r.state.t, r.state.T_world_body});
    }
  }

  // A gap or a blind spell the data ended in counts to its end.
  void dataEnded() {
    if (bridging_s_ > 0) ++s_.imu_gaps_bridged, s_.imu_bridged_s += bridging_s_, bridging_s_ = 0;
    if (in_blind_) s_.blind_s += toSeconds(last_estimated_t_ - blind_from_), in_blind_ = false;
  }

  void summarizeTimes() {
    s_.frontend_cpu_ms_per_frame = summarize(fe_cpu_);
    s_.frontend_wall_ms_per_frame = summarize(fe_wall_);
    for (auto& v : fe_cam_) s_.frontend_cpu_ms_per_camera.push_back(summarize(v));
    s_.backend_ms_per_optimization = summarize(be_opt_);
    s_.backend_cpu_ms_per_optimization = summarize(be_opt_cpu_);
    s_.accel_noise_used = summarize(accel_noise_).median;
    s_.gyro_noise_used = summarize(gyro_noise_).median;
    s_.backend_ms_per_frame = summarize(be_frame_);
    s_.latency_ms = summarize(latency_);
  }

  const Trajectory& estimate() const { return estimate_; }
  const std::vector<Timestamp>& resets() const { return resets_; }  // a new start from each

 private:
  RunSummary& s_;
  Timestamp t_begin_;
  std::vector<double> fe_cpu_, fe_wall_, be_opt_, be_opt_cpu_, be_frame_, latency_;
  std::vector<double> accel_noise_, gyro_noise_;  // the densities each optimised frame used
  std::vector<std::vector<double>> fe_cam_;
  Trajectory estimate_;
  std::vector<Timestamp> resets_;
  double bridging_s_ = 0;  // of the IMU gap being carried by vision
  bool in_blind_ = false;  // every camera blind since blind_from_, the last frame that saw
  bool in_rest_ = false;   // the previous frame was at rest
  Timestamp blind_from_ = 0, last_estimated_t_ = 0;
};

// Starts from the ground truth at the frame's time (`--init groundtruth`), with a tight prior.
InitSource groundTruthInitSource(const std::vector<GroundTruthState>& gt) {
  return [&gt](Timestamp t, const FrontendFrame&, const std::deque<ImuSample>&) -> std::optional<Initialization> {
    const auto s = groundTruthAt(gt, t);
    if (!s) return std::nullopt;
    Initialization start;
    start.state = *s;
    start.source = "groundtruth";
    start.sigmas << 1e-3, 1e-3, 1e-3, 1e-3, 1e-3, 1e-3, 0.02, 0.02, 0.02, 0.05, 0.05, 0.05, 3e-3, 3e-3, 3e-3;
    return start;
  };
}

// The ATE against the ground truth, each stretch between resets aligned on its own, and
// where the dataset has its map (the simulator's map.ply) the paper's point-cloud figure.
void evaluateAgainstTruth(RunSummary& summary, const std::vector<GroundTruthState>& truth, const RunTally& tally,
                          const std::vector<MapPoint>& points, const fs::path& map_file,
                          const Trajectory& loop_trajectory) {
  const Trajectory& estimate = tally.estimate();
  if (estimate.size() < 3) return;
  Trajectory gt;
  for (const auto& s : truth) gt.push_back({s.t, s.T_world_body});
  if (summary.loop && !loop_trajectory.empty()) {
    try {
      summary.loop->ate_rmse_m = eval::evaluateStretches(gt, loop_trajectory, tally.resets(), eval::Alignment::PosYaw,
                                                         eval::Association::Evo, 0.01, {})
                                     .pooled.ate.trans.rmse;
    } catch (const Error& e) {
      spdlog::warn("loop closure's ATE not computed: {}", e.what());
    }
  }
  try {
    // Each stretch between resets aligned on its own (evaluateStretches says why).
    const auto ev = eval::evaluateStretches(gt, estimate, tally.resets(), eval::Alignment::PosYaw, eval::Association::Evo, 0.01, {});
    summary.ate_rmse_m = ev.pooled.ate.trans.rmse;
    summary.ate_pairs = ev.pooled.ate.pairs;
    for (const auto& st : ev.stretches)
      summary.ate_stretches.push_back({toSeconds(st.from), toSeconds(st.to), st.result.ate.trans.rmse, st.result.ate.pairs});
    if (points.empty() || !fs::exists(map_file)) return;
    try {
      std::vector<eval::TimedPoint> timed;
      for (const auto& p : points) timed.push_back({p.t_host, p.p_world});
      const auto c = eval::evaluateRunCloud(readPly(map_file), timed, ev, RunSummary::kCloudMaxDistM);
      summary.cloud = RunSummary::Cloud{c.estimated.points,        c.estimated.registered,    c.unaligned,
                                        c.estimated.distance.rmse, c.estimated.distance.median, c.after_icp.registered,
                                        c.after_icp.distance.rmse};
    } catch (const Error& e) {
      spdlog::warn("point cloud not evaluated against {}: {}", map_file.string(), e.what());
    }
  } catch (const Error& e) {
    spdlog::warn("ATE not computed: {}", e.what());
  }
}

// The events of [start_s, start_s + duration_s] of the data (not empty), with the injected
// faults applied (their spans in seconds from the data's first event).
std::vector<SensorEvent> runStream(std::vector<SensorEvent> events, const PipelineOptions& o, const Config& cfg) {
  const Timestamp t_first = eventTime(events.front());
  const Timestamp t_begin = t_first + fromSeconds(o.start_s);
  const Timestamp t_end = o.duration_s > 0 ? t_begin + fromSeconds(o.duration_s) : std::numeric_limits<Timestamp>::max();
  std::vector<SensorEvent> stream;
  std::map<int, LazyImage> last_image;  // per camera, for freeze faults
  for (auto& e : events) {
    const Timestamp t = eventTime(e);
    if (t < t_begin || t > t_end) continue;
    if (auto* imu = std::get_if<ImuSample>(&e)) {
      bool gap = false;
      for (const auto& f : o.faults) gap |= f.kind == StreamFault::Kind::ImuGap && inSpan(t, t_first, f);
      if (!gap) stream.push_back(*imu);
      continue;
    }
    auto& frame = std::get<MultiCameraFrame>(e);
    for (auto& im : frame.images) {
      if (!im) continue;
      bool frozen = false;
      for (const auto& f : o.faults) {
        if (f.camera != im->camera || !inSpan(im->t, t_first, f)) continue;
        if (f.kind == StreamFault::Kind::FreezeCamera) {
          // The camera's last image before the span, again and again (a driver that stalls).
          frozen = true;
          if (const auto last = last_image.find(im->camera); last != last_image.end()) im->image = last->second;
        }
        if (f.kind == StreamFault::Kind::DropCamera) {
          im.reset();
          break;
        }
        if (f.kind == StreamFault::Kind::BlackCamera) {
          const auto& cc = cfg.cameras[static_cast<std::size_t>(im->camera)];
          im->image = LazyImage::fromImage(ImageU8(cc.width, cc.height, 0), "black (injected fault)");
        }
      }
      if (im && !frozen) last_image[im->camera] = im->image;
    }
    if (frame.count() == 0) continue;
    stream.push_back(std::move(frame));
  }
  return stream;
}

}  // namespace

RunSummary runPipeline(const PipelineOptions& o) {
  const Config cfg = configForDataset(o.dataset, o.config, o.config_set);
  EurocReaderOptions ro;
  ro.cameras = o.cameras;
  ro.groundtruth = o.groundtruth;
  const EurocDataset ds = EurocDataset::open(o.dataset, cfg, ro);  // it logs its own warnings
  const std::vector<int> cams = ds.cameras();

  RunSummary summary;
  summary.dataset = fs::absolute(o.dataset).string();
  if (!o.groundtruth.empty()) summary.groundtruth = fs::absolute(o.groundtruth).string();
  for (int c : cams) summary.cameras.push_back(cfg.cameras[static_cast<std::size_t>(c)].name);

  // The part of the sequence to run, with the faults applied.
  std::vector<SensorEvent> events = ds.events();
  if (events.empty()) throw Error(o.dataset.string(), "no sensor data");
  const Timestamp t_begin = eventTime(events.front()) + fromSeconds(o.start_s);
  const double data_s = toSeconds(eventTime(events.back()) - eventTime(events.front()));
  std::vector<SensorEvent> stream = runStream(std::move(events), o, cfg);
  const std::size_t total_frames = static_cast<std::size_t>(
      std::count_if(stream.begin(), stream.end(), [](const SensorEvent& e) { return std::holds_alternative<MultiCameraFrame>(e); }));
  if (total_frames == 0)
    throw Error(o.dataset.string(), fmt::format("no camera frames in the selected part of the sequence (from {:.3f} s{}; "
                                                "the data spans {:.3f} s)",
                                                o.start_s, o.duration_s > 0 ? fmt::format(" for {:.3f} s", o.duration_s) : "",
                                                data_s));

  Frontend frontend(cfg, cams, o.frontend, o.frontend_threads, o.dataset);
  summary.frontend = frontend.backend();
  summary.frontend_profile = frontend.profile();
  summary.accel_noise_configured = cfg.imu.accel_noise_density;
  summary.gyro_noise_configured = cfg.imu.gyro_noise_density;
  Config est_cfg = cfg;
  if (!o.realtime) est_cfg.estimator = offlineOptions(cfg.estimator);
  Estimator estimator(est_cfg, cams);
  const bool has_gt = ds.hasGroundTruth();
  if (o.init == "groundtruth") {
    if (!has_gt)
      throw Error(o.dataset.string(),
                  "--init groundtruth needs mav0/state_groundtruth_estimate0/data.csv, or --groundtruth FILE");
    estimator.setInitSource(groundTruthInitSource(ds.groundTruth()));
  } else if (o.init == "auto") {
    estimator.setInitSource(makeBuiltinInitSource(cfg, cams));
  } else {
    throw Error("--init " + o.init, "unknown initialisation; expected auto or groundtruth");
  }

  RunFiles files(o.out, summary.cameras);
  std::unique_ptr<RunLoopClosure> loop;
  if (cfg.loop.enable) loop = std::make_unique<RunLoopClosure>(cfg, cams);
  FinalEstimates finalized;

  // Source -> front-end -> back-end, bounded queues. In real time at most two frames are in
  // flight; a newer one is dropped (and reported) rather than queued.
  BoundedQueue<SourceItem> source_q(o.realtime ? 4096 : 512);
  BoundedQueue<BackendItem> backend_q(o.realtime ? 4096 : 512);
  std::atomic<int> in_flight{0};
  std::atomic<std::size_t> dropped{0};
  std::atomic<bool> stop{false};
  std::exception_ptr error;
  std::mutex error_mutex;
  // The back-end's gyro bias goes back to the front-end (gyro prediction, RANSAC on the
  // translation direction). In real time the front-end takes the latest estimate. Offline,
  // frame k takes the estimate the back-end made after frame k - kBiasLag, waiting for it if
  // need be: a run then gives the same result every time, however the threads are
  // scheduled, and the front-end still works kBiasLag frames ahead of the back-end.
  constexpr std::size_t kBiasLag = 2;
  std::mutex bias_mutex;
  std::condition_variable bias_cv;
  std::optional<Vec3> shared_bias;               // real time: the latest
  std::vector<std::optional<Vec3>> bias_after;   // offline: after each back-end frame
  auto fail = [&](std::exception_ptr e) {
    {
      std::lock_guard lock(error_mutex);
      if (!error) error = e;
    }
    {
      std::lock_guard lock(bias_mutex);
      stop = true;
    }
    bias_cv.notify_all();
    source_q.close();
    backend_q.close();
  };

  const auto wall_start = Clock::now();
  std::thread source([&] {
    try {
      const Timestamp t0 = eventTime(stream.front());
      for (auto& e : stream) {
        if (stop) break;
        if (o.realtime) std::this_thread::sleep_until(wall_start + std::chrono::nanoseconds(eventTime(e) - t0));
        const bool is_frame = std::holds_alternative<MultiCameraFrame>(e);
        if (is_frame && o.realtime && in_flight.load() >= 2) {
          ++dropped;
          spdlog::warn("real time: frame at t={} dropped (the pipeline is {} frames behind)", formatSeconds(eventTime(e)),
                       in_flight.load());
          continue;
        }
        if (is_frame) {
          ++in_flight;
          // A camera delivers pixels, a dataset PNG files: decode here, before the frame
          // "arrives", so latency and front-end time do not count the file format. A file
          // that cannot be decoded is reported by the front-end, which skips it.
          for (const auto& im : std::get<MultiCameraFrame>(e).images) {
            if (!im) continue;
            try {
              im->image.get();
            } catch (const Error&) {
            }
          }
        }
        if (!source_q.push({std::move(e), Clock::now()})) break;
      }
    } catch (...) {
      fail(std::current_exception());
    }
    source_q.close();
  });

  std::thread front([&] {
    try {
      std::optional<SourceItem> pending;  // a frame waits for the IMU to reach its time
      std::size_t frames_sent = 0;
      auto processFrame = [&](SourceItem& item) {
        {
          std::unique_lock lock(bias_mutex);
          std::optional<Vec3> bias = shared_bias;
          if (!o.realtime) {
            bias.reset();
            if (frames_sent >= kBiasLag) {
              const std::size_t k = frames_sent - kBiasLag;
              bias_cv.wait(lock, [&] { return stop.load() || bias_after.size() > k; });
              if (bias_after.size() > k) bias = bias_after[k];
            }
          }
          if (bias) frontend.setGyroBias(*bias);
        }
        ++frames_sent;
        const double w0 = wallMs();
        FrameMsg msg;
        msg.features = frontend.process(std::get<MultiCameraFrame>(item.event));
        // The pixels are not needed again (a 60 s two-camera run would otherwise keep 0.9 GB),
        // but by loop closure, if the back-end makes the frame a keyframe: it releases them.
        if (loop)
          msg.images = std::get<MultiCameraFrame>(item.event);
        else
          for (const auto& im : std::get<MultiCameraFrame>(item.event).images)
            if (im) im->image.release();
        msg.frontend_wall_ms = wallMs() - w0;
        for (const auto& cf : msg.features.cameras) msg.frontend_cpu_ms += cf.cpu_ms;
        msg.arrival = item.arrival;
        return backend_q.push(std::move(msg));
      };
      Timestamp imu_t = std::numeric_limits<Timestamp>::min();
      while (auto item = source_q.pop()) {
        if (auto* imu = std::get_if<ImuSample>(&item->event)) {
          frontend.addImu(*imu);
          imu_t = imu->t;
          if (!backend_q.push(*imu)) break;
          if (pending && imu->t >= std::get<MultiCameraFrame>(pending->event).t) {
            if (!processFrame(*pending)) break;
            pending.reset();
          }
          continue;
        }
        if (pending && !processFrame(*pending)) break;
        pending.reset();
        // The IMU already reaches the frame (a sample at its stamp came first): no wait.
        if (imu_t >= std::get<MultiCameraFrame>(item->event).t) {
          if (!processFrame(*item)) break;
        } else {
          pending = std::move(*item);
        }
      }
      if (pending) processFrame(*pending);
    } catch (...) {
      fail(std::current_exception());
    }
    backend_q.close();
  });

  // The back-end runs here.
  RunTally tally(summary, cams.size(), t_begin);
  std::size_t done = 0;
  try {
    while (auto item = backend_q.pop()) {
      if (auto* imu = std::get_if<ImuSample>(&*item)) {
        if (const auto s = estimator.addImu(*imu)) files.imuRate(*s);
        continue;
      }
      FrameMsg& msg = std::get<FrameMsg>(*item);
      const EstimatorFrameResult r = estimator.addFrame(msg.features);
      --in_flight;
      finalized.take(estimator);
      if (loop) {
        loop->frameDone(r, msg.features, msg.images, finalized.new_points, finalized.new_keyframes);
        for (const auto& im : msg.images.images)
          if (im) im->image.release();
      }
      const double lat = std::chrono::duration<double, std::milli>(Clock::now() - msg.arrival).count();
      {
        const auto bg = estimator.gyroBias();
        std::lock_guard lock(bias_mutex);
        if (bg) shared_bias = bg;
        bias_after.push_back(shared_bias);
      }
      bias_cv.notify_all();
      const FrameCameras per_camera(msg.features, cams);
      tally.frame(msg, per_camera, r, lat);
      if (!r.failure.empty()) files.reset(r.t, r.failure);
      if (r.initialized) files.estimate(r.state);
      files.timing(msg, per_camera, r, lat);
      if (o.progress) o.progress(++done, total_frames);
    }
    tally.dataEnded();
  } catch (...) {
    fail(std::current_exception());
  }
  {
    std::lock_guard lock(bias_mutex);
    stop = true;
  }
  bias_cv.notify_all();
  source_q.close();
  backend_q.close();
  source.join();
  front.join();
  summary.wall_s = std::chrono::duration<double>(Clock::now() - wall_start).count();

  // Summary and the end-of-run outputs (also after an error: what was estimated stays).
  summary.dropped_frames = dropped.load();
  summary.repeated_images = frontend.repeatedImages();  // the front-end thread has joined
  // The data's span up to its last camera frame: IMU samples past it cost nothing, and a
  // sequence whose images end early would otherwise count its IMU's tail as time processed.
  const auto last_frame = std::find_if(stream.rbegin(), stream.rend(),
                                       [](const auto& e) { return std::holds_alternative<MultiCameraFrame>(e); });
  const Timestamp t_last = eventTime(last_frame != stream.rend() ? *last_frame : stream.back());
  summary.duration_s = toSeconds(t_last - eventTime(stream.front()));
  summary.realtime_factor = summary.wall_s > 0 ? summary.duration_s / summary.wall_s : 0;
  tally.summarizeTimes();
  finalized.take(estimator);
  std::vector<NavState> keyframes = finalized.keyframes;
  const std::vector<NavState> window_keyframes = estimator.windowKeyframes();
  const std::vector<MapPoint> window_points = estimator.windowPoints();
  for (const auto& k : window_keyframes) keyframes.push_back(k);
  std::sort(keyframes.begin(), keyframes.end(), [](const NavState& a, const NavState& b) { return a.t < b.t; });
  summary.keyframes = keyframes.size();
  std::vector<MapPoint> points = finalized.points;
  for (const auto& p : window_points) points.push_back(p);
  summary.map_points = points.size();
  Trajectory loop_trajectory;
  if (loop) {
    loop->finish(finalized.new_points, finalized.new_keyframes, window_keyframes, window_points);
    loop_trajectory = loop->corrected(tally.estimate());
    const LoopCloser& lc = loop->closer();
    summary.loop = RunSummary::Loop{loop->keyframes(), lc.closures().size(),
                                    lc.rejected(),     lc.graph().droppedLoops(),
                                    lc.solveMs(),      static_cast<double>(lc.databaseBytes()) / 1e6,
                                    std::nullopt};
  }
  if (has_gt) evaluateAgainstTruth(summary, ds.groundTruth(), tally, points, o.dataset / "map.ply", loop_trajectory);
  files.endOfRun(keyframes, points, summary);
  if (loop) files.loopClosure(loop_trajectory, tally.resets(), loop->closer().closures());
  if (error) std::rethrow_exception(error);
  return summary;
}

}  // namespace mcvio
