// `mcvio run` end to end on a short rendered sequence: every output written, the estimate
// near the truth, injected faults handled, bad input named.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <fstream>
#include <sstream>
#include <stdexcept>
#include <nlohmann/json.hpp>

#include "mcvio/core/error.hpp"
#include "mcvio/eval/cloud_eval.hpp"
#include "mcvio/eval/trajectory_eval.hpp"
#include "mcvio/io/calibration_import.hpp"
#include "mcvio/io/euroc_reader.hpp"
#include "mcvio/io/image_io.hpp"
#include "mcvio/io/point_cloud_io.hpp"
#include "mcvio/io/trajectory_io.hpp"
#include "mcvio/pipeline/backend_bench.hpp"
#include "mcvio/pipeline/init_rate.hpp"
#include "mcvio/pipeline/odometry.hpp"
#include "mcvio/pipeline/pipeline.hpp"
#include "mcvio/report/report.hpp"
#include "mcvio/sim/scenario.hpp"
#include "test_support.hpp"

using namespace mcvio;
namespace fs = std::filesystem;

namespace {

// The 13 s euroc-like sequence without range images. Under ctest a fixture has rendered it
// (`mcvio simulate --scenario euroc-like --duration 13 --no-depth`, the same scenario as
// below) and names it in MCVIO_E2E_DATASET; otherwise it is rendered here, once per binary.
fs::path dataset() {
  static const fs::path dir = [] {
    if (const char* shared = std::getenv("MCVIO_E2E_DATASET"); shared && *shared) {
      const fs::path d(shared);
      if (!fs::exists(d / "mav0" / "cam1" / "data.csv"))
        throw std::runtime_error("MCVIO_E2E_DATASET=" + d.string() + " holds no rendered sequence (mav0/cam1/data.csv)");
      return d;
    }
    const fs::path d = test::tempDir("pipeline_data") / "euroc-like";
    sim::Scenario sc = sim::loadScenario("euroc-like");
    sc.duration_s = 13.0;  // room for a camera black for 10 s with the run going on around it
    sc.write_depth = false;
    sim::simulate(sc, d);
    return d;
  }();
  return dir;
}

// 28 s of the figure-eight, whose lap takes 25 s: the second lap's first 3 s come back to
// where the first began facing the same way (the 13 s sequence never does). Rendered once
// per binary, for loop closure.
fs::path lapDataset() {
  static const fs::path dir = [] {
    const fs::path d = test::tempDir("pipeline_loop_data") / "euroc-like-28s";
    sim::Scenario sc = sim::loadScenario("euroc-like");
    sc.duration_s = 28.0;
    sc.write_depth = false;
    sim::simulate(sc, d);
    return d;
  }();
  return dir;
}

std::size_t lines(const fs::path& p, bool skip_comments = true) {
  std::ifstream in(p);
  std::string l;
  std::size_t n = 0;
  while (std::getline(in, l)) n += !(skip_comments && !l.empty() && l[0] == '#');
  return n;
}

PipelineOptions options(const std::string& name) {
  PipelineOptions o;
  o.dataset = dataset();
  o.out = test::tempDir(name);
  o.frontend = "cpu";
  o.init = "groundtruth";
  return o;
}

}  // namespace

TEST(Pipeline, WritesEveryOutputAndFollowsTheTruth) {
  const auto o = options("run_outputs");
  const RunSummary s = runPipeline(o);
  EXPECT_EQ(s.frames, 261u);  // 13 s at 20 Hz, both ends
  EXPECT_EQ(s.estimated_frames, s.frames);
  EXPECT_TRUE(s.failures.empty());
  ASSERT_TRUE(s.initialized_at_s.has_value());
  EXPECT_NEAR(*s.initialized_at_s, 0.0, 1e-9);
  // Every output, with one line per estimated frame where that is the contract.
  EXPECT_EQ(lines(o.out / "trajectory.tum"), s.estimated_frames);
  EXPECT_EQ(lines(o.out / "vio.csv"), s.estimated_frames);
  EXPECT_EQ(lines(o.out / "timing.csv") - 1, s.frames);  // header
  EXPECT_GT(lines(o.out / "trajectory_imu.tum"), 8 * s.estimated_frames);  // 200 Hz vs 20 Hz
  EXPECT_EQ(lines(o.out / "keyframes.tum"), s.keyframes);
  EXPECT_GT(s.keyframes, 10u);
  EXPECT_GT(s.map_points, 100u);
  EXPECT_TRUE(fs::file_size(o.out / "points.ply") > 1000);
  std::ifstream js(o.out / "summary.json");
  const auto j = nlohmann::json::parse(js);
  for (const char* key : {"frames", "keyframes", "initialized_at_s", "dropped_frames", "realtime_factor",
                          "frontend_cpu_ms_per_frame", "backend_ms_per_optimization", "ate_rmse_m"})
    EXPECT_TRUE(j.contains(key)) << key;
  EXPECT_TRUE(j["frontend_cpu_ms_per_frame"].contains("median") && j["frontend_cpu_ms_per_frame"].contains("p95"));
  EXPECT_EQ(j["frontend"], "cpu");
  EXPECT_EQ(j["frontend_profile"], "accurate");
  // The trajectory file reads back as what the summary evaluated.
  EXPECT_EQ(readTrajectory(o.out / "trajectory.tum").size(), s.estimated_frames);
  // 8 s of the figure-eight (~10 m) from a ground-truth start with the cpu front-end: the
  // 60 s run measures 2 cm (docs/benchmarks.md); drift grows with time, so 8 s should stay
  // well under that. 3 cm leaves room for the noise of a short run.
  ASSERT_TRUE(s.ate_rmse_m.has_value());
  EXPECT_LT(*s.ate_rmse_m, 0.03);
  // The landmarks against the simulator's map: what `mcvio eval-cloud` computes from the files
  // written (one stretch: its alignment is the whole run's posyaw one), and near the walls. A
  // landmark 3 m away, triangulated over the ~0.5 m a window spans with 1 px (1/460 rad) of
  // bearing error, is ~4 cm off along its ray, of which the wall's normal sees a part: a
  // median of about a centimetre, a tail beyond the 10 cm cut.
  ASSERT_TRUE(s.cloud.has_value());
  EXPECT_EQ(s.cloud->points, s.map_points);
  EXPECT_EQ(s.cloud->unaligned, 0u);
  EXPECT_GT(s.cloud->registered, 0.85 * double(s.cloud->points));
  EXPECT_LT(s.cloud->median_m, 0.02);
  // ICP moves the cloud to fit the walls better, or leaves it: over 13 s from a true start
  // there is little drift to take out, so the same share registers.
  EXPECT_LE(s.cloud->icp_rmse_m, s.cloud->rmse_m * 1.01);
  EXPECT_GT(s.cloud->icp_registered, 0.98 * double(s.cloud->registered));
  {
    const EurocDataset ds = EurocDataset::open(o.dataset, configForDataset(o.dataset, std::nullopt));
    Trajectory gt;
    for (const auto& g : ds.groundTruth()) gt.push_back({g.t, g.T_world_body});
    const auto align =
        eval::evaluate(gt, readTrajectory(o.out / "trajectory.tum"), eval::Alignment::PosYaw, eval::Association::Evo, 0.01, {}).ate.align;
    const auto c = eval::evaluateCloud(readPly(o.dataset / "map.ply"), readPly(o.out / "points.ply"), align, 0.1, false);
    EXPECT_EQ(c.registered, s.cloud->registered);
    EXPECT_NEAR(c.distance.rmse, s.cloud->rmse_m, 1e-6);  // the trajectory file's printed digits
    EXPECT_EQ(j["cloud"]["registered"], s.cloud->registered);
  }

  // The report: self-contained (no scripts, nothing fetched), every plot present, the
  // ground truth found through the dataset recorded in summary.json.
  const std::string html = report::renderHtml(o.out, std::nullopt);
  std::size_t svgs = 0;
  for (std::size_t p = html.find("<svg"); p != std::string::npos; p = html.find("<svg", p + 1)) ++svgs;
  EXPECT_EQ(svgs, 10u);  // top, side, error, the two biases, landmarks, three histograms, features
  // The biases beside the simulator's (states.csv and the ground truth's own columns).
  EXPECT_NE(html.find("<h2>IMU biases</h2>"), std::string::npos);
  EXPECT_NE(html.find(">x (ground truth)</text>"), std::string::npos);
  EXPECT_EQ(html.find("<script"), std::string::npos);
  std::string no_ns = html;
  for (std::size_t p; (p = no_ns.find("http://www.w3.org/2000/svg")) != std::string::npos;) no_ns.erase(p, 26);
  EXPECT_EQ(no_ns.find("http"), std::string::npos);
  EXPECT_NE(html.find("ground truth"), std::string::npos);
  EXPECT_NE(html.find("ATE RMSE"), std::string::npos);
  EXPECT_NE(html.find(std::to_string(s.cloud->registered) + " / " + std::to_string(s.cloud->points) + " within 0.1 m of the map"),
            std::string::npos);
  // The landmarks drawn over the map's walls, one layer per camera (points.ply colours them).
  EXPECT_NE(html.find("over the map's walls"), std::string::npos);
  EXPECT_NE(html.find(">cam0</text>"), std::string::npos);
  EXPECT_NE(html.find(">cam1</text>"), std::string::npos);
  {
    const PointCloud written = readPly(o.out / "points.ply");
    ASSERT_EQ(written.times.size(), written.points.size());
    ASSERT_EQ(written.colors.size(), written.points.size());
    // Every landmark's host time is a frame of the run.
    const auto traj = readTrajectory(o.out / "trajectory.tum");
    for (double t : written.times)
      EXPECT_TRUE(std::any_of(traj.begin(), traj.end(), [&](const StampedPose& p) { return std::abs(toSeconds(p.t) - t) < 1e-6; }))
          << t;
  }
  std::ofstream(o.out / "report.html") << html;
  // In a real browser, where one is installed.
  for (const char* browser : {"chromium", "chromium-browser", "google-chrome"}) {
    if (std::system((std::string("command -v ") + browser + " > /dev/null 2>&1").c_str()) != 0) continue;
    const std::string cmd = std::string(browser) + " --headless --no-sandbox --disable-gpu --dump-dom file://" +
                            (o.out / "report.html").string() + " > " + (o.out / "dom.html").string() + " 2>/dev/null";
    EXPECT_EQ(std::system(cmd.c_str()), 0) << cmd;
    EXPECT_GT(fs::file_size(o.out / "dom.html"), 1000u);
    break;
  }
}

