#include "mcvio/pipeline/init_rate.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <deque>
#include <nlohmann/json.hpp>

#include "mcvio/core/error.hpp"
#include "mcvio/estimator/camera_rig.hpp"
#include "mcvio/estimator/initialization/initializer.hpp"
#include "mcvio/frontend/frontend.hpp"
#include "mcvio/io/calibration_import.hpp"
#include "mcvio/io/euroc_reader.hpp"
#include "mcvio/pipeline/pipeline.hpp"

namespace mcvio {

std::string InitRateResult::json() const {
  nlohmann::json j;
  j["has_groundtruth"] = has_groundtruth;
  j["subsets"] = nlohmann::json::array();
  for (const auto& s : subsets) {
    nlohmann::json o{{"cameras", s.cameras},   {"starts", s.starts},         {"successes", s.successes},
                     {"rate", s.rate},         {"median_time_s", s.median_time_s}, {"false_inits", s.false_inits},
                     {"rate_correct", s.rate_correct}};
    if (s.excited_starts >= 0) {
      o["excited_starts"] = s.excited_starts;
      o["rate_correct_excited"] = s.rate_correct_excited;
    }
    nlohmann::json runs = nlohmann::json::array();
    for (const auto& r : s.runs)
      runs.push_back({{"start_s", r.start_s},
                      {"success", r.success},
                      {"time_s", r.time_s},
                      {"method", r.method},
                      {"gravity_error_deg", r.gravity_error_deg},
                      {"scale_error", r.scale_error},
                      {"scale_rel_sigma", r.scale_rel_sigma},
                      {"motion_accel_mps2", r.motion_accel_mps2},
                      {"correct", r.correct},
                      {"last_failure", r.last_failure}});
    o["runs"] = runs;
    j["subsets"].push_back(o);
  }
  return j.dump(2);
}

namespace {
// The largest acceleration of the true motion in [t0, t1], gravity excluded: second
// differences of the ground truth's positions 0.25 s apart (mocap noise of 1 mm gives
// 0.03 m/s^2), every 50 ms; -1 where the ground truth does not cover the window.
double trueMotionAccel(const std::vector<GroundTruthState>& gt, Timestamp t0, Timestamp t1) {
  const double h = 0.25;
  const Duration dh = fromSeconds(h), step = fromSeconds(0.05);
  double best = -1;
  for (Timestamp t = t0 + dh; t + dh <= t1; t += step) {
    const auto a = groundTruthAt(gt, t - dh), b = groundTruthAt(gt, t), c = groundTruthAt(gt, t + dh);
    if (!a || !b || !c) continue;
    best = std::max(best, (a->T_world_body.p() - 2 * b->T_world_body.p() + c->T_world_body.p()).norm() / (h * h));
  }
  return best;
}
}  // namespace

InitRateResult runInitRate(const InitRateOptions& o) {
  Config cfg = configForDataset(o.dataset, o.config, o.config_set);
  cfg.estimator = offlineOptions(cfg.estimator);  // the same verdicts on any machine, under any load
  EurocReaderOptions ro;
  ro.groundtruth = o.groundtruth;
  const EurocDataset ds = EurocDataset::open(o.dataset, cfg, ro);
  const std::vector<int> all = ds.cameras();
  if (o.starts < 1) throw Error("--starts", "must be at least 1");
  if (!(o.timeout_s > 0)) throw Error("--timeout", "must be positive");
  if (!(o.excited_accel_mps2 >= 0)) throw Error("--excited-accel", "must be zero or positive");

  // The front-end once over the sequence.
  Frontend frontend(cfg, all, o.frontend, 0, o.dataset);
  std::vector<FrontendFrame> frames;
  std::vector<ImuSample> imu;
  const auto events = ds.events(EurocDataset::EventOrder::ImuCoversFrames);  // gyro up to each image, as in mcvio run
  std::size_t done = 0;
  for (const auto& e : events) {
    if (const auto* s = std::get_if<ImuSample>(&e)) {
      frontend.addImu(*s);
      imu.push_back(*s);
      continue;
    }
    frames.push_back(frontend.process(std::get<MultiCameraFrame>(e)));
    if (o.progress) o.progress(++done, ds.frames().size() * 2);
  }
  if (frames.size() < 10) throw Error(o.dataset.string(), "too few frames for an initialisation experiment");
  std::vector<std::vector<int>> subsets = o.subsets;
  if (subsets.empty()) {
    for (int c : all) subsets.push_back({c});
    if (all.size() > 1) subsets.push_back(all);
  }
  InitRateResult result;
  result.has_groundtruth = ds.hasGroundTruth();
  const Timestamp t_first = frames.front().t, t_last = frames.back().t;
  const double span = toSeconds(t_last - t_first) - o.timeout_s;
  if (span < 0) throw Error(o.dataset.string(), fmt::format("the sequence is shorter than the timeout ({} s)", o.timeout_s));
  const std::size_t total = subsets.size() * static_cast<std::size_t>(o.starts);
  std::size_t progress_done = 0;
  for (const auto& cams : subsets) {
    InitRateSubset sub;
    for (int c : cams) sub.cameras.push_back(cfg.cameras.at(static_cast<std::size_t>(c)).name);
    for (int k = 0; k < o.starts; ++k) {
      InitStartResult run;
      run.start_s = o.starts == 1 ? 0.0 : span * k / (o.starts - 1);
      const Timestamp t0 = t_first + fromSeconds(run.start_s), t_end = t0 + fromSeconds(o.timeout_s);
      if (result.has_groundtruth) run.motion_accel_mps2 = trueMotionAccel(ds.groundTruth(), t0, t_end);
      Initializer init(cfg, cams);
      const CameraRig rig = CameraRig::fromConfig(cfg, cams);
      std::deque<ImuSample> buf;
      std::size_t ii = static_cast<std::size_t>(
          std::lower_bound(imu.begin(), imu.end(), t0, [](const ImuSample& s, Timestamp t) { return s.t < t; }) - imu.begin());
      for (const auto& f : frames) {
        if (f.t < t0) continue;
        if (f.t > t_end) break;
        FrontendFrame sub_frame;
        sub_frame.t = f.t;
        for (const auto& cf : f.cameras)
          if (std::find(cams.begin(), cams.end(), cf.camera) != cams.end()) sub_frame.cameras.push_back(cf);
        if (sub_frame.cameras.empty()) continue;
        const Timestamp ts = rig.stateTime(sub_frame);
        // Up to the first sample at or after the frame, as mcvio run hands the estimator a frame
        // once the IMU has reached it (the interval's end is then interpolated, not held).
        while (ii < imu.size() && (buf.empty() || buf.back().t < ts)) buf.push_back(imu[ii++]);
        if (buf.empty()) continue;
        auto r = init.addFrame(ts, sub_frame, buf);
        if (!r) continue;
        run.success = true;
        run.time_s = toSeconds(ts - t0);
        run.method = r->source.rfind("static", 0) == 0 ? "static" : "visual-inertial";
        run.scale_rel_sigma = r->scale_rel_sigma;
        // What the system goes on from: the estimator's first optimisation of the handed-over
        // window (IMU factors and every camera's features).
        Initialization handed = *r;
        {
          Estimator est(cfg, cams);
          est.setInitSource([&handed](Timestamp, const FrontendFrame&, const std::deque<ImuSample>&) {
            return std::optional<Initialization>(handed);
          });
          for (const auto& x : buf) est.addImu(x);
          const auto res = est.addFrame(sub_frame);
          const auto keys = est.windowKeyframes();
          if (res.initialized && keys.size() == r->history.size() + 1) {
            handed.state = res.state;
            for (std::size_t h = 0; h < handed.history.size(); ++h) handed.history[h].second = keys[h];
          }
        }
        r = handed;
        if (result.has_groundtruth) {
          const auto gt = groundTruthAt(ds.groundTruth(), ts);
          if (gt) {
            // Gravity direction in the body frame, estimated vs true.
            const Vec3 ge = r->state.T_world_body.q().conjugate() * Vec3::UnitZ();
            const Vec3 gg = gt->T_world_body.q().conjugate() * Vec3::UnitZ();
            run.gravity_error_deg = std::acos(std::clamp(ge.dot(gg), -1.0, 1.0)) * 180.0 / M_PI;
            // Scale: the window's displacement (or the speed) against the truth.
            if (!r->history.empty()) {
              const auto gt0 = groundTruthAt(ds.groundTruth(), r->history.front().second.t);
              const double d_est = (r->state.T_world_body.p() - r->history.front().second.T_world_body.p()).norm();
              const double d_gt = gt0 ? (gt->T_world_body.p() - gt0->T_world_body.p()).norm() : 0.0;
              if (d_gt > 0.05) run.scale_error = std::abs(d_est / d_gt - 1.0);
            }
            run.correct = run.gravity_error_deg <= o.max_gravity_error_deg &&
                          (run.scale_error < 0 || run.scale_error <= o.max_scale_error);
          }
        } else {
          run.correct = true;
        }
        break;
      }
      if (!run.success) run.last_failure = init.lastFailure();
      sub.runs.push_back(run);
      if (o.progress) o.progress(ds.frames().size() + (++progress_done) * ds.frames().size() / total, ds.frames().size() * 2);
    }
    sub.starts = o.starts;
    std::vector<double> times;
    for (const auto& r : sub.runs) {
      sub.successes += r.success;
      if (r.success) times.push_back(r.time_s);
      if (r.success && result.has_groundtruth && !r.correct) ++sub.false_inits;
      sub.correct += r.success && r.correct;
    }
    if (result.has_groundtruth) {
      sub.excited_starts = 0;
      for (const auto& r : sub.runs)
        if (r.motion_accel_mps2 >= o.excited_accel_mps2) ++sub.excited_starts, sub.excited_correct += r.success && r.correct;
      sub.rate_correct_excited = sub.excited_starts > 0 ? static_cast<double>(sub.excited_correct) / sub.excited_starts : 0.0;
    }
    sub.rate = static_cast<double>(sub.successes) / sub.starts;
    sub.rate_correct = static_cast<double>(sub.correct) / sub.starts;
    if (!times.empty()) {
      std::sort(times.begin(), times.end());
      sub.median_time_s = times[times.size() / 2];
    }
    result.subsets.push_back(std::move(sub));
  }
  return result;
}

}  // namespace mcvio
