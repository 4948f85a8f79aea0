// `mcvio eval`: ATE and RPE of an estimate against ground truth, as evo and the TUM tool
// compute them.
#include <fmt/format.h>

#include <memory>
#include <optional>
#include <nlohmann/json.hpp>
#include <sstream>

#include "commands.hpp"
#include "mcvio/core/error.hpp"
#include "mcvio/eval/cloud_eval.hpp"
#include "mcvio/eval/trajectory_eval.hpp"
#include "mcvio/io/point_cloud_io.hpp"

namespace mcvio::app {

namespace {

struct EvalArgs {
  std::string gt, est, align = "se3", association = "evo", rpe, gt_format, est_format;
  double max_diff = -1;
  bool json = false, no_split = false;
};

nlohmann::json statsJson(const eval::Stats& s) {
  return {{"rmse", s.rmse}, {"mean", s.mean}, {"median", s.median}, {"std", s.std}, {"min", s.min}, {"max", s.max}};
}

std::optional<TrajectoryFormat> formatArg(const std::string& name, const char* option) {
  if (name.empty()) return std::nullopt;
  const auto f = parseTrajectoryFormat(name);
  if (!f) throw Error(option, "unknown format '" + name + "' (tum, euroc, vins, kitti)");
  return f;
}

int runEval(const EvalArgs& a) {
  const auto gf = formatArg(a.gt_format, "--gt-format"), ef = formatArg(a.est_format, "--est-format");
  const TrajectoryFormat gt_fmt = gf ? *gf : detectTrajectoryFormat(a.gt);
  const TrajectoryFormat est_fmt = ef ? *ef : detectTrajectoryFormat(a.est);
  const Trajectory gt = readTrajectory(a.gt, gt_fmt), est = readTrajectory(a.est, est_fmt);
  const auto alignment = eval::parseAlignment(a.align);
  if (!alignment) throw Error("--align", "unknown alignment '" + a.align + "' (se3, sim3, posyaw, none)");
  eval::Association assoc;
  if (gt_fmt == TrajectoryFormat::Kitti || est_fmt == TrajectoryFormat::Kitti) assoc = eval::Association::Index;
  else if (a.association == "evo") assoc = eval::Association::Evo;
  else if (a.association == "tum") assoc = eval::Association::Tum;
  else throw Error("--association", "unknown association '" + a.association + "' (evo, tum)");
  const double max_diff = a.max_diff > 0 ? a.max_diff : (assoc == eval::Association::Tum ? 0.02 : 0.01);
  std::vector<double> deltas;
  std::stringstream ss(a.rpe);
  for (std::string d; std::getline(ss, d, ',');) {
    double v = 0;
    if (!parsesAsNumber(d, v) || !(v > 0)) throw Error("--rpe", "'" + d + "' is not a segment length in metres (positive)");
    deltas.push_back(v);
  }
  // mcvio run marks its estimator's resets in trajectory.tum; each stretch between them is in
  // its own world frame and is aligned on its own unless --no-split.
  const std::vector<Timestamp> resets = a.no_split ? std::vector<Timestamp>{} : eval::readResetMarkers(a.est);
  std::optional<eval::StretchedEval> stretched;
  eval::EvalResult r;
  if (resets.empty()) {
    r = eval::evaluate(gt, est, *alignment, assoc, max_diff, deltas);
  } else {
    stretched = eval::evaluateStretches(gt, est, resets, *alignment, assoc, max_diff, deltas);
    r = stretched->pooled;
  }
  if (a.json) {
    nlohmann::json j;
    j["pairs"] = r.ate.pairs;
    j["alignment"] = eval::alignmentName(r.ate.alignment);
    j["association"] = assoc == eval::Association::Index ? "index" : a.association;
    j["scale"] = r.ate.align.scale;
    j["ate_trans"] = statsJson(r.ate.trans);
    j["ate_rot_deg"] = statsJson(r.ate.rot_deg);
    j["rpe"] = nlohmann::json::array();
    // A segment longer than the trajectory has no pairs: its statistics are null, not zeros.
    for (const auto& p : r.rpe)
      j["rpe"].push_back({{"delta", p.delta},
                          {"pairs", p.pairs},
                          {"trans", p.pairs ? statsJson(p.trans) : nlohmann::json()},
                          {"rot_deg", p.pairs ? statsJson(p.rot_deg) : nlohmann::json()}});
    if (stretched) {
      j["scale"] = nullptr;  // one per stretch
      j["resets"] = resets.size();
      j["skipped_poses"] = stretched->skipped_poses;
      j["stretches"] = nlohmann::json::array();
      for (const auto& st : stretched->stretches)
        j["stretches"].push_back({{"from_s", toSeconds(st.from)}, {"to_s", toSeconds(st.to)}, {"pairs", st.result.ate.pairs},
                                  {"scale", st.result.ate.align.scale}, {"ate_trans", statsJson(st.result.ate.trans)}});
    }
    fmt::print("{}\n", j.dump(2));
    return 0;
  }
  auto line = [](const char* name, const eval::Stats& s, const char* unit) {
    fmt::print("{:<12} rmse {:.6f}  mean {:.6f}  median {:.6f}  std {:.6f}  min {:.6f}  max {:.6f} {}\n", name, s.rmse, s.mean,
               s.median, s.std, s.min, s.max, unit);
  };
  if (stretched) {
    fmt::print("{} reset(s) marked in {}: {} stretch(es) aligned each on its own, their pairs pooled below (--no-split: "
               "one alignment){}\n",
               resets.size(), a.est, stretched->stretches.size(),
               stretched->skipped_poses ? fmt::format("; {} poses in stretches too short to align left out", stretched->skipped_poses)
                                        : "");
    for (const auto& st : stretched->stretches)
      fmt::print("  t={:.3f} .. {:.3f} s: {} pairs, ATE trans rmse {:.6f} m, scale {:.6f}\n", toSeconds(st.from), toSeconds(st.to),
                 st.result.ate.pairs, st.result.ate.trans.rmse, st.result.ate.align.scale);
    fmt::print("pairs {}  alignment {} (per stretch)\n", r.ate.pairs, eval::alignmentName(r.ate.alignment));
  } else {
    fmt::print("pairs {}  alignment {}  scale {:.6f}\n", r.ate.pairs, eval::alignmentName(r.ate.alignment), r.ate.align.scale);
  }
  line("ATE trans", r.ate.trans, "m");
  line("ATE rot", r.ate.rot_deg, "deg");
  for (const auto& p : r.rpe) {
    if (p.pairs == 0) {
      fmt::print("RPE over {} m: no pairs (the associated trajectory is shorter than that)\n", p.delta);
      continue;
    }
    fmt::print("RPE over {} m: {} pairs\n", p.delta, p.pairs);
    line("  trans", p.trans, "m");
    line("  rot", p.rot_deg, "deg");
  }
  return 0;
}

struct CloudArgs {
  std::string map, cloud, gt, est, align = "se3";
  double max_dist = 0.1;
  bool icp = false, json = false;
};

int runEvalCloud(const CloudArgs& a) {
  const PointCloud map = readPly(a.map), cloud = readPly(a.cloud);
  eval::Similarity initial;
  if (!a.gt.empty() || !a.est.empty()) {
    if (a.gt.empty() || a.est.empty()) throw Error("eval-cloud", "--groundtruth and --estimate go together");
    const auto alignment = eval::parseAlignment(a.align);
    if (!alignment) throw Error("--align", "unknown alignment '" + a.align + "' (se3, sim3, posyaw, none)");
    initial = eval::evaluate(readTrajectory(a.gt), readTrajectory(a.est), *alignment, eval::Association::Evo, 0.01, {}).ate.align;
  }
  const auto r = eval::evaluateCloud(map, cloud, initial, a.max_dist, a.icp);
  if (a.json) {
    nlohmann::json j = {{"points", r.points},         {"registered", r.registered},
                        {"registered_share", r.points ? double(r.registered) / r.points : 0.0},
                        {"distance", statsJson(r.distance)}, {"scale", r.transform.scale},
                        {"icp_iterations", r.icp_iterations}, {"point_to_plane", map.normals.size() == map.points.size()},
                        {"map_spacing_m", r.map_spacing_m},   {"search_radius_m", r.search_radius_m}};
    fmt::print("{}\n", j.dump(2));
    return 0;
  }
  fmt::print("{} of {} points registered within {} m ({}), ICP iterations {}\n", r.registered, r.points, a.max_dist,
             map.normals.size() == map.points.size()
                 ? fmt::format("distance to the map surface; map samples {:.3f} m apart, searched to {:.3f} m", r.map_spacing_m,
                               r.search_radius_m)
                 : "distance to the nearest map point",
             r.icp_iterations);
  fmt::print("distance     rmse {:.6f}  mean {:.6f}  median {:.6f}  std {:.6f}  min {:.6f}  max {:.6f} m\n", r.distance.rmse,
             r.distance.mean, r.distance.median, r.distance.std, r.distance.min, r.distance.max);
  return 0;
}

}  // namespace

void addEvalCloudCommand(CLI::App& app, Commands& commands) {
  auto a = std::make_shared<CloudArgs>();
  CLI::App* sub = app.add_subcommand("eval-cloud", "Accuracy of an estimated point cloud against a ground-truth map (PLY)");
  sub->add_option("--map", a->map, "ground-truth map PLY (with normals: point-to-surface distances)")->required();
  sub->add_option("--cloud", a->cloud, "estimated landmarks PLY")->required();
  sub->add_option("--max-dist", a->max_dist, "registration distance [m]")->capture_default_str()->check(positive());
  sub->add_option("--groundtruth", a->gt, "ground-truth trajectory: aligns the cloud with the trajectory alignment");
  sub->add_option("--estimate", a->est, "estimated trajectory (with --groundtruth)");
  sub->add_option("--align", a->align, "trajectory alignment: se3, sim3, posyaw, none")->capture_default_str();
  sub->add_flag("--icp", a->icp, "refine the alignment with ICP");
  sub->add_flag("--json", a->json, "print one JSON object on stdout");
  commands.push_back({sub, [a] { return runEvalCloud(*a); }});
}

void addEvalCommand(CLI::App& app, Commands& commands) {
  auto a = std::make_shared<EvalArgs>();
  CLI::App* sub = app.add_subcommand("eval", "ATE and RPE of a trajectory against ground truth (evo / TUM conventions)");
  sub->add_option("--groundtruth", a->gt, "ground truth: TUM, EuRoC CSV, VINS vio.csv or KITTI")->required();
  sub->add_option("--estimate", a->est, "estimate, same formats")->required();
  sub->add_option("--align", a->align, "se3, sim3, posyaw or none")->capture_default_str();
  sub->add_option("--association", a->association, "evo (nearest within 0.01 s) or tum (greedy unique within 0.02 s)")
      ->capture_default_str();
  sub->add_option("--max-diff", a->max_diff, "association tolerance in seconds (default 0.01 evo, 0.02 tum)")->check(positive());
  sub->add_option("--rpe", a->rpe, "RPE segment lengths in metres, e.g. 10,20,30");
  sub->add_option("--gt-format", a->gt_format, "override the detected format: tum, euroc, vins, kitti");
  sub->add_option("--est-format", a->est_format, "override the detected format");
  sub->add_flag("--no-split", a->no_split,
                "one alignment for the whole estimate, even across the resets mcvio run marks in trajectory.tum");
  sub->add_flag("--json", a->json, "print one JSON object on stdout");
  commands.push_back({sub, [a] { return runEval(*a); }});
}

}  // namespace mcvio::app