namespace {

// A run's options with faults injected ("black:cam0:4:7", ...).
PipelineOptions withFaults(const std::string& name, std::initializer_list<const char*> faults) {
  auto o = options(name);
  const Config cfg = configForDataset(o.dataset, std::nullopt);
  for (const char* f : faults) o.faults.push_back(parseStreamFault(f, cfg));
  return o;
}

RunSummary runWithFault(const std::string& name, const char* fault) { return runPipeline(withFaults(name, {fault})); }

// A run the fault did not break: no reset, every frame estimated, the ATE below a bound.
void expectUnbroken(const RunSummary& s, double max_ate_m) {
  EXPECT_TRUE(s.failures.empty()) << s.failures.front();
  EXPECT_EQ(s.frames, 261u);
  EXPECT_EQ(s.estimated_frames, s.frames);
  ASSERT_TRUE(s.ate_rmse_m.has_value());
  EXPECT_LT(*s.ate_rmse_m, max_ate_m);
}

}  // namespace

TEST(Pipeline, OneCameraBlackForTenSecondsDoesNotStopTheRun) {
  // cam0 alone over 60 s measures ~3 cm (docs/benchmarks.md); 13 s, mostly on one camera: 5 cm.
  expectUnbroken(runWithFault("run_black", "black:cam1:1.5:11.5"), 0.05);
}

TEST(Pipeline, DroppedFramesOfOneCameraDoNotStopTheRun) {
  // cam0 delivers nothing for 2 s (the frames carry cam1 only), then comes back.
  expectUnbroken(runWithFault("run_drop", "drop:cam0:3:5"), 0.05);
}

TEST(Pipeline, TheDataSpanEndsWithTheLastImage) {
  // Both cameras deliver nothing after 8 s of the 13 s, the IMU goes on to the end: the run's
  // work ends with the last frame (7.95 s), and so do the span it reports and the real-time
  // factor taken from it (it counted the IMU's 5 s more, and said 1.6 times too fast).
  auto o = withFaults("run_images_end", {"drop:cam0:8:14", "drop:cam1:8:14"});
  const RunSummary s = runPipeline(o);
  EXPECT_EQ(s.frames, 160u);
  EXPECT_NEAR(s.duration_s, 7.95, 1e-6);
  EXPECT_NEAR(s.realtime_factor, s.duration_s / s.wall_s, 1e-9);
}

TEST(Pipeline, CamerasRepeatingTheirLastImageDoNotStopTheRun) {
  // Both cameras' drivers stall for a second, handing out their last image again: the repeats
  // are left out (20 frames each), the IMU carries the second, and the run goes on. Tracked,
  // they told the estimator the rig stood still (docs/benchmarks.md, 12 s of euroc-like: a
  // reset at once and 39 frames lost; a 2 s stall reset twice, after a false static start).
  const RunSummary s = runPipeline(withFaults("run_freeze", {"freeze:cam0:4:5", "freeze:cam1:4:5"}));
  EXPECT_EQ(s.repeated_images, 40u);
  expectUnbroken(s, 0.05);
  EXPECT_THROW(parseStreamFault("freeze:cam9:4:5", configForDataset(dataset(), std::nullopt)), Error);
}

