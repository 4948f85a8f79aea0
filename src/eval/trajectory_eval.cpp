#include "mcvio/eval/trajectory_eval.hpp"

#include <Eigen/SVD>
#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <fstream>
#include <iterator>
#include <string_view>
#include <tuple>
#include <map>

#include "mcvio/core/error.hpp"
#include "mcvio/io/csv.hpp"

namespace mcvio::eval {

std::optional<Alignment> parseAlignment(const std::string& s) {
  if (s == "none") return Alignment::None;
  if (s == "se3") return Alignment::SE3;
  if (s == "sim3") return Alignment::Sim3;
  if (s == "posyaw") return Alignment::PosYaw;
  return std::nullopt;
}

std::string alignmentName(Alignment a) {
  switch (a) {
    case Alignment::None: return "none";
    case Alignment::SE3: return "se3";
    case Alignment::Sim3: return "sim3";
    case Alignment::PosYaw: return "posyaw";
  }
  return "?";
}

Stats computeStats(std::vector<double> v) {
  Stats s;
  s.count = v.size();
  if (v.empty()) return s;
  double sum = 0, sq = 0;
  for (double x : v) sum += x, sq += x * x;
  const double n = static_cast<double>(v.size());
  s.mean = sum / n;
  s.rmse = std::sqrt(sq / n);
  double var = 0;
  for (double x : v) var += (x - s.mean) * (x - s.mean);
  s.std = std::sqrt(var / n);
  std::sort(v.begin(), v.end());
  s.min = v.front();
  s.max = v.back();
  const std::size_t m = v.size() / 2;
  s.median = v.size() % 2 ? v[m] : 0.5 * (v[m - 1] + v[m]);
  return s;
}

std::vector<std::pair<std::size_t, std::size_t>> associate(const Trajectory& gt, const Trajectory& est, Association mode,
                                                           double max_diff_s) {
  std::vector<std::pair<std::size_t, std::size_t>> out;
  if (mode == Association::Index) {
    for (std::size_t i = 0; i < std::min(gt.size(), est.size()); ++i) out.emplace_back(i, i);
    return out;
  }
  const Duration max_diff = fromSeconds(max_diff_s);
  if (mode == Association::Evo) {
    const bool est_shorter = est.size() <= gt.size();
    const Trajectory& shorter = est_shorter ? est : gt;
    const Trajectory& longer = est_shorter ? gt : est;
    for (std::size_t i = 0; i < shorter.size(); ++i) {
      const Timestamp t = shorter[i].t;
      // Nearest stamp of the (sorted) longer trajectory; the first on ties, as argmin.
      auto it = std::lower_bound(longer.begin(), longer.end(), t, [](const StampedPose& s, Timestamp x) { return s.t < x; });
      std::size_t best = longer.size();
      Duration best_d = 0;
      auto consider = [&](std::size_t k) {
        const Duration d = std::llabs(longer[k].t - t);
        if (best == longer.size() || d < best_d || (d == best_d && k < best)) best = k, best_d = d;
      };
      if (it != longer.end()) {
        // The first of a run of equal stamps.
        std::size_t k = static_cast<std::size_t>(it - longer.begin());
        consider(k);
      }
      if (it != longer.begin()) {
        std::size_t k = static_cast<std::size_t>(it - longer.begin()) - 1;
        while (k > 0 && longer[k - 1].t == longer[k].t) --k;
        consider(k);
      }
      if (best < longer.size() && best_d <= max_diff) out.emplace_back(est_shorter ? best : i, est_shorter ? i : best);
    }
    return out;
  }
  // TUM: dictionaries keyed by stamp (a repeated stamp keeps its last row), and differences
  // taken between the stamps as doubles, as associate.py does: the greedy order of nearly
  // equal differences, and so which pairs are made, depends on that rounding.
  auto asDouble = [](Timestamp t) { return std::strtod(formatSeconds(t).c_str(), nullptr); };
  std::map<Timestamp, std::size_t> g, e;
  for (std::size_t i = 0; i < gt.size(); ++i) g[gt[i].t] = i;
  for (std::size_t i = 0; i < est.size(); ++i) e[est[i].t] = i;
  struct Cand {
    double d, a, b;
    Timestamp ta, tb;
  };
  std::vector<Cand> cands;
  for (const auto& [ta, ia] : g) {
    const double a = asDouble(ta);
    for (auto it = e.lower_bound(ta - 2 * max_diff); it != e.end() && it->first < ta + 2 * max_diff; ++it) {
      const double b = asDouble(it->first);
      const double d = std::abs(a - b);
      if (d < max_diff_s) cands.push_back({d, a, b, ta, it->first});
    }
  }
  std::sort(cands.begin(), cands.end(), [](const Cand& x, const Cand& y) {
    return std::tie(x.d, x.a, x.b) < std::tie(y.d, y.a, y.b);
  });
  std::map<Timestamp, bool> used_a, used_b;
  std::vector<std::pair<Timestamp, Timestamp>> matches;
  for (const auto& c : cands) {
    if (used_a[c.ta] || used_b[c.tb]) continue;
    used_a[c.ta] = used_b[c.tb] = true;
    matches.emplace_back(c.ta, c.tb);
  }
  std::sort(matches.begin(), matches.end());
  for (const auto& [a, b] : matches) out.emplace_back(g[a], e[b]);
  return out;
}

namespace {
Vec3 centroid(const std::vector<Vec3>& v) {
  Vec3 m = Vec3::Zero();
  for (const auto& p : v) m += p;
  return m / static_cast<double>(v.size());
}
}  // namespace

Similarity umeyama(const std::vector<Vec3>& src, const std::vector<Vec3>& dst, bool with_scale) {
  if (src.size() != dst.size() || src.size() < 3) throw Error("alignment", "needs at least 3 associated pairs");
  const double n = static_cast<double>(src.size());
  const Vec3 ms = centroid(src), md = centroid(dst);
  Mat3 C = Mat3::Zero();
  double var_s = 0;
  for (std::size_t i = 0; i < src.size(); ++i) {
    C += (dst[i] - md) * (src[i] - ms).transpose();
    var_s += (src[i] - ms).squaredNorm();
  }
  C /= n;
  var_s /= n;
  Eigen::JacobiSVD<Mat3> svd(C, Eigen::ComputeFullU | Eigen::ComputeFullV);
  Mat3 S = Mat3::Identity();
  if (svd.matrixU().determinant() * svd.matrixV().determinant() < 0) S(2, 2) = -1;
  const Mat3 R = svd.matrixU() * S * svd.matrixV().transpose();
  Similarity out;
  out.scale = with_scale ? (svd.singularValues().asDiagonal() * S).trace() / var_s : 1.0;
  out.T = Pose(R, md - out.scale * R * ms);
  return out;
}

Similarity alignPosYaw(const std::vector<Vec3>& src, const std::vector<Vec3>& dst) {
  if (src.size() != dst.size() || src.size() < 2) throw Error("alignment", "needs at least 2 associated pairs");
  const Vec3 ms = centroid(src), md = centroid(dst);
  double a = 0, b = 0;  // yaw maximising sum of (R_z src_c) . dst_c
  for (std::size_t i = 0; i < src.size(); ++i) {
    const Vec3 s = src[i] - ms, d = dst[i] - md;
    a += s.x() * d.x() + s.y() * d.y();
    b += s.x() * d.y() - s.y() * d.x();
  }
  const double yaw = std::atan2(b, a);
  const Mat3 R = Eigen::AngleAxisd(yaw, Vec3::UnitZ()).toRotationMatrix();
  Similarity out;
  out.T = Pose(R, md - R * ms);
  return out;
}

EvalResult evaluate(const Trajectory& gt, const Trajectory& est, Alignment alignment, Association association,
                    double max_diff_s, const std::vector<double>& rpe_deltas) {
  const auto pairs = associate(gt, est, association, max_diff_s);
  if (pairs.size() < 3)
    throw Error("eval", "only " + std::to_string(pairs.size()) + " associated poses (check the time bases and --max-diff)");
  std::vector<Vec3> src, dst;
  for (const auto& [g, e] : pairs) {
    dst.push_back(gt[g].pose.p());
    src.push_back(est[e].pose.p());
  }
  EvalResult r;
  r.ate.pairs = pairs.size();
  r.ate.alignment = alignment;
  switch (alignment) {
    case Alignment::None: break;
    case Alignment::SE3: r.ate.align = umeyama(src, dst, false); break;
    case Alignment::Sim3: r.ate.align = umeyama(src, dst, true); break;
    case Alignment::PosYaw: r.ate.align = alignPosYaw(src, dst); break;
  }
  std::vector<double> et, er;
  const Quat qa = r.ate.align.T.q();
  for (std::size_t k = 0; k < pairs.size(); ++k) {
    et.push_back((r.ate.align.apply(src[k]) - dst[k]).norm());
    er.push_back(quat::angularDistance(gt[pairs[k].first].pose.q(), qa * est[pairs[k].second].pose.q()) * 180.0 / M_PI);
  }
  r.ate.trans = computeStats(et);
  r.ate.rot_deg = computeStats(er);
  r.ate.trans_errors = std::move(et);
  r.ate.rot_errors_deg = std::move(er);

  // RPE over the associated poses, segments chosen along the estimate's path (evo).
  for (double delta : rpe_deltas) {
    RpeResult rp;
    rp.delta = delta;
    std::vector<std::size_t> ids;
    double path = 0;
    for (std::size_t k = 0; k < pairs.size(); ++k) {
      if (k > 0) path += (est[pairs[k].second].pose.p() - est[pairs[k - 1].second].pose.p()).norm();
      if (path >= delta) {
        ids.push_back(k);
        path = 0;
      }
    }
    std::vector<double> t, rot;
    for (std::size_t m = 0; m + 1 < ids.size(); ++m) {
      const Pose& Qi = gt[pairs[ids[m]].first].pose;
      const Pose& Qj = gt[pairs[ids[m + 1]].first].pose;
      const Pose& Pi = est[pairs[ids[m]].second].pose;
      const Pose& Pj = est[pairs[ids[m + 1]].second].pose;
      const Pose E = (Qi.inverse() * Qj).inverse() * (Pi.inverse() * Pj);
      t.push_back(E.p().norm());
      rot.push_back(so3::log(E.q()).norm() * 180.0 / M_PI);
    }
    rp.pairs = t.size();
    rp.trans = computeStats(t);
    rp.rot_deg = computeStats(rot);
    rp.trans_errors = std::move(t);
    rp.rot_errors_deg = std::move(rot);
    r.rpe.push_back(std::move(rp));
  }
  return r;
}

const Stretch* stretchAt(const std::vector<Stretch>& stretches, Timestamp t) {
  for (const auto& st : stretches)
    if (t >= st.frame_from && t < st.frame_to) return &st;
  return nullptr;
}

StretchedEval evaluateStretches(const Trajectory& gt, const Trajectory& est, const std::vector<Timestamp>& splits,
                                Alignment alignment, Association association, double max_diff_s,
                                const std::vector<double>& rpe_deltas) {
  std::vector<Trajectory> parts(1);
  std::size_t next = 0;
  for (const auto& p : est) {
    bool cut = false;
    while (next < splits.size() && p.t >= splits[next]) ++next, cut = true;
    if (cut && !parts.back().empty()) parts.emplace_back();
    parts.back().push_back(p);
  }
  StretchedEval out;
  EvalResult& all = out.pooled;
  all.ate.alignment = alignment;
  all.rpe.resize(rpe_deltas.size());
  auto append = [](std::vector<double>& to, const std::vector<double>& from) { to.insert(to.end(), from.begin(), from.end()); };
  for (const auto& part : parts) {
    EvalResult r;
    try {
      r = evaluate(gt, part, alignment, association, max_diff_s, rpe_deltas);
    } catch (const Error&) {  // fewer than 3 associated poses: nothing to align
      out.skipped_poses += part.size();
      continue;
    }
    append(all.ate.trans_errors, r.ate.trans_errors);
    append(all.ate.rot_errors_deg, r.ate.rot_errors_deg);
    for (std::size_t k = 0; k < rpe_deltas.size(); ++k) {
      append(all.rpe[k].trans_errors, r.rpe[k].trans_errors);
      append(all.rpe[k].rot_errors_deg, r.rpe[k].rot_errors_deg);
    }
    Stretch st;
    st.from = part.front().t;
    st.to = part.back().t;
    // The splits around it (a pose at or after a split is past it).
    const auto after = std::upper_bound(splits.begin(), splits.end(), part.back().t);
    if (after != splits.end()) st.frame_to = *after;
    const auto before = std::upper_bound(splits.begin(), splits.end(), part.front().t);
    if (before != splits.begin()) st.frame_from = *std::prev(before);
    st.result = std::move(r);
    out.stretches.push_back(std::move(st));
  }
  if (out.stretches.empty())
    throw Error("eval", "no stretch between resets has 3 associated poses (check the time bases and --max-diff)");
  all.ate.pairs = all.ate.trans_errors.size();
  all.ate.trans = computeStats(all.ate.trans_errors);
  all.ate.rot_deg = computeStats(all.ate.rot_errors_deg);
  for (std::size_t k = 0; k < rpe_deltas.size(); ++k) {
    RpeResult& rp = all.rpe[k];
    rp.delta = rpe_deltas[k];
    rp.pairs = rp.trans_errors.size();
    rp.trans = computeStats(rp.trans_errors);
    rp.rot_deg = computeStats(rp.rot_errors_deg);
  }
  return out;
}

std::vector<Timestamp> readResetMarkers(const std::filesystem::path& path) {
  std::ifstream in(path);
  std::vector<Timestamp> out;
  static constexpr std::string_view kMarker = "# reset at t=";
  for (std::string line; std::getline(in, line);) {
    if (line.compare(0, kMarker.size(), kMarker) != 0) continue;
    const std::string_view rest = std::string_view(line).substr(kMarker.size());
    // Seconds as mcvio writes them, read exactly (as the trajectory's own stamps are).
    const auto t = decimalSecondsAsNanos(rest.substr(0, rest.find_first_not_of("0123456789.")));
    if (!t) throw Error(path.string(), "unreadable reset marker: '" + line + "'");
    out.push_back(*t);
  }
  std::sort(out.begin(), out.end());
  return out;
}

}  // namespace mcvio::eval
