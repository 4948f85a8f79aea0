#include "mcvio/report/report.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <fstream>
#include <map>
#include <nlohmann/json.hpp>
#include <sstream>

#include "mcvio/core/error.hpp"
#include "mcvio/eval/trajectory_eval.hpp"
#include "mcvio/io/point_cloud_io.hpp"
#include "mcvio/io/trajectory_io.hpp"
#include "mcvio/report/svg_plot.hpp"

namespace mcvio::report {

namespace fs = std::filesystem;

namespace {

// timing.csv: a header row, then numbers.
struct Table {
  std::vector<std::string> columns;
  std::vector<std::vector<double>> rows;
  std::vector<double> column(const std::string& name) const {
    const auto it = std::find(columns.begin(), columns.end(), name);
    std::vector<double> out;
    if (it == columns.end()) return out;
    const auto k = static_cast<std::size_t>(it - columns.begin());
    for (const auto& r : rows)
      if (k < r.size()) out.push_back(r[k]);
    return out;
  }
};

std::vector<std::string> split(const std::string& line) {
  std::vector<std::string> out;
  std::stringstream ss(line);
  std::string f;
  while (std::getline(ss, f, ',')) out.push_back(f);
  return out;
}

Table readTiming(const fs::path& path) {
  std::ifstream in(path);
  if (!in) throw Error(path.string(), "cannot open (is this a `mcvio run --out` folder?)");
  Table t;
  std::string line;
  std::size_t n = 0;
  while (std::getline(in, line)) {
    ++n;
    if (line.empty()) continue;
    if (t.columns.empty()) {
      t.columns = split(line);
      continue;
    }
    std::vector<double> row;
    for (const auto& f : split(line)) {
      try {
        row.push_back(std::stod(f));
      } catch (const std::exception&) {
        throw Error(atLine(path.string(), n), "'" + f + "' is not a number");
      }
    }
    t.rows.push_back(std::move(row));
  }
  return t;
}

std::string hexColor(const std::array<std::uint8_t, 3>& c) { return fmt::format("#{:02x}{:02x}{:02x}", c[0], c[1], c[2]); }

std::string figure(const std::string& svg, const std::string& caption) {
  return fmt::format("<figure>{}<figcaption>{}</figcaption></figure>\n", svg, caption);
}

std::string cell(const nlohmann::json& j, const char* key, const char* sub = nullptr, const char* unit = "") {
  if (!j.contains(key) || j[key].is_null()) return "&ndash;";
  const auto& v = sub ? j[key][sub] : j[key];
  if (v.is_number_float()) return fmt::format("{:.3f}{}", v.get<double>(), unit);
  return v.dump() + unit;
}

}  // namespace

std::string renderHtml(const fs::path& run, const std::optional<fs::path>& groundtruth) {
  const fs::path summary_path = run / "summary.json";
  std::ifstream sj(summary_path);
  if (!sj) throw Error(summary_path.string(), "cannot open (is this a `mcvio run --out` folder?)");
  nlohmann::json s;
  try {
    s = nlohmann::json::parse(sj);
  } catch (const std::exception& e) {
    throw Error(summary_path.string(), std::string("not valid JSON: ") + e.what());
  }
  const Trajectory est = readTrajectory(run / "trajectory.tum");
  const Table timing = readTiming(run / "timing.csv");

  std::optional<fs::path> gt_path = groundtruth;
  if (!gt_path && s.contains("groundtruth"))
    gt_path = fs::path(s["groundtruth"].get<std::string>());  // run --groundtruth
  if (!gt_path && s.contains("dataset")) {
    const fs::path p = fs::path(s["dataset"].get<std::string>()) / "mav0" / "state_groundtruth_estimate0" / "data.csv";
    if (fs::exists(p)) gt_path = p;
  }
  // Read once: EuRoC's layout also gives the biases drawn below, TUM's and KITTI's poses only.
  Trajectory gt;
  std::vector<GroundTruthState> gt_states;
  if (gt_path && detectTrajectoryFormat(*gt_path) == TrajectoryFormat::EurocCsv) {
    gt_states = readEurocGroundTruth(*gt_path);
    for (const auto& g : gt_states) gt.push_back({g.t, g.T_world_body});
  } else if (gt_path) {
    gt = readTrajectory(*gt_path);
  }

  const double t0 = !timing.rows.empty() ? timing.rows.front()[0] : (!est.empty() ? toSeconds(est.front().t) : 0.0);
  std::vector<double> marks;
  if (s.contains("initialized_at_s") && s["initialized_at_s"].is_number()) marks.push_back(s["initialized_at_s"].get<double>());

  std::string body;
  // Trajectories: the estimate aligned to the ground truth (posyaw, as for the ATE).
  Series est_xy{"estimate", "#1f77b4", {}}, est_xz{"estimate", "#1f77b4", {}}, gt_xy{"ground truth", "#555", {}, true},
      gt_xz{"ground truth", "#555", {}, true};
  Series err{"translation error", "#d62728", {}};
  // Loop closure's corrected trajectory, where the run wrote one, beside the odometry's.
  const fs::path loop_file = run / "trajectory_loop.tum";
  const Trajectory est_loop = fs::exists(loop_file) ? readTrajectory(loop_file) : Trajectory{};
  Series loop_xy{"with loop closure", "#2ca02c", {}}, loop_err{"with loop closure", "#2ca02c", {}};
  std::string ate_text = "no ground truth";
  // Each stretch between the estimator's resets is in its own world frame and gets its own
  // alignment (as in `mcvio eval`); a pose outside every aligned stretch is drawn unaligned.
  std::vector<eval::Stretch> stretches;
  auto alignOf = [&](Timestamp t) {
    const eval::Stretch* st = eval::stretchAt(stretches, t);
    return st ? st->result.ate.align : eval::Similarity{};
  };
  if (!gt.empty() && est.size() >= 3) {
    try {
      const auto resets = eval::readResetMarkers(run / "trajectory.tum");
      auto ev = eval::evaluateStretches(gt, est, resets, eval::Alignment::PosYaw, eval::Association::Evo, 0.01, {});
      stretches = std::move(ev.stretches);
      ate_text = fmt::format("ATE RMSE {:.4f} m over {} poses (posyaw alignment{})", ev.pooled.ate.trans.rmse,
                             ev.pooled.ate.pairs,
                             stretches.size() > 1
                                 ? fmt::format("; {} stretches between resets, each aligned on its own", stretches.size())
                                 : "");
      for (const auto& [gi, ei] : eval::associate(gt, est, eval::Association::Evo, 0.01)) {
        const Vec3 p = alignOf(est[ei].t).apply(est[ei].pose.p());
        err.points.push_back({toSeconds(est[ei].t) - t0, (p - gt[gi].pose.p()).norm()});
      }
      if (est_loop.size() >= 3) {
        const auto lv =
            eval::evaluateStretches(gt, est_loop, resets, eval::Alignment::PosYaw, eval::Association::Evo, 0.01, {});
        ate_text += fmt::format("; with loop closure {:.4f} m", lv.pooled.ate.trans.rmse);
        for (const auto& [gi, ei] : eval::associate(gt, est_loop, eval::Association::Evo, 0.01)) {
          const eval::Stretch* st = eval::stretchAt(lv.stretches, est_loop[ei].t);
          const Vec3 p = (st ? st->result.ate.align : eval::Similarity{}).apply(est_loop[ei].pose.p());
          loop_err.points.push_back({toSeconds(est_loop[ei].t) - t0, (p - gt[gi].pose.p()).norm()});
          loop_xy.points.push_back({p.x(), p.y()});
        }
      }
    } catch (const Error& e) {
      ate_text = std::string("ATE not computed: ") + e.what();
    }
    for (const auto& g : gt) {
      // Only the span the run covered.
      if (g.t < est.front().t - fromSeconds(1.0) || g.t > est.back().t + fromSeconds(1.0)) continue;
      const Vec3& p = g.pose.p();
      gt_xy.points.push_back({p.x(), p.y()});
      gt_xz.points.push_back({p.x(), p.z()});
    }
  }
  for (const auto& e : est) {
    const Vec3 p = alignOf(e.t).apply(e.pose.p());
    est_xy.points.push_back({p.x(), p.y()});
    est_xz.points.push_back({p.x(), p.z()});
  }
  body += "<h2>Trajectory</h2><p>" + ate_text + "</p>\n";
  const PlotSpec top = plotSpec("Top view", "x [m]", "y [m]", 560, 420, true);
  const PlotSpec side = plotSpec("Side view", "x [m]", "z [m]", 560, 260, true);
  std::vector<Series> top_layers = gt.empty() ? std::vector<Series>{est_xy} : std::vector<Series>{gt_xy, est_xy};
  if (!loop_xy.points.empty()) top_layers.push_back(loop_xy);
  body += figure(linePlot(top, top_layers), "x-y plane");
  body += figure(linePlot(side, gt.empty() ? std::vector<Series>{est_xz} : std::vector<Series>{gt_xz, est_xz}), "x-z plane");
  if (!err.points.empty()) {
    PlotSpec ps = plotSpec("Translation error over time", "time [s]", "error [m]", 1140, 260);
    ps.vertical_lines = marks;
    ps.vertical_label = "initialised";
    body +=
        figure(linePlot(ps, loop_err.points.empty() ? std::vector<Series>{err} : std::vector<Series>{err, loop_err}),
               "after posyaw alignment");
  }

  // The IMU's biases as the estimator had them at each frame (states.csv), beside the ground
  // truth's where it has them: a bias that wanders off the truth is the tilt or the scale of a
  // weakly excited window (docs/benchmarks.md, session 40).
  if (fs::exists(run / "states.csv")) {
    const std::vector<GroundTruthState> states = readEurocGroundTruth(run / "states.csv");
    std::vector<GroundTruthState> truth;
    for (const auto& g : gt_states)
      if (!states.empty() && g.t >= states.front().t && g.t <= states.back().t) truth.push_back(g);
    const bool truth_has_biases = std::any_of(truth.begin(), truth.end(), [](const GroundTruthState& g) {
      return !g.bias_accel.isZero() || !g.bias_gyro.isZero();
    });
    const std::array<const char*, 3> axes{"x", "y", "z"}, colors{"#d62728", "#2ca02c", "#1f77b4"};
    const auto plot = [&](const char* title, const char* unit, auto member) {
      std::vector<Series> layers;
      for (int a = 0; a < 3; ++a) {
        Series est_axis{std::string(axes[a]), colors[a], {}};
        for (const auto& st : states) est_axis.points.push_back({toSeconds(st.t) - t0, member(st)[a]});
        if (truth_has_biases) {
          Series gt_axis{std::string(axes[a]) + " (ground truth)", colors[a], {}, true};
          for (const auto& g : truth) gt_axis.points.push_back({toSeconds(g.t) - t0, member(g)[a]});
          layers.push_back(std::move(gt_axis));
        }
        layers.push_back(std::move(est_axis));
      }
      PlotSpec ps = plotSpec(title, "time [s]", unit, 560, 260);
      ps.vertical_lines = marks;
      ps.vertical_label = "initialised";
      return linePlot(ps, layers);
    };
    if (!states.empty()) {
      body += "<h2>IMU biases</h2>\n";
      const std::string caption =
          truth_has_biases ? "estimate (solid) and ground truth (dashed), body axes" : "estimate, body axes";
      body +=
          figure(plot("Accelerometer bias", "m/s^2", [](const GroundTruthState& g) { return g.bias_accel; }), caption);
      body += figure(plot("Gyroscope bias", "rad/s", [](const GroundTruthState& g) { return g.bias_gyro; }), caption);
    }
  }

  // The landmarks from above, each through its stretch's alignment (points.ply stamps them with
  // their host frame's time), over the walls of the dataset's map where it has one.
  if (fs::exists(run / "points.ply")) {
    const PointCloud pts = readPly(run / "points.ply");
    std::vector<std::string> names;
    if (s.contains("cameras"))
      for (const auto& c : s["cameras"]) names.push_back(c.get<std::string>());
    // One layer per camera, in the run's camera order (points.ply colours them by camera).
    std::vector<std::array<std::uint8_t, 3>> colors;
    std::vector<Series> by_camera;
    auto layerOf = [&](const std::array<std::uint8_t, 3>& c, const std::string& name) -> Series& {
      for (std::size_t k = 0; k < colors.size(); ++k)
        if (colors[k] == c) return by_camera[k];
      colors.push_back(c);
      by_camera.push_back(Series{name, hexColor(c), {}, false, true});
      return by_camera.back();
    };
    for (std::size_t k = 0; k < names.size(); ++k) layerOf(cameraColor(static_cast<int>(k)), names[k]);
    std::vector<double> xs, ys;
    for (std::size_t i = 0; i < pts.points.size(); ++i) {
      Vec3 p = pts.points[i];
      // Through the stretch of its host frame's world frame (host frames lie a frame period or
      // more from any reset, so the seconds' rounding in the PLY cannot move one across).
      if (pts.times.size() == pts.points.size()) p = alignOf(fromSeconds(pts.times[i])).apply(p);
      const auto color = pts.colors.size() == pts.points.size() ? pts.colors[i] : cameraColor(0);
      layerOf(color, "landmarks").points.push_back({p.x(), p.y()});
      xs.push_back(p.x()), ys.push_back(p.y());
    }
    // The view spans the landmarks' 1st to 99th percentiles and a margin: a few far points
    // triangulated from little parallax would otherwise shrink the scene to a corner.
    std::size_t outside = 0;
    double x0 = 0, x1 = 0, y0 = 0, y1 = 0;
    auto inView = [&](double x, double y) { return x >= x0 && x <= x1 && y >= y0 && y <= y1; };
    if (!xs.empty()) {
      auto span = [](std::vector<double> v, double& a, double& b) {
        std::sort(v.begin(), v.end());
        a = v[static_cast<std::size_t>(0.01 * static_cast<double>(v.size() - 1))];
        b = v[static_cast<std::size_t>(0.99 * static_cast<double>(v.size() - 1))];
        const double m = 0.2 * (b - a) + 0.5;
        a -= m, b += m;
      };
      span(xs, x0, x1);
      span(ys, y0, y1);
      for (auto& sr : by_camera) {
        const std::size_t n = sr.points.size();
        sr.points.erase(std::remove_if(sr.points.begin(), sr.points.end(),
                                       [&](const std::pair<double, double>& q) { return !inView(q.first, q.second); }),
                        sr.points.end());
        outside += n - sr.points.size();
      }
    }
    std::vector<Series> layers;
    std::string caption = "landmarks from above, coloured by camera";
    if (s.contains("dataset") && !pts.points.empty()) {
      const fs::path map_file = fs::path(s["dataset"].get<std::string>()) / "map.ply";
      if (fs::exists(map_file)) {
        const PointCloud map = readPly(map_file);
        if (map.normals.size() == map.points.size()) {
          // The walls only (a top view of floor and ceiling samples is a filled rectangle),
          // where the landmarks are.
          Series walls{"map (walls)", "#bbbbbb", {}, false, true};
          for (std::size_t i = 0; i < map.points.size(); ++i) {
            const Vec3& q = map.points[i];
            if (std::abs(map.normals[i].z()) < 0.3 && inView(q.x(), q.y()))
              walls.points.push_back({q.x(), q.y()});
          }
          layers.push_back(std::move(walls));
          caption += ", over the map's walls (map.ply, grey)";
        }
      }
    }
    for (auto& sr : by_camera)
      if (!sr.points.empty()) layers.push_back(std::move(sr));
    if (!stretches.empty()) caption += "; each stretch through the trajectory's alignment";
    if (outside > 0) caption += fmt::format("; {} far landmarks outside the view", outside);
    if (s.contains("cloud") && s["cloud"].is_object())
      caption += fmt::format("; {} of {} within {} m of the map's surface", s["cloud"].value("registered", 0),
                             s["cloud"].value("points", 0), s["cloud"].value("max_dist_m", 0.0));
    body += "<h2>Landmarks</h2>\n";
    body += figure(linePlot(plotSpec("Landmarks, top view", "x [m]", "y [m]", 1140, 560, true), layers), caption);
  }

  // Timing.
  body += "<h2>Timing</h2>\n";
  const auto fe = timing.column("frontend_cpu_ms"), be = timing.column("backend_wall_ms"), solve = timing.column("solve_wall_ms");
  body += figure(histogram(plotSpec("Front-end CPU per frame (all cameras)", "ms", "frames", 370, 240), fe, 30, "#2ca02c"), "");
  body += figure(histogram(plotSpec("Back-end per frame", "ms", "frames", 370, 240), be, 30, "#9467bd"), "");
  std::vector<double> solves;
  for (double v : solve)
    if (v > 0) solves.push_back(v);
  body += figure(histogram(plotSpec("Optimisation", "ms", "frames", 370, 240), solves, 30, "#8c564b"), "");

  // Features per camera over time.
  body += "<h2>Features</h2>\n";
  const auto t = timing.column("t_s");
  std::vector<Series> feats;
  std::size_t ci = 0;
  for (const auto& c : timing.columns) {
    if (c.rfind("features_", 0) != 0) continue;
    const std::string name = c.substr(9);
    const auto nf = timing.column(c), nt = timing.column("tracked_" + name);
    const std::string color = hexColor(cameraColor(static_cast<int>(ci)));
    Series a{name + " features", color, {}}, b{name + " in the window", color, {}, true};
    for (std::size_t i = 0; i < t.size() && i < nf.size(); ++i) a.points.push_back({t[i] - t0, nf[i]});
    for (std::size_t i = 0; i < t.size() && i < nt.size(); ++i) b.points.push_back({t[i] - t0, nt[i]});
    feats.push_back(a);
    feats.push_back(b);
    ++ci;
  }
  PlotSpec fs_spec = plotSpec("Features per camera", "time [s]", "count", 1140, 300);
  fs_spec.vertical_lines = marks;
  fs_spec.vertical_label = "initialised";
  body += figure(linePlot(fs_spec, feats), "solid: tracked by the front-end; dashed: landmarks of the estimator seen in the frame");

  // Summary table.
  std::string table = "<table>";
  auto row = [&](const std::string& k, const std::string& v) { table += "<tr><th>" + k + "</th><td>" + v + "</td></tr>"; };
  row("front-end", cell(s, "frontend"));
  row("cameras", cell(s, "cameras"));
  row("frames / estimated / keyframes", cell(s, "frames") + " / " + cell(s, "estimated_frames") + " / " + cell(s, "keyframes"));
  row("initialised at", cell(s, "initialized_at_s", nullptr, " s"));
  row("failures (resets)", s.contains("failures") ? std::to_string(s["failures"].size()) : "&ndash;");
  // Counted stretches, where there were any: how many, and their time in all.
  auto countRow = [&](const std::string& k, const char* count, const char* seconds) {
    if (s.contains(count) && s[count].get<int>() > 0) row(k, cell(s, count) + " (" + cell(s, seconds, nullptr, " s") + ")");
  };
  countRow("IMU gaps bridged on vision", "imu_gaps_bridged", "imu_bridged_s");
  countRow("every camera blind, the IMU alone carrying the estimate", "blind_spells", "blind_s");
  countRow("at rest, a zero-velocity factor holding the state", "rest_spells", "rest_s");
  // The IMU's noise where the estimator raised it from the samples (an older summary has none).
  if (s.contains("imu_noise_density") && s["imu_noise_density"].is_object()) {
    const auto& n = s["imu_noise_density"];
    const auto used = [&](const char* k) { return n[k].value("used_median", 0.0); };
    const auto conf = [&](const char* k) { return n[k].value("configured", 0.0); };
    if (n.value("raised", false))
      row("IMU noise from its samples (median; configured)",
          fmt::format("accelerometer {:.3g} m/s&sup2;/&radic;Hz ({:.3g}), gyroscope {:.3g} rad/s/&radic;Hz ({:.3g})",
                      used("accelerometer"), conf("accelerometer"), used("gyroscope"), conf("gyroscope")));
  }
  row("dropped frames", cell(s, "dropped_frames"));
  row("front-end CPU per frame (median / p95)",
      cell(s, "frontend_cpu_ms_per_frame", "median", " ms") + " / " + cell(s, "frontend_cpu_ms_per_frame", "p95", " ms"));
  row("back-end per optimisation (median / p95)",
      cell(s, "backend_ms_per_optimization", "median", " ms") + " / " + cell(s, "backend_ms_per_optimization", "p95", " ms"));
  row("latency image to pose (median / p95)", cell(s, "latency_ms", "median", " ms") + " / " + cell(s, "latency_ms", "p95", " ms"));
  row("real-time factor", cell(s, "realtime_factor"));
  row("ATE RMSE", cell(s, "ate_rmse_m", nullptr, " m"));
  if (s.contains("loop") && s["loop"].is_object()) {
    const auto& l = s["loop"];
    row("loop closure (loops / keyframes)", fmt::format("{} / {}", l.value("closures", 0), l.value("keyframes", 0)));
    if (l.contains("ate_rmse_m") && l["ate_rmse_m"].is_number())
      row("ATE RMSE with loop closure (trajectory_loop.tum)", fmt::format("{:.4f} m", l["ate_rmse_m"].get<double>()));
  }
  if (s.contains("cloud") && s["cloud"].is_object()) {
    const auto& c = s["cloud"];
    row("landmarks near the map (registered / all, RMSE)",
        fmt::format("{} / {} within {} m of the map's surface, RMSE {:.4f} m", c.value("registered", 0), c.value("points", 0),
                    c.value("max_dist_m", 0.0), c.value("rmse_m", 0.0)));
  }
  table += "</table>\n";
  std::string failures;
  if (s.contains("failures"))
    for (const auto& f : s["failures"]) failures += "<li>" + f.get<std::string>() + "</li>";
  if (!failures.empty()) failures = "<h3>Failures</h3><ul>" + failures + "</ul>";

  return "<!DOCTYPE html>\n<html><head><meta charset=\"utf-8\"><title>mcvio run report</title>\n"
         "<style>body{font-family:sans-serif;max-width:1180px;margin:1em auto;color:#222}"
         "figure{display:inline-block;margin:4px}figcaption{font-size:12px;color:#555}"
         "table{border-collapse:collapse}th,td{border:1px solid #ccc;padding:3px 8px;text-align:left}"
         "th{background:#f4f4f4}</style></head><body>\n"
         "<h1>mcvio run report</h1><p>" + run.string() + "</p>\n" + table + failures + body + "</body></html>\n";
}

}  // namespace mcvio::report