TEST(Pipeline, BothCamerasBlackForThreeSecondsAreCarriedOnTheImu) {
  // A black-out of every camera as long as estimator.max_blind_time_s (3 s): the IMU carries
  // the estimate, the cameras take it back from the first frame they see again, nothing
  // resets, and the summary says how long the IMU alone carried it — from the last frame
  // that saw (3.95 s) to the first that tracks again (7.05 s: 7.00 s holds only new corners).
  // 13 s with 3 s on the IMU alone: 5 cm (the 30 s run measures 0.86 cm, docs/benchmarks.md).
  auto o = withFaults("run_blackout", {"black:cam0:4:7", "black:cam1:4:7"});
  const RunSummary s = runPipeline(o);
  expectUnbroken(s, 0.05);
  EXPECT_EQ(s.blind_spells, 1u);
  EXPECT_NEAR(s.blind_s, 3.10, 1e-6);
  const auto j = nlohmann::json::parse(s.json());
  EXPECT_EQ(j["blind_spells"].get<int>(), 1);
  EXPECT_EQ(j["rest_spells"].get<int>(), 0);  // the rig never stands
  // The simulator's IMU is as its config states: its densities used as configured.
  EXPECT_EQ(j["imu_noise_density"]["accelerometer"]["used_median"].get<double>(),
            j["imu_noise_density"]["accelerometer"]["configured"].get<double>());
  EXPECT_EQ(s.gyro_noise_used, s.gyro_noise_configured);
  EXPECT_FALSE(j["imu_noise_density"]["raised"].get<bool>());
  EXPECT_NEAR(j["blind_s"].get<double>(), 3.10, 1e-6);
  const std::string html = report::renderHtml(o.out, std::nullopt);
  EXPECT_NE(html.find("<th>every camera blind, the IMU alone carrying the estimate</th><td>1 (3.1"), std::string::npos);
  EXPECT_EQ(html.find("at rest, a zero-velocity factor"), std::string::npos);
  // The IMU-rate output says where it is dead reckoning: from the first blind frame (4.00 s)
  // to the first that tracks again (7.05 s), the IMU's 200 Hz lines between the two marks.
  std::ifstream in(o.out / "trajectory_imu.tum");
  std::vector<std::string> marks;
  std::size_t between = 0;
  for (std::string l; std::getline(in, l);) {
    if (l.find("dead reckoning") != std::string::npos || l.find("anchor the estimate again") != std::string::npos)
      marks.push_back(l);
    else if (marks.size() == 1 && !l.empty() && l[0] != '#')
      ++between;
  }
  ASSERT_EQ(marks.size(), 2u);
  const double t0 = toSeconds(readTrajectory(o.out / "trajectory.tum").front().t) - *s.initialized_at_s;
  const auto markTime = [&](const std::string& l) { return std::stod(l.substr(4)) - t0; };
  EXPECT_NEAR(markTime(marks[0]), 4.0, 0.01) << marks[0];
  EXPECT_NEAR(markTime(marks[1]), 7.05, 0.01) << marks[1];
  EXPECT_NEAR(static_cast<double>(between), 200.0 * 3.05, 2.0);
}

TEST(Pipeline, ADarkStartInitialisesOnceTheCamerasSee) {
  // Both cameras black for the first second (a lens cap, an exposure settling), with the
  // built-in initialisation: it starts after the dark within the plain run's bound (3 s, the
  // test below) and is as accurate (5 cm). It used to never start.
  auto o = withFaults("run_dark_start", {"black:cam0:0:1", "black:cam1:0:1"});
  o.init = "auto";
  const RunSummary s = runPipeline(o);
  ASSERT_TRUE(s.initialized_at_s.has_value());
  EXPECT_GT(*s.initialized_at_s, 1.0);
  EXPECT_LT(*s.initialized_at_s, 1.0 + 3.0);
  EXPECT_TRUE(s.failures.empty()) << s.failures.front();
  ASSERT_TRUE(s.ate_rmse_m.has_value());
  EXPECT_LT(*s.ate_rmse_m, 0.05);
  // The initializer's frames precede the first pose written; the landmarks hosted in them are
  // in the same world frame and measured with the rest (none left out as unaligned).
  ASSERT_TRUE(s.cloud.has_value());
  EXPECT_EQ(s.cloud->points, s.map_points);
  EXPECT_EQ(s.cloud->unaligned, 0u);
}

TEST(Pipeline, AnImuGapIsBridgedOnVision) {
  // 0.4 s without IMU while both cameras track (the front-end's own tracks): no reset, every
  // frame estimated, as accurate as the plain run (< 3 cm), and the summary says so.
  const RunSummary s = runWithFault("run_imu_bridge", "imu-gap:3:3.4");
  expectUnbroken(s, 0.03);
  EXPECT_EQ(s.imu_gaps_bridged, 1u);
  // The fault takes the samples in [3.0, 3.4) s: the frame at 3.05 s is 55 ms past the last
  // one (2.995 s), so from 3.00 s to the first sample after the gap (3.40 s).
  EXPECT_NEAR(s.imu_bridged_s, 0.40, 1e-6);
  const auto j = nlohmann::json::parse(s.json());
  EXPECT_EQ(j["imu_gaps_bridged"].get<int>(), 1);
}

TEST(Pipeline, AnImuGapResetsWithItsReasonAndTheRunGoesOn) {
  // 0.8 s: longer than estimator.max_imu_bridge_s.
  auto o = withFaults("run_imu_gap", {"imu-gap:3:3.8"});
  const RunSummary s = runPipeline(o);
  // One reset: no new start is attempted until the IMU covers a frame again. Vision carried
  // the first 0.5 s of the gap, which does not count as a bridged one.
  EXPECT_EQ(s.imu_gaps_bridged, 0u);
  ASSERT_EQ(s.failures.size(), 1u);
  // At 3.50 s, 0.505 s after the last sample (2.995 s).
  EXPECT_NE(s.failures.front().find("IMU gap of 0.505 s before this frame (more than estimator.max_imu_bridge_s = 0.5)"),
            std::string::npos)
      << s.failures.front();
  // Frames inside the gap are not estimated; after it the ground truth starts it again.
  EXPECT_LT(s.estimated_frames, s.frames);
  EXPECT_GT(s.estimated_frames, s.frames - 12);
  EXPECT_EQ(lines(o.out / "trajectory.tum"), s.estimated_frames);
  // The reset is marked in the trajectory, and the ATE aligns each side of it on its own: the
  // ground-truth start after the gap is in the truth's frame here, so both are as accurate as
  // an unbroken run (< 3 cm, the bound of the plain run above), and the stretches' pairs add up.
  const auto resets = eval::readResetMarkers(o.out / "trajectory.tum");
  ASSERT_EQ(resets.size(), 1u);
  EXPECT_EQ(eval::readResetMarkers(o.out / "trajectory_imu.tum"), resets);  // the IMU-rate output's too
  ASSERT_EQ(s.ate_stretches.size(), 2u);
  EXPECT_EQ(s.ate_stretches[0].pairs + s.ate_stretches[1].pairs, s.ate_pairs);
  EXPECT_LT(s.ate_stretches[0].to_s, toSeconds(resets[0]));
  EXPECT_GT(s.ate_stretches[1].from_s, toSeconds(resets[0]));
  for (const auto& st : s.ate_stretches) EXPECT_LT(st.rmse_m, 0.03);
  // Every landmark is anchored in a frame of one of the stretches and measured through its
  // alignment, as near the walls as in the unbroken run.
  ASSERT_TRUE(s.cloud.has_value());
  EXPECT_EQ(s.cloud->unaligned, 0u);
  EXPECT_EQ(s.cloud->points, s.map_points);
  EXPECT_GT(s.cloud->registered, 0.85 * double(s.cloud->points));
  // The report aligns them the same way and says so.
  const std::string html = report::renderHtml(o.out, std::nullopt);
  EXPECT_NE(html.find(" m over " + std::to_string(s.ate_pairs) + " poses (posyaw alignment; 2 stretches between resets"),
            std::string::npos);
}

