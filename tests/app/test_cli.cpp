#include <gtest/gtest.h>

#include <array>
#include <cstdlib>
#include <cstdio>
#include <memory>
#include <nlohmann/json.hpp>

#include "test_support.hpp"

namespace {

struct Result {
  int status;
  std::string out;
};

// Runs the built `mcvio` binary; stdout and stderr together.
Result run(const std::string& args, bool merge_stderr = true) {
  const std::string cmd = std::string(MCVIO_BINARY) + " " + args + (merge_stderr ? " 2>&1" : " 2>/dev/null");
  std::unique_ptr<FILE, int (*)(FILE*)> pipe(popen(cmd.c_str(), "r"), pclose);
  std::string out;
  std::array<char, 4096> buf;
  while (std::fgets(buf.data(), buf.size(), pipe.get())) out += buf.data();
  const int raw = pclose(pipe.release());
  return {WIFEXITED(raw) ? WEXITSTATUS(raw) : -1, out};
}

}  // namespace

TEST(Cli, VersionAndHelp) {
  const auto v = run("--version");
  EXPECT_EQ(v.status, 0);
  EXPECT_NE(v.out.find("mcvio 0."), std::string::npos) << v.out;
  const auto h = run("--help");
  EXPECT_EQ(h.status, 0);
  for (const char* sub : {"info", "config"}) EXPECT_NE(h.out.find(sub), std::string::npos) << sub;
  EXPECT_NE(run("").status, 0);              // a subcommand is required
  EXPECT_NE(run("frobnicate").status, 0);    // unknown subcommand
  EXPECT_NE(run("--log-level loud config check x.yaml").status, 0);
}

