#include "mcvio/sim/spline.hpp"

#include <Eigen/Sparse>
#include <algorithm>

#include "mcvio/core/error.hpp"

namespace mcvio::sim {

PoseSpline::PoseSpline(Timestamp t0, Duration dt, std::vector<Pose> control) : t0_(t0), dt_(dt), control_(std::move(control)) {
  if (control_.size() < 4) throw Error("PoseSpline", "needs at least 4 control poses");
  if (dt_ <= 0) throw Error("PoseSpline", "knot spacing must be positive");
  // Keep neighbouring quaternions in one hemisphere so relative logs stay short.
  for (std::size_t i = 1; i < control_.size(); ++i) {
    const Quat& a = control_[i - 1].q();
    Quat b = control_[i].q();
    if (a.dot(b) < 0) control_[i] = Pose(Quat(-b.w(), -b.x(), -b.y(), -b.z()), control_[i].p());
  }
}

namespace {

// Cumulative basis of the uniform cubic B-spline and its first two derivatives in u.
struct Basis {
  double b[4], db[4], ddb[4];
  explicit Basis(double u) {
    const double u2 = u * u, u3 = u2 * u;
    b[0] = 1.0;
    b[1] = (u3 - 3 * u2 + 3 * u + 5) / 6.0;
    b[2] = (-2 * u3 + 3 * u2 + 3 * u + 1) / 6.0;
    b[3] = u3 / 6.0;
    db[0] = 0.0;
    db[1] = (3 * u2 - 6 * u + 3) / 6.0;
    db[2] = (-6 * u2 + 6 * u + 3) / 6.0;
    db[3] = 3 * u2 / 6.0;
    ddb[0] = 0.0;
    ddb[1] = (6 * u - 6) / 6.0;
    ddb[2] = (-12 * u + 6) / 6.0;
    ddb[3] = u;
  }
};

// Ordinary (non-cumulative) basis weights, for the least-squares fit.
void weights(double u, double w[4]) {
  const double u2 = u * u, u3 = u2 * u;
  w[0] = (1 - u) * (1 - u) * (1 - u) / 6.0;
  w[1] = (3 * u3 - 6 * u2 + 4) / 6.0;
  w[2] = (-3 * u3 + 3 * u2 + 3 * u + 1) / 6.0;
  w[3] = u3 / 6.0;
}

}  // namespace

SplineState PoseSpline::evaluate(Timestamp t) const {
  t = std::clamp(t, startTime(), endTime());
  const Duration rel = t - t0_;
  const std::size_t i = static_cast<std::size_t>(rel / dt_);  // segment [t_i, t_i+1) uses controls i-1..i+2
  const double u = static_cast<double>(rel - static_cast<Duration>(i) * dt_) / static_cast<double>(dt_);
  const double inv_dt = 1.0 / toSeconds(dt_);
  const Basis B(u);

  SplineState s;
  Vec3 p = control_[i - 1].p(), v = Vec3::Zero(), a = Vec3::Zero();
  Mat3 R = control_[i - 1].R();
  Vec3 omega = Vec3::Zero();
  for (int j = 1; j <= 3; ++j) {
    const Vec3 dp = control_[i - 1 + j].p() - control_[i - 2 + j].p();
    p += B.b[j] * dp;
    v += B.db[j] * inv_dt * dp;
    a += B.ddb[j] * inv_dt * inv_dt * dp;
    const Vec3 d = so3::log(control_[i - 2 + j].q().conjugate() * control_[i - 1 + j].q());
    const Mat3 A = so3::exp(B.b[j] * d);
    R = R * A;
    omega = A.transpose() * omega + B.db[j] * inv_dt * d;
  }
  s.T_world_body = Pose(R, p);
  s.v_world = v;
  s.a_world = a;
  s.omega_body = omega;
  return s;
}

PoseSpline PoseSpline::fit(const std::vector<std::pair<Timestamp, Pose>>& samples, Duration knot_dt) {
  if (samples.size() < 2) throw Error("PoseSpline::fit", "needs at least 2 samples");
  const Timestamp first = samples.front().first, last = samples.back().first;
  // Controls from one knot before the first sample to two after the last.
  const Timestamp t0 = first - knot_dt;
  const std::size_t n = static_cast<std::size_t>((last - t0) / knot_dt) + 3;
  if (n < 5) throw Error("PoseSpline::fit", "samples span too few knots");

  // Position: minimise sum |p(t_s) - p_s|^2 + lambda sum |second difference of controls|^2.
  std::vector<Eigen::Triplet<double>> trip;
  Eigen::MatrixXd rhs = Eigen::MatrixXd::Zero(static_cast<Eigen::Index>(samples.size() + n), 3);
  Eigen::Index row = 0;
  for (const auto& [t, pose] : samples) {
    const Duration rel = t - t0;
    std::size_t i = static_cast<std::size_t>(rel / knot_dt);
    i = std::clamp<std::size_t>(i, 1, n - 3);
    const double u = static_cast<double>(rel - static_cast<Duration>(i) * knot_dt) / static_cast<double>(knot_dt);
    double w[4];
    weights(u, w);
    for (int k = 0; k < 4; ++k) trip.emplace_back(row, static_cast<Eigen::Index>(i - 1 + k), w[k]);
    rhs.row(row) = pose.p().transpose();
    ++row;
  }
  const double lambda = 1e-3;
  for (std::size_t k = 1; k + 1 < n; ++k) {
    trip.emplace_back(row, static_cast<Eigen::Index>(k - 1), lambda);
    trip.emplace_back(row, static_cast<Eigen::Index>(k), -2 * lambda);
    trip.emplace_back(row, static_cast<Eigen::Index>(k + 1), lambda);
    ++row;
  }
  Eigen::SparseMatrix<double> A(row, static_cast<Eigen::Index>(n));
  A.setFromTriplets(trip.begin(), trip.end());
  const Eigen::SparseMatrix<double> AtA = A.transpose() * A;
  Eigen::SimplicialLDLT<Eigen::SparseMatrix<double>> solver(AtA);
  if (solver.info() != Eigen::Success) throw Error("PoseSpline::fit", "least-squares system is singular");
  const Eigen::MatrixXd P = solver.solve(A.transpose() * rhs.topRows(row));

  // Orientation: the samples' rotation at each knot time (slerp between neighbours).
  std::vector<Pose> control(n);
  std::size_t s = 0;
  for (std::size_t k = 0; k < n; ++k) {
    const Timestamp tk = t0 + static_cast<Timestamp>(k) * knot_dt;
    while (s + 1 < samples.size() && samples[s + 1].first <= tk) ++s;
    Quat q;
    if (tk <= samples.front().first) {
      q = samples.front().second.q();
    } else if (s + 1 >= samples.size()) {
      q = samples.back().second.q();
    } else {
      const double f = static_cast<double>(tk - samples[s].first) / static_cast<double>(samples[s + 1].first - samples[s].first);
      q = samples[s].second.q().slerp(f, samples[s + 1].second.q());
    }
    control[k] = Pose(q, P.row(static_cast<Eigen::Index>(k)).transpose());
  }
  return PoseSpline(t0, knot_dt, std::move(control));
}

}  // namespace mcvio::sim