TEST(Pipeline, ACamerasTimeOffsetIsAppliedOnce) {
  // The same dataset with cam1's stamps written 5 ms late and its config saying so
  // (time_offset_s = -0.005, t_imu = t_cam + offset): after the reader applies the offset the
  // data are the original's, so the run must be too, to the byte. (The estimator used to add
  // the offset a second time: every Kalibr calibration with a timeshift was 2x off.)
  const fs::path src = dataset(), shifted = test::tempDir("run_time_offset_data");
  for (const auto& e : fs::recursive_directory_iterator(src)) {
    const fs::path to = shifted / fs::relative(e.path(), src);
    if (e.is_directory()) fs::create_directories(to);
    else if (e.path().filename() != "data.csv" || e.path().parent_path().filename() != "cam1") fs::create_hard_link(e.path(), to);
  }
  {
    std::ifstream in(src / "mav0/cam1/data.csv");
    std::ofstream out(shifted / "mav0/cam1/data.csv");
    for (std::string l; std::getline(in, l);) {
      if (l.empty() || l[0] == '#') {
        out << l << "\n";
        continue;
      }
      const auto comma = l.find(',');
      out << std::stoll(l.substr(0, comma)) + 5'000'000LL << l.substr(comma) << "\n";
    }
  }
  Config cfg = configForDataset(src, std::nullopt);
  cfg.cameras.at(1).time_offset_s = -0.005;
  fs::remove(shifted / "mcvio.yaml");
  saveConfig(cfg, shifted / "mcvio.yaml");
  const EurocDataset ds = EurocDataset::open(shifted, configForDataset(shifted, std::nullopt));
  EXPECT_TRUE(ds.warnings().empty()) << ds.warnings().front();  // in step once offset
  auto a = options("run_time_offset_a"), b = options("run_time_offset_b");
  a.duration_s = b.duration_s = 3.0;
  b.dataset = shifted;
  const RunSummary sa = runPipeline(a), sb = runPipeline(b);
  ASSERT_EQ(sa.estimated_frames, sb.estimated_frames);
  const std::string ca = test::readFile(a.out / "trajectory.tum"), cb = test::readFile(b.out / "trajectory.tum");
  EXPECT_GT(ca.size(), 1000u);
  EXPECT_EQ(ca, cb);
  // Without the offset in the config the cameras are 5 ms apart: said at opening.
  saveConfig(configForDataset(src, std::nullopt), shifted / "mcvio.yaml");
  const EurocDataset apart = EurocDataset::open(shifted, configForDataset(shifted, std::nullopt));
  ASSERT_EQ(apart.warnings().size(), 1u);
  EXPECT_NE(apart.warnings()[0].find("its stamps are 5.000 ms off cam0's: if the cameras are triggered together, set its "
                                     "time_offset_s to -0.005000"),
            std::string::npos)
      << apart.warnings()[0];
  fs::remove_all(shifted);
}

TEST(Pipeline, RealTimeReplayAccountsForEveryFrame) {
  auto o = options("run_realtime");
  o.realtime = true;
  o.duration_s = 3.0;
  const RunSummary s = runPipeline(o);
  // Whether frames are dropped depends on the machine's load; each one is either processed
  // or reported.
  EXPECT_EQ(s.frames + s.dropped_frames, 61u);
  EXPECT_GT(s.latency_ms.count, 0u);
  EXPECT_GT(s.wall_s, 2.9);  // it waited for the sensor clock
}

TEST(Pipeline, FrontendEntryNamesTheProfile) {
  // `--frontend cpu:fast`: the cpu backend with the fast profile, recorded in the summary; a
  // profile on a backend that has none is refused, naming the entry.
  auto o = options("run_fast");
  o.frontend = "cpu:fast";
  o.duration_s = 2.0;
  const RunSummary s = runPipeline(o);
  EXPECT_EQ(s.frontend, "cpu");
  EXPECT_EQ(s.frontend_profile, "fast");
  EXPECT_EQ(s.frames, 41u);
  EXPECT_TRUE(s.failures.empty());
  for (const char* entry : {"opencv:fast", "cpu:quick"}) {
    auto bad = options("run_fast_bad");
    bad.frontend = entry;
    try {
      runPipeline(bad);
      ADD_FAILURE() << entry << ": no error";
    } catch (const Error& e) {
      EXPECT_NE(std::string(e.what()).find(entry), std::string::npos) << e.what();
    }
  }
}

TEST(Pipeline, BadInputIsNamed) {
  const Config cfg = configForDataset(dataset(), std::nullopt);
  auto expectError = [](auto f, const std::string& part) {
    try {
      f();
      ADD_FAILURE() << "no error";
    } catch (const Error& e) {
      EXPECT_NE(std::string(e.what()).find(part), std::string::npos) << e.what();
    }
  };
  expectError([&] { parseStreamFault("black:cam7:1:2", cfg); }, "cam7");
  expectError([&] { parseStreamFault("imu-gap:3:x", cfg); }, "'x'");
  expectError([&] { parseStreamFault("imu-gap:3:2", cfg); }, "end after");
  auto o = options("run_bad");
  o.init = "magic";
  expectError([&] { runPipeline(o); }, "magic");
  o = options("run_bad2");
  o.dataset = "/nonexistent/dataset";
  expectError([&] { runPipeline(o); }, "/nonexistent/dataset");
}

TEST(Pipeline, ATruncatedImageIsSkippedAndNamed) {
  // A copy of the sequence with one image cut short and one of the wrong size.
  const fs::path d = test::tempDir("pipeline_truncated") / "seq";
  fs::copy(dataset(), d, fs::copy_options::recursive);
  auto images = [&](const char* cam) {  // in time order (the names are the stamps)
    std::vector<fs::path> all;
    for (const auto& e : fs::directory_iterator(d / "mav0" / cam / "data")) all.push_back(e.path());
    std::sort(all.begin(), all.end());
    return all;
  };
  // cam1's 11th image (0.5 s in) cut short.
  const fs::path victim = images("cam1").at(10);
  fs::resize_file(victim, fs::file_size(victim) / 3);
  // And cam0's 21st image (1 s in) replaced by one of another size.
  writePng(images("cam0").at(20), ImageU8(320, 240, 90));
  PipelineOptions o;
  o.dataset = d;
  o.out = test::tempDir("run_truncated");
  o.frontend = "cpu";
  o.init = "groundtruth";
  o.duration_s = 2.0;
  const RunSummary s = runPipeline(o);
  // Each frame still counts (the other camera's image is fine), nothing fails.
  EXPECT_EQ(s.frames, 41u);
  EXPECT_EQ(s.estimated_frames, s.frames);
  EXPECT_TRUE(s.failures.empty());
}

