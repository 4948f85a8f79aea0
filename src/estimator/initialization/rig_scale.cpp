#include "mcvio/estimator/initialization/rig_scale.hpp"

#include <Eigen/Cholesky>
#include <Eigen/Eigenvalues>
#include <algorithm>
#include <cmath>

namespace mcvio {

namespace {

// One observation of a point: its ray direction w in the SfM frame from the camera at
// λ c + d.
struct Ray {
  Vec3 w, c, d;
};

struct Track {
  std::vector<Ray> rays;
  double sigma_rad = 1e-3;
  bool used = true;
};

// The point closest to the rays (camera positions at λ) in angle: linear least squares on
// P (X - p) = 0, reweighted twice by 1 / range^2 so that near and far rays count by angle.
// Returns the sum of squared angular residuals in units of sigma (per ray through `cost`),
// infinite when the point falls behind a camera.
double trackCost(const Track& t, double lambda, double cauchy) {
  std::vector<double> w2(t.rays.size(), 1.0);
  Vec3 X = Vec3::Zero();
  for (int it = 0; it < 3; ++it) {
    Mat3 H = Mat3::Zero();
    Vec3 g = Vec3::Zero();
    for (std::size_t i = 0; i < t.rays.size(); ++i) {
      const Ray& r = t.rays[i];
      const Mat3 P = Mat3::Identity() - r.w * r.w.transpose();
      H += w2[i] * P;
      g += w2[i] * P * (lambda * r.c + r.d);
    }
    X = H.ldlt().solve(g);
    for (std::size_t i = 0; i < t.rays.size(); ++i) {
      const double rho = std::max((X - lambda * t.rays[i].c - t.rays[i].d).norm(), 1e-9);
      w2[i] = 1.0 / (rho * rho);
    }
  }
  double cost = 0;
  for (const auto& r : t.rays) {
    const Vec3 v = X - lambda * r.c - r.d;
    const double along = r.w.dot(v);
    if (!(along > 0)) return std::numeric_limits<double>::infinity();
    const double s = (v - r.w * along).squaredNorm() / v.squaredNorm() / (t.sigma_rad * t.sigma_rad);
    cost += cauchy > 0 ? cauchy * cauchy * std::log1p(s / (cauchy * cauchy)) : s;
  }
  return cost;
}

// Sum over the used tracks; a track behind a camera at this λ costs what its rays would at
// 5 sigma each in the robust pass, and the whole λ is ruled out in the final one.
double profileCost(const std::vector<Track>& tracks, double lambda, double cauchy) {
  double sum = 0;
  for (const auto& t : tracks) {
    if (!t.used) continue;
    const double c = trackCost(t, lambda, cauchy);
    if (std::isfinite(c)) sum += c;
    else if (cauchy > 0) sum += static_cast<double>(t.rays.size()) * cauchy * cauchy * std::log1p(25.0 / (cauchy * cauchy));
    else return std::numeric_limits<double>::infinity();
  }
  return sum;
}

// Golden-section minimum of f over log λ in [lo, hi].
template <class F>
double goldenLog(F&& f, double lo, double hi, int iterations) {
  const double phi = 0.5 * (std::sqrt(5.0) - 1.0);
  double a = std::log(lo), b = std::log(hi);
  double x1 = b - phi * (b - a), x2 = a + phi * (b - a);
  double f1 = f(std::exp(x1)), f2 = f(std::exp(x2));
  for (int i = 0; i < iterations; ++i) {
    if (f1 < f2) {
      b = x2, x2 = x1, f2 = f1;
      x1 = b - phi * (b - a), f1 = f(std::exp(x1));
    } else {
      a = x1, x1 = x2, f1 = f2;
      x2 = a + phi * (b - a), f2 = f(std::exp(x2));
    }
  }
  return std::exp(0.5 * (a + b));
}

}  // namespace

std::optional<RigScale> rigScale(const std::vector<Vec3>& c, const std::vector<Mat3>& R_body, const Vec3& p_bc,
                                 const std::vector<RigScaleCamera>& cameras, double guess) {
  const std::size_t n = c.size();
  if (n < 2 || R_body.size() != n) return std::nullopt;
  // Rays per point; points seen from too narrow a spread of directions (< ~1 degree) hold
  // no depth and are left out.
  constexpr double kMinSpread = 1.5e-4;  // smallest eigenvalue of sum(P): ~ (1 - cos 1 deg)
  std::vector<Track> tracks;
  for (const auto& cam : cameras) {
    if (cam.bearings.size() != n) return std::nullopt;
    std::unordered_map<std::uint64_t, std::size_t> index;
    for (std::size_t k = 0; k < n; ++k)
      for (const auto& [id, b] : cam.bearings[k]) {
        auto [it, fresh] = index.try_emplace(id, tracks.size());
        if (fresh) tracks.push_back({{}, cam.sigma_rad, true});
        const Mat3 R_wc = R_body[k] * cam.T_body_cam.R();
        tracks[it->second].rays.push_back({(R_wc * b).normalized(), c[k], R_body[k] * (cam.T_body_cam.p() - p_bc)});
      }
  }
  int usable = 0;
  for (auto& t : tracks) {
    if (t.rays.size() < 2) {
      t.used = false;
      continue;
    }
    Mat3 H = Mat3::Zero();
    for (const auto& r : t.rays) H += Mat3::Identity() - r.w * r.w.transpose();
    t.used = Eigen::SelfAdjointEigenSolver<Mat3>(H).eigenvalues()[0] >= kMinSpread;
    usable += t.used;
  }
  if (usable < 8) return std::nullopt;

  // 1. Robust (Cauchy, 3 sigma) profile over a wide range of λ: coarse grid on log λ around
  //    the guess (or the SfM's unit), then golden section between the best point's
  //    neighbours. Points are re-triangulated at every λ, so the profile's curvature is the
  //    information on λ with the points eliminated.
  constexpr double kCauchy = 3.0;
  const double centre = guess > 0 ? guess : 1.0;
  constexpr int kGrid = 25;  // 1e-3 .. 1e3 times the centre, 4 per decade
  double best_f = std::numeric_limits<double>::infinity();
  int best_i = 0;
  std::vector<double> grid(kGrid);
  for (int i = 0; i < kGrid; ++i) {
    grid[i] = centre * std::pow(10.0, -3.0 + 6.0 * i / (kGrid - 1));
    const double f = profileCost(tracks, grid[i], kCauchy);
    if (f < best_f) best_f = f, best_i = i;
  }
  if (!std::isfinite(best_f)) return std::nullopt;
  const double lo = grid[std::max(0, best_i - 1)], hi = grid[std::min(kGrid - 1, best_i + 1)];
  double lambda = goldenLog([&](double l) { return profileCost(tracks, l, kCauchy); }, lo, hi, 20);

  // 2. Inliers at that λ: points whose rays all agree within 5 sigma.
  for (auto& t : tracks) {
    if (!t.used) continue;
    const double cost = trackCost(t, lambda, 0.0);
    t.used = std::isfinite(cost) && cost <= 25.0 * static_cast<double>(t.rays.size()) * 0.2 + 9.0;
  }
  RigScale out;
  int obs = 0;
  for (const auto& t : tracks)
    if (t.used) ++out.features, obs += static_cast<int>(t.rays.size());
  if (out.features < 8) return std::nullopt;

  // 3. Plain least squares on the inliers, refined near the robust λ; the standard deviation
  //    from the curvature of the profile (chi^2 rises by 1 at one sigma), scaled up by the
  //    residuals when they exceed the nominal noise.
  const auto f = [&](double l) { return profileCost(tracks, l, 0.0); };
  lambda = goldenLog(f, lambda / 1.3, lambda * 1.3, 20);
  const double f0 = f(lambda);
  const double h = 0.01 * lambda;
  const double fp = f(lambda + h), fm = f(lambda - h);
  const double curvature = (fp - 2 * f0 + fm) / (h * h);
  if (!std::isfinite(f0) || !std::isfinite(curvature)) return std::nullopt;
  const int dof = 2 * obs - 3 * out.features - 1;
  const double var = dof > 0 ? std::max(1.0, f0 / dof) : 1.0;
  out.scale = lambda;
  out.sigma = curvature > 0 ? std::sqrt(2.0 * var / curvature) : std::numeric_limits<double>::infinity();
  out.observations = obs;
  return out;
}

}  // namespace mcvio