TEST(Cli, InfoOnRealDataset) {
  MCVIO_REQUIRE_SHARED(dir, "euroc/V1_01_micro");
  const auto r = run("info --dataset " + dir.string() + " --json", false);
  ASSERT_EQ(r.status, 0) << r.out;
  EXPECT_NE(r.out.find("\"frames\": 95"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("\"images_listed\": 99"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("\"missing_images\""), std::string::npos) << r.out;
  const auto text = run("info --dataset " + dir.string());
  EXPECT_EQ(text.status, 0);
  EXPECT_NE(text.out.find("do not exist"), std::string::npos) << text.out;  // the warning names them
}

TEST(Cli, ACameraWithoutItsCalibrationIsLeftOutAndNamed) {
  // cam1's images and data.csv are there, its sensor.yaml is not (and no mcvio.yaml overrides
  // the import): the dataset opens with cam0 alone and the warning names cam1.
  const auto dir = mcvio::test::tempDir("cli_no_calibration");
  const auto ds = (dir / "ds").string();
  ASSERT_EQ(run("simulate --scenario euroc-like --duration 0.5 --no-depth --out " + ds).status, 0);
  std::filesystem::remove(dir / "ds" / "mcvio.yaml");
  std::filesystem::remove(dir / "ds" / "mav0" / "cam1" / "sensor.yaml");
  const auto r = run("info --dataset " + ds);
  ASSERT_EQ(r.status, 0) << r.out;
  EXPECT_NE(r.out.find("no sensor.yaml beside its data.csv: camera cam1 not used"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("cam0"), std::string::npos) << r.out;
  const auto j = run("info --json --dataset " + ds, false);
  ASSERT_EQ(j.status, 0) << j.out;
  EXPECT_EQ(nlohmann::json::parse(j.out)["cameras"].size(), 1u);
}

TEST(Cli, NumericOptionsOutOfRangeAreRefusedNamingTheOption) {
  // Each of these was taken before: a negative --warmup printed 0.000 ms, a negative
  // --duration simulated the scenario's whole 60 s, --max-features 0 kept the config's.
  const auto dir = mcvio::test::tempDir("cli_ranges");
  const std::string ds = (dir / "none").string(), out = (dir / "out").string();
  const std::pair<std::string, std::string> cases[] = {
      {"bench frontend --dataset " + ds + " --warmup -1", "--warmup: must be zero or positive, got '-1'"},
      {"bench frontend --dataset " + ds + " --frames 0", "--frames: must be positive"},
      {"bench frontend --dataset " + ds + " --max-features 0", "--max-features: must be positive"},
      {"run --dataset " + ds + " --start -5", "--start: must be zero or positive"},
      {"run --dataset " + ds + " --duration -1", "--duration: must be positive"},
      {"simulate --scenario euroc-like --duration -1 --out " + out, "--duration: must be positive"},
      {"simulate --scenario euroc-like --threads x --out " + out, "--threads: must be positive, got 'x'"},
      {"eval --groundtruth a.tum --estimate b.tum --max-diff -0.1", "--max-diff: must be positive"},
      {"eval-cloud --map a.ply --cloud b.ply --max-dist 0", "--max-dist: must be positive"},
      // Spans that would overflow the nanosecond clock: accepted before, garbage after.
      {"run --dataset " + ds + " --duration inf", "--duration: must be a finite number up to 1e9, got 'inf'"},
      {"simulate --scenario euroc-like --duration 1e300 --out " + out, "--duration: must be a finite number up to 1e9"},
      {"init-rate --dataset " + ds + " --timeout inf", "--timeout: must be a finite number up to 1e9"},
      {"bench backend --dataset " + ds + " --window nan", "--window: must be positive, got 'nan'"},
  };
  for (const auto& [args, message] : cases) {
    const auto r = run(args);
    EXPECT_NE(r.status, 0) << args;
    EXPECT_NE(r.out.find(message), std::string::npos) << args << "\n" << r.out;
  }
  EXPECT_FALSE(std::filesystem::exists(out));  // nothing was simulated
}

TEST(Cli, EvalSaysWhenAnRpeSegmentIsLongerThanTheTrajectory) {
  // 20 poses 1 cm apart (19 cm in all): RPE over 0.05 m has pairs, over 1 m none, and the
  // output says so instead of printing zeros; the JSON's statistics are null. A segment
  // length that is not a positive number is refused, naming it.
  const auto dir = mcvio::test::tempDir("cli_rpe");
  std::string tum;
  for (int i = 0; i < 20; ++i) tum += std::to_string(i * 0.1) + " " + std::to_string(i * 0.01) + " 0 0 0 0 0 1\n";
  mcvio::test::writeFile(dir / "gt.tum", tum);
  mcvio::test::writeFile(dir / "est.tum", tum);
  const std::string files = " --groundtruth " + (dir / "gt.tum").string() + " --estimate " + (dir / "est.tum").string();
  const auto r = run("eval" + files + " --rpe 0.05,1");
  ASSERT_EQ(r.status, 0) << r.out;
  EXPECT_NE(r.out.find("RPE over 0.05 m: "), std::string::npos) << r.out;
  EXPECT_EQ(r.out.find("RPE over 0.05 m: no pairs"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("RPE over 1 m: no pairs (the associated trajectory is shorter than that)"), std::string::npos) << r.out;
  const auto j = run("eval" + files + " --rpe 1 --json", false);
  ASSERT_EQ(j.status, 0) << j.out;
  const auto rpe = nlohmann::json::parse(j.out)["rpe"];
  ASSERT_EQ(rpe.size(), 1u);
  EXPECT_EQ(rpe[0]["pairs"], 0);
  EXPECT_TRUE(rpe[0]["trans"].is_null());
  for (const char* bad : {"1,-5", "2m", "0"}) {
    const auto b = run("eval" + files + " --rpe " + bad);
    EXPECT_NE(b.status, 0) << bad;
    EXPECT_NE(b.out.find("is not a segment length in metres (positive)"), std::string::npos) << bad << "\n" << b.out;
  }
}

TEST(Cli, EvalAlignsEachStretchBetweenMarkedResetsOnItsOwn) {
  // 20 poses on a line; the estimate's last 10 are in a world frame 3 m off (what a reset
  // does), after the marker mcvio run writes. By default eval aligns each stretch on its own
  // (errors zero, to print precision); --no-split gives one alignment, which cannot fit both.
  const auto dir = mcvio::test::tempDir("cli_eval_resets");
  std::string gt, est;
  for (int i = 0; i < 20; ++i) {
    const std::string t = std::to_string(1 + i * 0.1);
    gt += t + " " + std::to_string(i * 0.1) + " " + std::to_string(0.02 * i * i) + " 0 0 0 0 1\n";
    if (i == 10) est += "# reset at t=" + t + ": blind; the poses below are a new start\n";
    est += t + " " + std::to_string(i * 0.1 + (i >= 10 ? 3.0 : 0.0)) + " " + std::to_string(0.02 * i * i) + " 0 0 0 0 1\n";
  }
  mcvio::test::writeFile(dir / "gt.tum", gt);
  mcvio::test::writeFile(dir / "est.tum", est);
  const std::string files = " --groundtruth " + (dir / "gt.tum").string() + " --estimate " + (dir / "est.tum").string();
  const auto r = run("eval" + files);
  ASSERT_EQ(r.status, 0) << r.out;
  EXPECT_NE(r.out.find("1 reset(s) marked in"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("2 stretch(es) aligned each on its own"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("t=1.000 .. 1.900 s: 10 pairs"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("pairs 20  alignment se3 (per stretch)"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("ATE trans    rmse 0.000000"), std::string::npos) << r.out;
  const auto one = run("eval" + files + " --no-split");
  ASSERT_EQ(one.status, 0) << one.out;
  EXPECT_EQ(one.out.find("reset(s) marked"), std::string::npos) << one.out;
  EXPECT_EQ(one.out.find("ATE trans    rmse 0.000000"), std::string::npos) << one.out;
  const auto j = nlohmann::json::parse(run("eval" + files + " --json", false).out);
  EXPECT_EQ(j["resets"], 1);
  ASSERT_EQ(j["stretches"].size(), 2u);
  EXPECT_EQ(j["stretches"][1]["pairs"], 10);
  EXPECT_LT(j["ate_trans"]["rmse"].get<double>(), 1e-5);
}

TEST(Cli, ConfigImportThenCheck) {
  MCVIO_REQUIRE_SHARED(chain, "calib/kalibr/euroc_mav/kalibr_imucam_chain.yaml");
  MCVIO_REQUIRE_SHARED(imu, "calib/kalibr/euroc_mav/kalibr_imu_chain.yaml");
  const auto dir = mcvio::test::tempDir("cli_config");
  const auto out = dir / "mcvio.yaml";
  const auto r = run("config import " + chain.string() + " --imu " + imu.string() + " --out " + out.string());
  ASSERT_EQ(r.status, 0) << r.out;
  const auto c = run("config check " + out.string());
  EXPECT_EQ(c.status, 0) << c.out;
  EXPECT_NE(c.out.find("valid, 2 camera(s)"), std::string::npos) << c.out;
  std::filesystem::remove_all(dir);
}

TEST(Cli, BadConfigExitsNonZeroNamingTheKey) {
  const auto dir = mcvio::test::tempDir("cli_bad");
  mcvio::test::writeFile(dir / "bad.yaml",
                         "cameras:\n  - model: pinhole\n    intrinsics: [1, 1, 1, 1]\n    resolution: [10, 10]\n"
                         "    T_body_cam: [1,0,0,0, 0,1,0,0, 0,0,1,0, 0,0,0,1]\n    colour: red\n"
                         "imu: {rate_hz: 200, gyroscope_noise_density: 1, gyroscope_random_walk: 1,"
                         " accelerometer_noise_density: 1, accelerometer_random_walk: 1}\n");
  const auto r = run("config check " + (dir / "bad.yaml").string());
  EXPECT_EQ(r.status, 1);
  EXPECT_NE(r.out.find("cameras[0].colour"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("line 6"), std::string::npos) << r.out;
  std::filesystem::remove_all(dir);
}

TEST(Cli, SetChangesAKeyOfTheDatasetsConfigAndABadOneIsNamed) {
  MCVIO_REQUIRE_SHARED(root, "euroc/V1_01_micro");
  const auto ok =
      run("info --dataset " + root.string() + " --set estimator.window_size=12 --set frontend.profile=fast");
  EXPECT_EQ(ok.status, 0) << ok.out;
  const auto bad = run("info --dataset " + root.string() + " --set estimator.windw_size=12");
  EXPECT_EQ(bad.status, 1) << bad.out;
  EXPECT_NE(bad.out.find("--set estimator.windw_size=12: key 'estimator.windw_size': unknown key"), std::string::npos)
      << bad.out;
  // `config import` writes the settings into the config it makes.
  const auto dir0 = mcvio::test::tempDir("cli_import_set");
  const auto tuned =
      run("config import " + root.string() + " --set estimator.window_size=12 --set frontend.profile=fast --out " +
          (dir0 / "t.yaml").string());
  ASSERT_EQ(tuned.status, 0) << tuned.out;
  const std::string written = mcvio::test::readFile(dir0 / "t.yaml");
  EXPECT_NE(written.find("window_size: 12"), std::string::npos) << written;  // every --set, not the last one only
  EXPECT_NE(written.find("profile: fast"), std::string::npos) << written;
  std::filesystem::remove_all(dir0);
  // A file of options alone is no config: the message says what to do instead.
  const auto dir = mcvio::test::tempDir("cli_options_only");
  mcvio::test::writeFile(dir / "tuning.yaml", "estimator:\n  window_size: 12\n");
  const auto partial = run("info --dataset " + root.string() + " --config " + (dir / "tuning.yaml").string());
  EXPECT_EQ(partial.status, 1) << partial.out;
  EXPECT_NE(partial.out.find("pass --set KEY=VALUE"), std::string::npos) << partial.out;
  std::filesystem::remove_all(dir);
}

TEST(Cli, ABagIsADatasetWithItsConfigNamed) {
  const std::string bag = mcvio::test::testData("rosbag/lz4.bag").string();
  // A bag carries no calibration: `info` lists its topics, `run` says what is missing.
  const auto topics = run("info --dataset " + bag + " --json");
  ASSERT_EQ(topics.status, 0) << topics.out;
  const auto t = nlohmann::json::parse(topics.out.substr(topics.out.find('{')));
  ASSERT_EQ(t["topics"].size(), 6u) << topics.out;
  EXPECT_EQ(t["topics"][0]["topic"], "/cam0/image_raw");
  EXPECT_EQ(t["topics"][0]["type"], "sensor_msgs/Image");
  EXPECT_EQ(t["topics"][5]["topic"], "/imu0");
  EXPECT_EQ(t["topics"][5]["messages"], 101);
  EXPECT_NEAR(t["topics"][5]["rate_hz"].get<double>(), 200.0, 1e-6);  // recorded every 5 ms exactly
  const auto bare = run("run --dataset " + bag + " --out " + mcvio::test::tempDir("cli_bag_run").string());
  EXPECT_EQ(bare.status, 1) << bare.out;
  EXPECT_NE(bare.out.find("lz4.bag: a ROS bag holds no calibration: pass --config FILE"), std::string::npos)
      << bare.out;
  const auto dir = mcvio::test::tempDir("cli_bag");
  mcvio::test::writeFile(dir / "rig.yaml",
                         "cameras:\n  - name: cam0\n    model: pinhole-radtan\n    intrinsics: [20, 20, 12, 8]\n"
                         "    resolution: [24, 16]\n    T_body_cam: [1,0,0,0, 0,1,0,0, 0,0,1,0, 0,0,0,1]\n"
                         "  - name: cam1\n    model: pinhole-radtan\n    intrinsics: [20, 20, 12, 8]\n"
                         "    resolution: [24, 16]\n    topic: /cam2/compressed\n"
                         "    T_body_cam: [1,0,0,0, 0,1,0,0, 0,0,1,0.1, 0,0,0,1]\n"
                         "imu:\n  rate_hz: 200\n  gyroscope_noise_density: 1e-4\n  gyroscope_random_walk: 1e-5\n"
                         "  accelerometer_noise_density: 1e-3\n  accelerometer_random_walk: 1e-4\n");
  const auto info =
      run("info --dataset " + bag + " --config " + (dir / "rig.yaml").string() + " --check-images --json");
  ASSERT_EQ(info.status, 0) << info.out;
  const auto j = nlohmann::json::parse(info.out.substr(info.out.find('{')));
  EXPECT_EQ(j["imu"]["samples"], 101) << info.out;
  EXPECT_EQ(j["frames"], 6) << info.out;  // cam2's PNGs are stamped with cam0's images
  EXPECT_EQ(j["cameras"][1]["images_present"], 6) << info.out;
  EXPECT_TRUE(j["corrupt_images"].empty()) << info.out;  // every image decoded, of its calibrated size
  // Ground truth from a file named: one that is not there is named.
  const auto gt = run("run --dataset " + bag + " --config " + (dir / "rig.yaml").string() + " --groundtruth " +
                      (dir / "absent.csv").string() + " --out " + (dir / "run").string());
  EXPECT_EQ(gt.status, 1) << gt.out;
  EXPECT_NE(gt.out.find("absent.csv: file not found"), std::string::npos) << gt.out;
  for (const char* cmd : {"init-rate", "bench backend", "bench frontend"}) {
    const auto other = run(std::string(cmd) + " --dataset " + bag + " --config " + (dir / "rig.yaml").string() +
                           " --groundtruth " + (dir / "absent.csv").string());
    EXPECT_EQ(other.status, 1) << cmd << ": " << other.out;
    EXPECT_NE(other.out.find("absent.csv: file not found"), std::string::npos) << cmd << ": " << other.out;
  }
  // A topic changed for one run, and a wrong one named with the bag's topics.
  const auto wrong = run("info --dataset " + bag + " --config " + (dir / "rig.yaml").string() +
                         " --set 'cameras[1].topic=/cam9/image_raw'");
  EXPECT_EQ(wrong.status, 1) << wrong.out;
  EXPECT_NE(wrong.out.find("no topic '/cam9/image_raw' (cameras[1].topic)"), std::string::npos) << wrong.out;
  std::filesystem::remove_all(dir);
}

TEST(Cli, RunPrintsItsSummaryAndSaysWhatTheOfflineLatencyIs) {
  // Offline the dataset is handed over faster than the estimator takes it, so the printed
  // image -> pose latency is mostly queueing (hundreds of ms on a 20 s run): the text says
  // so, and with --realtime (a sensor's latency) it does not.
  const auto dir = mcvio::test::tempDir("cli_run_summary");
  const auto sim = run("simulate --scenario euroc-like --duration 3 --no-depth --out " + (dir / "ds").string());
  ASSERT_EQ(sim.status, 0) << sim.out;
  const auto offline = run("run --quiet --dataset " + (dir / "ds").string());
  ASSERT_EQ(offline.status, 0) << offline.out;
  for (const char* line : {"frames ", "initialised at ", "front-end (cpu, accurate) CPU per frame", "latency image -> pose: ",
                           "real-time factor "})
    EXPECT_NE(offline.out.find(line), std::string::npos) << line << "\n" << offline.out;
  EXPECT_NE(offline.out.find("(offline: mostly the wait in the queue; --realtime for a sensor's latency)"), std::string::npos)
      << offline.out;
  const auto live = run("run --quiet --realtime --duration 1 --dataset " + (dir / "ds").string());
  ASSERT_EQ(live.status, 0) << live.out;
  EXPECT_NE(live.out.find("latency image -> pose: "), std::string::npos) << live.out;
  EXPECT_EQ(live.out.find("offline:"), std::string::npos) << live.out;
}

TEST(Cli, BenchFrontendRunsBackendsSideBySide) {
  // Two seconds of the simulated euroc-like rig (with range images), benched with the same
  // backend twice: interleaved frame by frame, both runs must see the same frames and report
  // the same tracking figures (the tracker is deterministic), and every key issue #4 lists.
  const auto dir = mcvio::test::tempDir("cli_bench_frontend");
  const auto sim = run("simulate --scenario euroc-like --duration 2 --out " + (dir / "ds").string());
  ASSERT_EQ(sim.status, 0) << sim.out;
  const auto r = run("bench frontend --dataset " + (dir / "ds").string() + " --frontend cpu,cpu --json", false);
  ASSERT_EQ(r.status, 0) << r.out;
  const auto j = nlohmann::json::parse(r.out);
  ASSERT_TRUE(j.is_array());
  ASSERT_EQ(j.size(), 2u);
  for (const auto& b : j) {
    for (const char* key : {"frontend", "cameras", "frames", "wall_ms", "cpu_ms", "features", "new_features", "track_length",
                            "grid_occupancy", "track_error_px", "outlier_rate", "machine"})
      EXPECT_TRUE(b.contains(key)) << key;
    EXPECT_EQ(b["frontend"], "cpu");
    EXPECT_EQ(b["cameras"].size(), 2u);
    EXPECT_GT(b["cpu_ms"]["median"].get<double>(), 0);
    EXPECT_LE(b["cpu_ms"]["median"].get<double>(), b["cpu_ms"]["p95"].get<double>());
    // Euroc-like tracks neither fall behind their points nor run ahead (this 2 s: -2.4e-4 of
    // the displacement on average, 15 s: 2e-5; the helmet's fisheye tracks lagged by 2.3e-3 until
    // their lenses ended at 95 degrees and new corners kept clear of the image circle: 0.9e-3).
    ASSERT_TRUE(b.contains("track_lag"));
    EXPECT_LT(std::abs(b["track_lag"]["mean_fraction"].get<double>()), 2e-3);
    EXPECT_LT(b["track_lag"]["behind_share"].get<double>(), 0.02);
    // The tracker's own decisions, outside the image engine: part of the frame's time.
    ASSERT_TRUE(b.contains("host_decisions_ms"));
    EXPECT_GT(b["host_decisions_ms"]["median"].get<double>(), 0);
    EXPECT_LT(b["host_decisions_ms"]["median"].get<double>(), b["wall_ms"]["median"].get<double>());
    // 150-feature budget, 752x480: the budget is filled and the 8x8 grid mostly covered.
    EXPECT_GT(b["features"]["mean"].get<double>(), 100);
    EXPECT_GT(b["grid_occupancy"].get<double>(), 0.5);
    // Tracked features are some of all features: their cells are a subset.
    EXPECT_GT(b["grid_occupancy_tracked"].get<double>(), 0.5);
    EXPECT_LE(b["grid_occupancy_tracked"].get<double>(), b["grid_occupancy"].get<double>());
    // Per camera, the 8x8 map of where the features were; its mean is the camera's occupancy.
    for (const auto& pc : b["per_camera"]) {
      ASSERT_EQ(pc["grid_cells"].size(), 8u);
      double sum = 0;
      for (const auto& row : pc["grid_cells"]) {
        ASSERT_EQ(row.size(), 8u);
        for (const auto& c : row) {
          EXPECT_GE(c.get<double>(), 0.0);
          EXPECT_LE(c.get<double>(), 1.0);
          sum += c.get<double>();
        }
      }
      EXPECT_NEAR(sum / 64.0, pc["grid_occupancy"].get<double>(), 1e-12);
    }
    // Against the simulator's truth: sub-pixel steps (measured 0.16 px median on 60 s).
    EXPECT_LT(b["track_error_px"]["median"].get<double>(), 0.5);
  }
  EXPECT_EQ(j[0]["frames"], j[1]["frames"]);
  EXPECT_EQ(j[0]["features"], j[1]["features"]);
  EXPECT_EQ(j[0]["track_error_px"], j[1]["track_error_px"]);
  EXPECT_EQ(j[0]["grid_occupancy"], j[1]["grid_occupancy"]);
  // With ground truth the rotations are bias-corrected by default, as in a running system,
  // and every camera frame but the first of each camera (1 of 41) has one.
  EXPECT_EQ(j[0]["machine"]["gyro_bias"], "groundtruth");
  EXPECT_NEAR(j[0]["gyro_rotation_share"].get<double>(), 40.0 / 41.0, 1e-9);
  // LK's vector width is reported: 16 where the CPU runs the AVX-512 bodies, else 8; the
  // environment can cap it at 8 (and a value it cannot take is named and ignored). The widths
  // differ by float rounding only: the same frames, step errors within a hundredth of a pixel.
  const int lanes = j[0]["machine"]["lk_vector_lanes"].get<int>();
  EXPECT_TRUE(lanes == 8 || lanes == 16) << lanes;
  EXPECT_FALSE(j[0]["machine"]["lk_vector_lanes_why"].get<std::string>().empty());
  // And how the anchored refinement samples: byte permutes only at 16 lanes (AVX-512).
  const std::string sampler = j[0]["machine"]["anchor_sampler"].get<std::string>();
  EXPECT_TRUE(sampler == "byte permutes (AVX-512 VBMI)" || sampler == "AVX2 gathers" || sampler == "NEON table lookups" ||
              sampler == "scalar") << sampler;
  if (lanes == 8) {
    EXPECT_NE(sampler, "byte permutes (AVX-512 VBMI)");
  }
  ::setenv("MCVIO_MAX_VECTOR_LANES", "8", 1);
  const auto capped = run("bench frontend --dataset " + (dir / "ds").string() + " --frontend cpu --json", false);
  ::setenv("MCVIO_MAX_VECTOR_LANES", "12", 1);
  const auto odd = run("bench frontend --dataset " + (dir / "ds").string() + " --frontend cpu --frames 3");
  ::unsetenv("MCVIO_MAX_VECTOR_LANES");
  ASSERT_EQ(capped.status, 0) << capped.out;
  const auto cj = nlohmann::json::parse(capped.out);
  EXPECT_EQ(cj["machine"]["lk_vector_lanes"], 8);
  EXPECT_NE(cj["machine"]["anchor_sampler"], "byte permutes (AVX-512 VBMI)");
  if (lanes == 16) {
    EXPECT_EQ(cj["machine"]["lk_vector_lanes_why"], "capped by MCVIO_MAX_VECTOR_LANES");
  }
  EXPECT_EQ(cj["frames"], j[0]["frames"]);
  EXPECT_NEAR(cj["track_error_px"]["median"].get<double>(), j[0]["track_error_px"]["median"].get<double>(), 0.01);
  EXPECT_EQ(odd.status, 0) << odd.out;
  EXPECT_NE(odd.out.find("MCVIO_MAX_VECTOR_LANES='12' ignored"), std::string::npos) << odd.out;
  EXPECT_NE(odd.out.find("LK vectors of " + std::to_string(lanes) + " floats"), std::string::npos) << odd.out;
  const auto bad = run("bench frontend --dataset " + (dir / "ds").string() + " --frontend cpu,nonsense");
  EXPECT_NE(bad.status, 0);
  EXPECT_NE(bad.out.find("nonsense"), std::string::npos) << bad.out;
  // The two profiles side by side: labelled, and the fast one without the anchored
  // refinement, so its tracks' errors accumulate (15 s: drift median 0.24 against 0.59 px).
  const auto prof = run("bench frontend --dataset " + (dir / "ds").string() + " --frontend cpu,cpu:fast --json", false);
  ASSERT_EQ(prof.status, 0) << prof.out;
  const auto pj = nlohmann::json::parse(prof.out);
  ASSERT_EQ(pj.size(), 2u);
  EXPECT_EQ(pj[0]["label"], "cpu");
  EXPECT_EQ(pj[0]["profile"], "accurate");
  EXPECT_EQ(pj[1]["label"], "cpu:fast");
  EXPECT_EQ(pj[1]["frontend"], "cpu");
  EXPECT_EQ(pj[1]["profile"], "fast");
  EXPECT_EQ(pj[0]["track_error_px"], j[0]["track_error_px"]);  // the accurate run is the default one
  EXPECT_GT(pj[1]["track_drift_px"]["median"].get<double>(), 1.5 * pj[0]["track_drift_px"]["median"].get<double>());
  for (const char* entry : {"opencv:fast", "cpu:turbo"}) {
    const auto e = run("bench frontend --dataset " + (dir / "ds").string() + " --frontend cpu," + entry);
    EXPECT_NE(e.status, 0) << entry;
    EXPECT_NE(e.out.find(entry), std::string::npos) << e.out;
  }
  // Without ground truth: auto runs on raw rotations, an explicit groundtruth is refused.
  std::filesystem::remove_all(dir / "ds" / "mav0" / "state_groundtruth_estimate0");
  const auto raw = run("bench frontend --dataset " + (dir / "ds").string() + " --frontend cpu --frames 10 --json", false);
  ASSERT_EQ(raw.status, 0) << raw.out;
  EXPECT_EQ(nlohmann::json::parse(raw.out)["machine"]["gyro_bias"], "none");
  const auto no_truth = run("bench frontend --dataset " + (dir / "ds").string() + " --frontend cpu --gyro-bias groundtruth");
  EXPECT_NE(no_truth.status, 0);
  EXPECT_NE(no_truth.out.find("--gyro-bias"), std::string::npos) << no_truth.out;
  EXPECT_NE(no_truth.out.find("state_groundtruth_estimate0"), std::string::npos) << no_truth.out;
}