TEST(Pipeline, RealEurocStandingStartInitialisesFromTheAccelerometer) {
  // V1_01's first 4.7 s: the drone stands on the ground. The built-in initializer must take
  // the static start, with gravity from the accelerometer: roll and pitch within 1 degree
  // of the ground truth (the ADIS16448's bias tilts it by about |b_a| / g ~ 0.3 deg).
  MCVIO_REQUIRE_SHARED(dir, "euroc/V1_01_micro");
  PipelineOptions o;
  o.dataset = dir;
  o.out = test::tempDir("run_v101_static");
  o.frontend = "cpu";
  o.init = "auto";
  const RunSummary s = runPipeline(o);
  ASSERT_TRUE(s.initialized_at_s.has_value());
  EXPECT_EQ(s.init_source, "static");
  EXPECT_LT(*s.initialized_at_s, 1.6);  // one second of rest, then the next frame
  const Trajectory est = readTrajectory(o.out / "trajectory.tum");
  ASSERT_FALSE(est.empty());
  const EurocDataset ds = EurocDataset::open(dir, configForDataset(dir, std::nullopt));
  const auto gt = groundTruthAt(ds.groundTruth(), est.front().t);
  ASSERT_TRUE(gt);
  const Vec3 ge = est.front().pose.q().conjugate() * Vec3::UnitZ();
  const Vec3 gg = gt->T_world_body.q().conjugate() * Vec3::UnitZ();
  EXPECT_LT(std::acos(std::clamp(ge.dot(gg), -1.0, 1.0)) * 180 / M_PI, 1.0);
  // Standing still: the estimate stays put (no runaway from the unobservable directions).
  EXPECT_LT((est.back().pose.p() - est.front().pose.p()).norm(), 0.10);
  // Every frame after the start counts as at rest (real rotors' vibration, real tracks): one
  // stretch, from the start to the last frame.
  EXPECT_EQ(s.rest_spells, 1u);
  EXPECT_NEAR(s.rest_s, toSeconds(est.back().t - est.front().t), 1e-6);
  const auto j = nlohmann::json::parse(s.json());
  EXPECT_EQ(j["rest_spells"].get<int>(), 1);
  EXPECT_NEAR(j["rest_s"].get<double>(), s.rest_s, 1e-9);
  // The rotors shake the real IMU beyond its datasheet already while it stands (0.012 m/s^2
  // and 0.0005 rad/s per sqrt(Hz) against 0.002 and 0.00017; in flight 40 times): the
  // densities used are raised.
  EXPECT_GT(j["imu_noise_density"]["accelerometer"]["used_median"].get<double>(), 3 * s.accel_noise_configured);
  EXPECT_GT(s.gyro_noise_used, 2 * s.gyro_noise_configured);
  EXPECT_TRUE(j["imu_noise_density"]["raised"].get<bool>());
  EXPECT_NE(report::renderHtml(o.out, std::nullopt).find("<th>IMU noise from its samples (median; configured)</th><td>accelerometer 0.01"),
            std::string::npos);
  EXPECT_NE(report::renderHtml(o.out, std::nullopt).find("<th>at rest, a zero-velocity factor holding the state</th><td>1 ("),
            std::string::npos);
}

// The largest |dv| / dt over 0.5 s steps of the ground truth's velocities in [t0, t1]: an
// independent reference for init-rate's acceleration, which differentiates positions twice.
double velocityAccel(const std::vector<GroundTruthState>& gt, Timestamp t0, Timestamp t1) {
  double best = 0;
  for (Timestamp t = t0 + fromSeconds(0.25); t + fromSeconds(0.25) <= t1; t += fromSeconds(0.01)) {
    const auto a = groundTruthAt(gt, t - fromSeconds(0.25)), b = groundTruthAt(gt, t + fromSeconds(0.25));
    if (a && b) best = std::max(best, (b->v_world - a->v_world).norm() / 0.5);
  }
  return best;
}

TEST(InitRate, FlyingStartsAreExcitedAndInitialise) {
  // Three starts on the 13 s euroc-like sequence, both cameras: the figure-eight accelerates
  // by ~1.7 m/s^2 in every 4 s window, so each start counts as excited, and each initialises
  // correctly (30 starts of 60 s: 100 %, docs/benchmarks.md).
  InitRateOptions o;
  o.dataset = dataset();
  o.subsets = {{0, 1}};
  o.starts = 3;
  const InitRateResult r = runInitRate(o);
  ASSERT_TRUE(r.has_groundtruth);
  ASSERT_EQ(r.subsets.size(), 1u);
  const auto& s = r.subsets[0];
  EXPECT_EQ(s.starts, 3);
  EXPECT_EQ(s.successes, 3);
  EXPECT_EQ(s.false_inits, 0);
  EXPECT_EQ(s.excited_starts, 3);
  EXPECT_DOUBLE_EQ(s.rate_correct_excited, s.rate_correct);
  const EurocDataset ds = EurocDataset::open(o.dataset, configForDataset(o.dataset, std::nullopt));
  const Timestamp t_first = ds.frames().front().t;
  for (const auto& run : s.runs) {
    EXPECT_GT(run.motion_accel_mps2, 1.0) << run.start_s;
    // Second differences of positions against first differences of velocities, both over
    // 0.5 s and sampled on different grids (50 vs 10 ms): within 5 %.
    const Timestamp t0 = t_first + fromSeconds(run.start_s);
    const double ref = velocityAccel(ds.groundTruth(), t0, t0 + fromSeconds(o.timeout_s));
    EXPECT_NEAR(run.motion_accel_mps2, ref, 0.05 * ref) << run.start_s;
  }
  const auto j = nlohmann::json::parse(r.json());
  EXPECT_EQ(j["subsets"][0]["excited_starts"], 3);
  EXPECT_TRUE(j["subsets"][0]["runs"][0].contains("motion_accel_mps2"));
}

TEST(InitRate, TheStandingRealRigIsNotExcitedAndStartsStatic) {
  // V1_01's first 4.7 s on the ground: the true motion's acceleration is the ground truth's
  // noise (its 20 Hz states are fused with the IMU, well under 0.1 m/s^2), so no start is
  // excited, and each initialises by the static path.
  MCVIO_REQUIRE_SHARED(dir, "euroc/V1_01_micro");
  InitRateOptions o;
  o.dataset = dir;
  o.subsets = {{0, 1}};
  o.starts = 2;
  const InitRateResult r = runInitRate(o);
  ASSERT_TRUE(r.has_groundtruth);
  const auto& s = r.subsets.at(0);
  EXPECT_EQ(s.excited_starts, 0);
  EXPECT_EQ(s.successes, 2);
  for (const auto& run : s.runs) {
    EXPECT_GE(run.motion_accel_mps2, 0.0) << "the ground truth covers the window";
    EXPECT_LT(run.motion_accel_mps2, 0.1);
    EXPECT_EQ(run.method, "static");
    EXPECT_TRUE(run.correct);
  }
}

TEST(InitRate, AndBenchBackendTakeTheGroundTruthFromAFileNamed) {
  // A dataset without its own ground truth (as a bag): V1_01's frames and IMU linked into a
  // folder without state_groundtruth_estimate0. init-rate then judges nothing, bench backend
  // refuses and says how to give it; with --groundtruth naming the original's CSV, both give
  // exactly what they give on the original folder.
  MCVIO_REQUIRE_SHARED(dir, "euroc/V1_01_micro");
  const auto bare = test::tempDir("gt_named");
  std::filesystem::create_directories(bare / "mav0");
  for (const char* sub : {"cam0", "cam1", "imu0"})
    std::filesystem::create_directory_symlink(std::filesystem::absolute(dir / "mav0" / sub), bare / "mav0" / sub);
  const auto gt = dir / "mav0" / "state_groundtruth_estimate0" / "data.csv";
  InitRateOptions o;
  o.subsets = {{0}};
  o.starts = 2;
  o.dataset = dir;
  const InitRateResult original = runInitRate(o);
  o.dataset = bare;
  const InitRateResult without = runInitRate(o);
  EXPECT_FALSE(without.has_groundtruth);
  EXPECT_EQ(without.subsets.at(0).runs.at(0).gravity_error_deg, -1.0);
  o.groundtruth = gt;
  const InitRateResult named = runInitRate(o);
  ASSERT_TRUE(named.has_groundtruth);
  EXPECT_EQ(named.json(), original.json());

  BackendBenchOptions b;
  b.windows = 1;
  b.window_s = 4.0;
  b.dataset = bare;
  try {
    runBackendBench(b);
    ADD_FAILURE() << "bench backend ran without ground truth";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("--groundtruth FILE"), std::string::npos) << e.what();
  }
  b.groundtruth = gt;
  const BackendBenchResult with_file = runBackendBench(b);
  b.dataset = dir;
  b.groundtruth.clear();
  const BackendBenchResult own = runBackendBench(b);
  ASSERT_EQ(with_file.subsets.size(), own.subsets.size());
  for (std::size_t k = 0; k < own.subsets.size(); ++k) {
    ASSERT_EQ(with_file.subsets[k].ate_m.size(), 1u);
    EXPECT_TRUE(std::isfinite(with_file.subsets[k].ate_m[0])) << own.subsets[k].name;
    EXPECT_EQ(with_file.subsets[k].ate_m[0], own.subsets[k].ate_m[0]) << own.subsets[k].name;
  }
  std::filesystem::remove_all(bare);
}

namespace {
// The simulated sequence through mcvio::Odometry, as a program embedding it would feed it:
// each frame's images handed over as pixels with the cameras' own stamps. `early` > 0 hands
// each frame over that many IMU samples before the IMU reaches it (a camera driver ahead of
// the IMU's).
// A dataset frame as a camera driver hands it over: pixels and the cameras' own stamps.
std::vector<OdometryImage> driverImages(const MultiCameraFrame& frame, const Config& cfg) {
  std::vector<OdometryImage> images;
  for (const auto& im : frame.images)
    if (im)
      images.push_back({im->camera,
                        im->t - fromSeconds(cfg.cameras[static_cast<std::size_t>(im->camera)].time_offset_s),
                        *im->image.get()});
  return images;
}

struct FedOdometry {
  Trajectory poses;
  std::size_t frames = 0, max_pending = 0, imu_states = 0;
  std::size_t loop_closures = 0, keyframes_taken = 0;
  Pose loop_correction;  // after flush
};
FedOdometry feedOdometry(const EurocDataset& ds, std::size_t early) {
  const Config& cfg = ds.config();
  OdometryOptions opt;
  opt.replay = true;  // no solver time budget: the same estimates under any load (sanitizers)
  Odometry odo(cfg, opt);
  FedOdometry out;
  odo.onFrame([&](const EstimatorFrameResult& r) {
    ++out.frames;
    if (r.initialized) out.poses.push_back({r.state.t, r.state.T_world_body});
  });
  const auto events = ds.events();
  std::vector<std::size_t> order(events.size());
  for (std::size_t i = 0; i < order.size(); ++i) order[i] = i;
  // Move each frame `early` IMU samples forward in the stream.
  for (std::size_t i = 0; i < order.size() && early > 0; ++i) {
    if (!std::holds_alternative<MultiCameraFrame>(events[order[i]])) continue;
    std::size_t j = i, moved = 0;
    while (j > 0 && moved < early && std::holds_alternative<ImuSample>(events[order[j - 1]])) {
      std::swap(order[j - 1], order[j]);
      --j;
      ++moved;
    }
  }
  for (std::size_t i : order) {
    if (const auto* imu = std::get_if<ImuSample>(&events[i])) {
      out.imu_states += odo.addImu(*imu).has_value();
    } else {
      odo.addImages(driverImages(std::get<MultiCameraFrame>(events[i]), cfg));
      out.max_pending = std::max(out.max_pending, odo.pendingFrames());
    }
  }
  odo.flush();
  EXPECT_EQ(odo.pendingFrames(), 0u);
  out.loop_closures = odo.loopClosures();
  out.loop_correction = odo.loopCorrection();
  out.keyframes_taken = odo.takeFinalizedKeyframes().size();
  return out;
}
}  // namespace

TEST(Odometry, AProgramFeedingSensorDataLiveGetsTheRunsEstimates) {
  // The 13 s sequence fed in time order: every frame processed, initialised within 3 s, and
  // as good as `mcvio run` on it (whose 8 s bound is 5 cm, BuiltInInitialisation...). Fed
  // with each frame three IMU samples ahead of its time, the frames wait for the IMU and the
  // estimates are the same to the bit: a frame is processed once the IMU reaches it, however
  // it arrives.
  const EurocDataset ds = EurocDataset::open(dataset(), configForDataset(dataset(), std::nullopt));
  const FedOdometry in_order = feedOdometry(ds, 0);
  EXPECT_EQ(in_order.frames, ds.frames().size());
  EXPECT_EQ(in_order.max_pending, 0u);
  ASSERT_GT(in_order.poses.size(), ds.frames().size() - 60);         // 60 frames: 3 s at 20 Hz
  EXPECT_GT(in_order.imu_states, 10 * in_order.poses.size() - 200);  // 200 Hz against 20 Hz
  Trajectory gt;
  for (const auto& g : ds.groundTruth()) gt.push_back({g.t, g.T_world_body});
  const auto ate = eval::evaluate(gt, in_order.poses, eval::Alignment::PosYaw, eval::Association::Evo, 0.01, {}).ate;
  EXPECT_EQ(ate.pairs, in_order.poses.size());
  EXPECT_LT(ate.trans.rmse, 0.05);

  const FedOdometry ahead = feedOdometry(ds, 3);
  EXPECT_GE(ahead.max_pending, 1u);
  ASSERT_EQ(ahead.poses.size(), in_order.poses.size());
  for (std::size_t k = 0; k < ahead.poses.size(); ++k) {
    ASSERT_EQ(ahead.poses[k].t, in_order.poses[k].t);
    ASSERT_EQ(ahead.poses[k].pose.p(), in_order.poses[k].pose.p()) << k;
  }

  // Bad input on a live stream: a NaN IMU sample, one going backwards, a frame going
  // backwards, an image of the wrong size; each is left out (with a warning) and the run goes
  // on as if it had not come.
  {
    OdometryOptions opt;
    opt.replay = true;
    Odometry odo(ds.config(), opt);
    Trajectory poses;
    odo.onFrame([&](const EstimatorFrameResult& r) {
      if (r.initialized) poses.push_back({r.state.t, r.state.T_world_body});
    });
    std::size_t frames = 0;
    for (const auto& e : ds.events()) {
      if (const auto* imu = std::get_if<ImuSample>(&e)) {
        odo.addImu(*imu);
        ImuSample bad = *imu;
        bad.t -= 1000;  // 1 us before: not after the previous sample
        odo.addImu(bad);
        continue;
      }
      const auto& f = std::get<MultiCameraFrame>(e);
      odo.addImages(driverImages(f, ds.config()));
      if (++frames == 40) {
        ImuSample nan{f.t + 1000, Vec3::Constant(std::nan("")), Vec3::Zero()};
        odo.addImu(nan);
        odo.addImages({{0, f.t - fromSeconds(0.05), *f.images[0]->image.get()}});  // backwards
        odo.addImages({{1, f.t + 2000, ImageU8(100, 100)}});                       // the wrong size
      }
    }
    odo.flush();
    EXPECT_EQ(odo.droppedFrames(), 1u);
    EXPECT_GT(poses.size(), in_order.poses.size() - 5);
    const auto bad_ate = eval::evaluate(gt, poses, eval::Alignment::PosYaw, eval::Association::Evo, 0.01, {}).ate;
    EXPECT_LT(bad_ate.trans.rmse, 0.05);
  }

  // A camera the config lacks is refused, naming it; nothing is lost.
  Odometry odo(ds.config());
  try {
    odo.addImages({{7, ds.frames().front().t, ImageU8(752, 480)}});
    ADD_FAILURE() << "camera 7 accepted";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("camera 7 is not in the config (2 cameras)"), std::string::npos) << e.what();
  }
  EXPECT_EQ(odo.pendingFrames(), 0u);
}

TEST(Pipeline, BuiltInInitialisationOnTheSimulatedSequence) {
  auto o = options("run_auto_init");
  o.init = "auto";
  const RunSummary s = runPipeline(o);
  ASSERT_TRUE(s.initialized_at_s.has_value());
  EXPECT_NE(s.init_source.find("visual-inertial"), std::string::npos) << s.init_source;
  EXPECT_LT(*s.initialized_at_s, 3.0);
  EXPECT_TRUE(s.failures.empty());
  ASSERT_TRUE(s.ate_rmse_m.has_value());
  // From its own start the 60 s run measures 2.6 cm (docs/benchmarks.md); 8 s, 5 cm bound.
  EXPECT_LT(*s.ate_rmse_m, 0.05);
  // states.csv: every estimated frame in the ground truth's own layout (eval reads it as
  // such), the poses of trajectory.tum, and the biases the estimator had. Against the
  // simulator's (gyro 0.001-0.003 rad/s, accelerometer 0.01-0.03 m/s^2) over the run's second
  // half: the 20 s euroc-like run is within 0.0002 rad/s and 0.013 m/s^2 on every axis, so
  // 0.001 and 0.05 are bounds with room.
  const auto states = readEurocGroundTruth(o.out / "states.csv");
  const Trajectory traj = readTrajectory(o.out / "trajectory.tum");
  ASSERT_EQ(states.size(), traj.size());
  ASSERT_EQ(states.size(), s.estimated_frames);
  const EurocDataset ds = EurocDataset::open(o.dataset, configForDataset(o.dataset, std::nullopt));
  for (std::size_t k = 0; k < states.size(); ++k) {
    ASSERT_EQ(states[k].t, traj[k].t);
    ASSERT_LT((states[k].T_world_body.p() - traj[k].pose.p()).norm(), 2e-6);  // TUM's 6 digits
    if (k < states.size() / 2) continue;
    const auto truth = groundTruthAt(ds.groundTruth(), states[k].t);
    ASSERT_TRUE(truth.has_value());
    EXPECT_LT((states[k].bias_gyro - truth->bias_gyro).cwiseAbs().maxCoeff(), 1e-3) << k;
    EXPECT_LT((states[k].bias_accel - truth->bias_accel).cwiseAbs().maxCoeff(), 0.05) << k;
  }
}

TEST(Pipeline, OfflineRunsAreReproducible) {
  // Offline the result must not depend on how the threads were scheduled nor on where the
  // heap put things: feature ids are numbered per camera, the gyro bias goes back to the
  // front-end with a fixed lag, the solver has no time budget, and the back-end's sums run in
  // the window's order, not its variables' addresses. Two runs in one process (the second
  // meets a heap the first has used) with the built-in initialisation write the same files
  // byte for byte: every estimate to its last bit.
  auto a = options("run_repro_a");
  auto b = options("run_repro_b");
  a.init = b.init = "auto";
  const RunSummary sa = runPipeline(a), sb = runPipeline(b);
  ASSERT_TRUE(sa.ate_rmse_m.has_value() && sb.ate_rmse_m.has_value());
  EXPECT_EQ(sa.estimated_frames, sb.estimated_frames);
  EXPECT_EQ(*sa.ate_rmse_m, *sb.ate_rmse_m);
  for (const char* file : {"trajectory.tum", "trajectory_imu.tum", "keyframes.tum", "vio.csv", "states.csv",
                           "points.ply", "trajectory_loop.tum"}) {
    SCOPED_TRACE(file);
    const std::string fa = test::readFile(a.out / file), fb = test::readFile(b.out / file);
    EXPECT_GT(fa.size(), 1000u);
    EXPECT_TRUE(fa == fb);
  }
  EXPECT_TRUE(test::readFile(a.out / "loops.csv") == test::readFile(b.out / "loops.csv"));
}

TEST(Pipeline, LoopClosureRecognisesTheFigureEightsPlacesAndWritesTheCorrectedTrajectory) {
  // The second lap's keyframes find the first lap's (lapDataset). So little time from a true
  // start has little drift to correct: the corrected trajectory must be as good as the
  // odometry's, not worse by more than the loops' own error (a few millimetres).
  const fs::path lap = lapDataset();
  auto o = options("run_loop");
  o.dataset = lap;
  const RunSummary s = runPipeline(o);
  ASSERT_TRUE(s.loop.has_value());
  EXPECT_GE(s.loop->closures, 3u);
  EXPECT_EQ(s.loop->dropped, 0u);
  EXPECT_GT(s.loop->keyframes, 0.8 * double(s.keyframes)) << "keyframes of the end's window go in too";
  ASSERT_TRUE(s.ate_rmse_m && s.loop->ate_rmse_m);
  EXPECT_LT(*s.loop->ate_rmse_m, *s.ate_rmse_m + 0.003);
  EXPECT_EQ(lines(o.out / "trajectory_loop.tum"), s.estimated_frames);
  EXPECT_EQ(lines(o.out / "loops.csv") - 1, s.loop->closures);
  // The file is the trajectory the summary evaluated.
  const EurocDataset lap_ds = EurocDataset::open(o.dataset, configForDataset(o.dataset, std::nullopt));
  Trajectory gt;
  for (const auto& g : lap_ds.groundTruth()) gt.push_back({g.t, g.T_world_body});
  const auto ev = eval::evaluate(gt, readTrajectory(o.out / "trajectory_loop.tum"), eval::Alignment::PosYaw,
                                 eval::Association::Evo, 0.01, {});
  EXPECT_NEAR(ev.ate.trans.rmse, *s.loop->ate_rmse_m, 1e-5);  // the file's printed digits
  std::ifstream js(o.out / "summary.json");
  const auto j = nlohmann::json::parse(js);
  EXPECT_EQ(j["loop"]["closures"], s.loop->closures);
  // The database: 44 bytes a landmark (tests/loop), ~100-300 landmarks a two-camera keyframe.
  EXPECT_EQ(j["loop"]["database_mb"], s.loop->database_mb);
  EXPECT_GT(s.loop->database_mb, 1e-6 * 44 * 50 * double(s.loop->keyframes));
  EXPECT_LT(s.loop->database_mb, 1e-6 * 44 * 600 * double(s.loop->keyframes));
  // The report draws the corrected trajectory beside the odometry's and gives its ATE.
  const std::string html = report::renderHtml(o.out, std::nullopt);
  const std::string said = "; with loop closure ";
  const auto at = html.find(said);
  ASSERT_NE(at, std::string::npos);
  EXPECT_NEAR(std::stod(html.substr(at + said.size(), 12)), *s.loop->ate_rmse_m, 1e-4);  // printed to 4 decimals
  EXPECT_NE(html.find(">with loop closure</text>"), std::string::npos);
  // Switched off: no loop closure, no files, the odometry the same to the bit.
  auto off = options("run_loop_off");
  off.dataset = lap;
  off.config_set = {"loop.enable=false"};
  const RunSummary s_off = runPipeline(off);
  EXPECT_FALSE(s_off.loop.has_value());
  EXPECT_FALSE(fs::exists(off.out / "trajectory_loop.tum"));
  EXPECT_EQ(test::readFile(off.out / "trajectory.tum"), test::readFile(o.out / "trajectory.tum"));

  // One camera, not the config's first: its images are the frame's only slot (a run of
  // `--cameras 1` once described nothing, looking them up by config index).
  auto one = options("run_loop_cam1");
  one.dataset = lap;
  one.cameras = {1};
  const RunSummary s_one = runPipeline(one);
  ASSERT_TRUE(s_one.loop.has_value());
  EXPECT_GE(s_one.loop->closures, 3u);

  // A program feeding the same data live (mcvio::Odometry) gets loop closure too: loops
  // found once flush() has let it catch up, and the newest pose's correction as small as
  // the odometry's drift over 28 s (a centimetre or two, a fraction of a degree); the
  // keyframes it took per frame are still there for the program.
  const FedOdometry live = feedOdometry(lap_ds, 0);
  EXPECT_GE(live.loop_closures, 3u);
  EXPECT_LT(live.loop_correction.p().norm(), 0.05);
  EXPECT_LT(quat::angularDistance(live.loop_correction.q(), Quat::Identity()), 0.5 * M_PI / 180);
  EXPECT_GT(live.keyframes_taken, 50u);
}

TEST(Pipeline, BackendBenchRunsEverySubsetOnTheSameWindows) {
  // Two 4-s windows of the 13-s sequence (starts 0 and 9 s): all cameras, then each alone;
  // the dataset has no range images, so the true-track subset is left out and says why.
  BackendBenchOptions o;
  o.dataset = dataset();
  o.windows = 2;
  o.window_s = 4.0;
  const BackendBenchResult r = runBackendBench(o);
  ASSERT_EQ(r.subsets.size(), 3u);
  EXPECT_EQ(r.subsets[0].cameras, (std::vector<int>{0, 1}));
  EXPECT_EQ(r.subsets[1].cameras, (std::vector<int>{0}));
  EXPECT_NE(r.true_tracks_skipped.find("cam0/depth"), std::string::npos) << r.true_tracks_skipped;
  EXPECT_FALSE(r.ratio_to_true_tracks.has_value());
  ASSERT_TRUE(r.ratio_to_best_single.has_value());
  for (const auto& s : r.subsets) {
    ASSERT_EQ(s.ate_m.size(), 2u) << s.name;
    EXPECT_NEAR(s.start_s[1], 13.0 - 4.0, 0.06) << s.name;  // the sequence ends at its last frame (20 Hz)
    for (double a : s.ate_m) EXPECT_LT(a, 0.05) << s.name;  // 4 s from a true start: a few cm at most
    EXPECT_GT(s.backend_ms.median, 0.0) << s.name;
  }
  // Each window is exactly the run `mcvio run --start S --duration 4` makes (offline runs are
  // reproducible), and the paired ratio is the median of the per-window ratios (of two, the
  // upper one: `summarize` takes the element at rank round(0.5 (n - 1))).
  PipelineOptions p = options("bench_window");
  p.cameras = {1};
  p.start_s = r.subsets[2].start_s[1];
  p.duration_s = 4.0;
  const RunSummary one = runPipeline(p);
  ASSERT_TRUE(one.ate_rmse_m.has_value());
  EXPECT_NEAR(*one.ate_rmse_m, r.subsets[2].ate_m[1], 1e-9);  // to rounding, as OfflineRunsAreReproducible
  // The point-cloud figures are that run's too (the dataset has the simulator's map.ply).
  ASSERT_TRUE(r.has_map && one.cloud.has_value());
  EXPECT_EQ(one.cloud->registered, r.subsets[2].cloud_registered[1]);
  EXPECT_NEAR(one.cloud->rmse_m, r.subsets[2].cloud_rmse_m[1], 1e-9);
  for (const auto& sub : r.subsets) EXPECT_TRUE(std::isfinite(sub.cloud_rmse_median_m)) << sub.name;
  double q[2];
  for (int k = 0; k < 2; ++k) q[k] = r.subsets[0].ate_m[k] / std::min(r.subsets[1].ate_m[k], r.subsets[2].ate_m[k]);
  EXPECT_NEAR(*r.ratio_to_best_single, std::max(q[0], q[1]), 1e-12);
  EXPECT_NE(r.json().find("\"per_window\""), std::string::npos);
}
