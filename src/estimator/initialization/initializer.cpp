#include "mcvio/estimator/initialization/initializer.hpp"

#include <ceres/ceres.h>
#include <ceres/rotation.h>
#include <fmt/format.h>
#include <spdlog/spdlog.h>

#include <Eigen/Eigenvalues>
#include <Eigen/QR>
#include <algorithm>
#include <map>
#include <memory>
#include <unordered_map>

#include "mcvio/estimator/factors.hpp"
#include "mcvio/estimator/feature_manager.hpp"
#include "mcvio/estimator/initialization/five_point.hpp"
#include "mcvio/estimator/initialization/ground_scale.hpp"
#include "mcvio/estimator/initialization/rig_scale.hpp"
#include "mcvio/imu/imu_interval.hpp"
#include "mcvio/imu/preintegration.hpp"

namespace mcvio {

namespace {

using Bearings = std::unordered_map<std::uint64_t, Vec3>;

Bearings bearingsOf(const FrontendFrame& f, int camera) {
  Bearings out;
  for (const auto& cf : f.cameras)
    if (cf.camera == camera)
      for (const auto& ft : cf.features) out[ft.id] = ft.bearing;
  return out;
}

// The angle between a world-point's direction in a camera and its observed bearing.
struct PointBearingResidual {
  Vec3 b;
  Eigen::Matrix<double, 3, 2> B;
  double w = 1.0;
  template <typename T>
  bool operator()(const T* pose, const T* point, T* r) const {
    using V3 = Eigen::Matrix<T, 3, 1>;
    const Eigen::Map<const V3> p(pose), X(point);
    const Eigen::Map<const Eigen::Quaternion<T>> q(pose + 3);
    const V3 x = q.conjugate() * (X - p);
    const V3 d = x / x.norm() - b.cast<T>();
    const Eigen::Matrix<T, 2, 1> e = B.transpose().cast<T>() * d;
    r[0] = T(w) * e[0];
    r[1] = T(w) * e[1];
    return true;
  }
  static ceres::CostFunction* create(const Vec3& b, double weight = 1.0) {
    return new ceres::AutoDiffCostFunction<PointBearingResidual, 2, 7, 3>(
        new PointBearingResidual{b, BearingFactor::tangentBasis(b), weight});
  }
};

// The gyro's relative rotation between two window frames (camera poses, fixed camera
// rotation in the body) with the gyroscope bias as a variable, whitened by the
// preintegrated rotation covariance: rotations in the SfM come out as good as the gyro's.
struct GyroRotationResidual {
  Quat dq, q_bc;
  Mat3 J_bg;
  Vec3 bg0;
  Mat3 sqrt_info;
  template <typename T>
  bool operator()(const T* pose_i, const T* pose_j, const T* bg, T* r) const {
    using Q = Eigen::Quaternion<T>;
    using V3 = Eigen::Matrix<T, 3, 1>;
    const Eigen::Map<const Q> qi(pose_i + 3), qj(pose_j + 3);
    const Q qbi = qi * q_bc.conjugate().cast<T>(), qbj = qj * q_bc.conjugate().cast<T>();
    const V3 phi = J_bg.cast<T>() * (Eigen::Map<const V3>(bg) - bg0.cast<T>());
    T c[4];
    ceres::AngleAxisToQuaternion(phi.data(), c);
    const Q corrected = dq.cast<T>() * Q(c[0], c[1], c[2], c[3]);
    const Q e = corrected.conjugate() * (qbi.conjugate() * qbj);
    const T qe[4] = {e.w(), e.x(), e.y(), e.z()};
    T aa[3];
    ceres::QuaternionToAngleAxis(qe, aa);
    const V3 res = sqrt_info.cast<T>() * V3(aa[0], aa[1], aa[2]);
    r[0] = res[0];
    r[1] = res[1];
    r[2] = res[2];
    return true;
  }
};

// A body rotation between two window frames measured by another camera (its own
// five-point relative rotation through its extrinsic): eq. 2's subordinate-camera terms,
// as factors on the principal camera's poses.
struct RelativeRotationResidual {
  Quat q_rel_body, q_bc;
  double weight;
  template <typename T>
  bool operator()(const T* pose_i, const T* pose_j, T* r) const {
    using Q = Eigen::Quaternion<T>;
    const Eigen::Map<const Q> qi(pose_i + 3), qj(pose_j + 3);
    const Q qbi = qi * q_bc.conjugate().cast<T>(), qbj = qj * q_bc.conjugate().cast<T>();
    const Q e = q_rel_body.conjugate().cast<T>() * (qbi.conjugate() * qbj);
    const T qe[4] = {e.w(), e.x(), e.y(), e.z()};
    T aa[3];
    ceres::QuaternionToAngleAxis(qe, aa);
    for (int k = 0; k < 3; ++k) r[k] = T(weight) * aa[k];
    return true;
  }
};

// Holds the distance of a camera from the origin at 1 (the SfM's scale gauge).
struct UnitDistanceResidual {
  template <typename T>
  bool operator()(const T* pose, T* r) const {
    r[0] = T(100.0) * (Eigen::Map<const Eigen::Matrix<T, 3, 1>>(pose).norm() - T(1.0));
    return true;
  }
};

using PoseArray = std::array<double, 7>;
PoseArray toArray(const Pose& T) { return {T.p().x(), T.p().y(), T.p().z(), T.q().x(), T.q().y(), T.q().z(), T.q().w()}; }
Pose fromArray(const PoseArray& a) { return Pose(Quat(a[6], a[3], a[4], a[5]).normalized(), Vec3(a[0], a[1], a[2])); }

// Camera pose from known points by nonlinear least squares, from an initial guess.
std::optional<Pose> solvePnP(const std::vector<Vec3>& X, const std::vector<Vec3>& b, const Pose& guess, double max_err) {
  if (X.size() < 10) {
    spdlog::debug("PnP: only {} known points", X.size());
    return std::nullopt;
  }
  PoseArray p = toArray(guess);
  ceres::Problem problem;
  problem.AddParameterBlock(p.data(), 7, makePoseManifold());
  std::vector<std::array<double, 3>> pts(X.size());
  for (std::size_t i = 0; i < X.size(); ++i) {
    pts[i] = {X[i].x(), X[i].y(), X[i].z()};
    problem.AddResidualBlock(PointBearingResidual::create(b[i]), new ceres::CauchyLoss(max_err), p.data(), pts[i].data());
    problem.SetParameterBlockConstant(pts[i].data());
  }
  ceres::Solver::Options so;
  so.linear_solver_type = ceres::DENSE_QR;
  so.max_num_iterations = 20;
  so.logging_type = ceres::SILENT;
  ceres::Solver::Summary sum;
  ceres::Solve(so, &problem, &sum);
  const Pose T = fromArray(p);
  int good = 0;
  for (std::size_t i = 0; i < X.size(); ++i) {
    const Vec3 x = T.inverse() * X[i];
    good += x.norm() > 1e-6 && (x.normalized() - b[i]).norm() < 3 * max_err;
  }
  if (good < static_cast<int>(0.6 * X.size()) || good < 8) {
    spdlog::debug("PnP: {} of {} points consistent", good, X.size());
    return std::nullopt;
  }
  return T;
}

// Two independent measurements of the scale as one: the information-weighted mean.
std::optional<ScalePrior> fuseScales(const std::optional<ScalePrior>& a, const ScalePrior& b) {
  if (!(b.sigma > 0)) return a;
  if (!a || !(a->sigma > 0)) return b;
  const double wa = 1 / (a->sigma * a->sigma), wb = 1 / (b.sigma * b.sigma);
  return ScalePrior{(wa * a->scale + wb * b.scale) / (wa + wb), 1 / std::sqrt(wa + wb)};
}

}  // namespace

std::optional<Alignment> alignVisualInertial(const std::vector<Mat3>& R, const std::vector<Vec3>& pc,
                                             const std::vector<const Preintegration*>& pre, const Vec3& p_bc,
                                             double g_mag, int refine_iterations, const std::optional<Vec3>& g_start,
                                             const std::optional<ScalePrior>& scale_prior, double accel_bias_sigma) {
  const std::size_t n = R.size();
  if (n < 3 || pc.size() != n || pre.size() != n) return std::nullopt;
  const int nv = static_cast<int>(3 * n);
  const int nb = accel_bias_sigma > 0 ? 3 : 0;
  constexpr double kBiasGate = 0.70710678118654752;  // posterior variance at most half the prior's
  constexpr double kPinned = 1e4;  // times the prior's weight: holds a direction at the integrations' bias
  Vec3 g_dir = g_start ? g_start->normalized() : Vec3::Zero();
  Alignment out;
  for (int iter = 0; iter <= refine_iterations; ++iter) {
    const bool tangent = iter > 0 || g_start.has_value();
    // Unknowns: v_0..v_{n-1}, then g (3) or its 2-DoF correction on the tangent plane, then
    // s, then (where estimated) the accelerometer bias's correction from the integrations'.
    const int ng = tangent ? 2 : 3;
    const int is = nv + ng;  // the scale's column
    const int dim = is + 1 + nb;
    const auto data_rows = static_cast<Eigen::Index>(6 * (n - 1));
    Eigen::MatrixXd A = Eigen::MatrixXd::Zero(data_rows, dim);
    Eigen::VectorXd b = Eigen::VectorXd::Zero(A.rows());
    const Eigen::Matrix<double, 3, 2> Bt = BearingFactor::tangentBasis(tangent ? g_dir : Vec3::UnitZ());
    const Vec3 g0 = g_mag * g_dir;
    for (std::size_t k = 0; k + 1 < n; ++k) {
      const Preintegration& pk = *pre[k + 1];
      const double dt = pk.dt();
      const Mat3 RkT = R[k].transpose();
      const auto r0 = static_cast<Eigen::Index>(6 * k);
      const auto vk = static_cast<Eigen::Index>(3 * k), vk1 = static_cast<Eigen::Index>(3 * (k + 1));
      // alpha = R_k^T (s (pc_k1 - pc_k) - (R_k1 - R_k) p_bc - v_k dt - 1/2 g dt^2)
      A.block(r0, vk, 3, 3) = -RkT * dt;
      Vec3 rhs = pk.deltaP() + RkT * (R[k + 1] - R[k]) * p_bc;
      // beta = R_k^T (v_k1 - v_k - g dt)
      A.block(r0 + 3, vk, 3, 3) = -RkT;
      A.block(r0 + 3, vk1, 3, 3) = RkT;
      Vec3 rhs2 = pk.deltaV();
      if (tangent) {
        A.block(r0, nv, 3, 2) = -0.5 * RkT * Bt * dt * dt;
        rhs += 0.5 * RkT * g0 * dt * dt;
        A.block(r0 + 3, nv, 3, 2) = -RkT * Bt * dt;
        rhs2 += RkT * g0 * dt;
      } else {
        A.block(r0, nv, 3, 3) = -0.5 * RkT * dt * dt;
        A.block(r0 + 3, nv, 3, 3) = -RkT * dt;
      }
      A.block(r0, is, 3, 1) = RkT * (pc[k + 1] - pc[k]);
      // alpha and beta move with the bias by their Jacobians: alpha + J_p,ba d_ba.
      if (nb) {
        A.block(r0, is + 1, 3, 3) = -pk.jacobian().block<3, 3>(0, 9);
        A.block(r0 + 3, is + 1, 3, 3) = -pk.jacobian().block<3, 3>(6, 9);
      }
      b.segment(r0, 3) = rhs;
      b.segment(r0 + 3, 3) = rhs2;
    }
    // The fit without the bias, and its residuals' variance: the unit in which the priors
    // below (the bias's, the rig's scale) weigh as their standard deviations say.
    const Eigen::Index dof = data_rows - (is + 1);
    const auto variance = [&](const Eigen::VectorXd& sol) {
      const Eigen::VectorXd r = A.topLeftCorner(data_rows, sol.size()) * sol - b.head(data_rows);
      return dof > 0 ? r.squaredNorm() / static_cast<double>(dof) : 0.0;
    };
    const Eigen::VectorXd x0 = A.leftCols(is + 1).colPivHouseholderQr().solve(b);
    if (!x0.allFinite()) return std::nullopt;
    double var = variance(x0);
    Eigen::VectorXd x = x0;
    out.accel_bias_directions = 0;
    out.accel_bias_sigma = 0;
    if (nb) {
      // A window that turns little cannot tell a bias from a tilt of gravity: the prior
      // (mean: the integrations' bias) holds what it cannot. Its weight is in the unit of the
      // residuals, and a bias left out inflates those: so the fit and its residuals' variance
      // are found together (a few rounds; with exact inputs the prior fades away).
      const double var0 = var;
      A.conservativeResize(A.rows() + 3, Eigen::NoChange);
      A.bottomRows(3).setZero();
      b.conservativeResize(b.rows() + 3);
      b.tail(3).setZero();
      for (int round = 0; round < 5; ++round) {
        A.bottomRightCorner(3, 3) = std::sqrt(std::max(var, 1e-12)) / accel_bias_sigma * Mat3::Identity();
        x = A.colPivHouseholderQr().solve(b);
        if (!x.allFinite()) return std::nullopt;
        const double before = var;
        var = variance(x);
        if (std::abs(var - before) <= 0.01 * before) break;
      }
      // Kept only along the directions in which the window itself measures the bias at least
      // as well as the prior does (the posterior variance at most half the prior's); held at
      // the integrations' bias along the others. A window that does not turn measures the
      // bias along gravity (|g| is known) but not across it, where it is a tilt of gravity,
      // and a bias left to the prior there only soaks up the positions' errors and costs the
      // scale.
      const double unit = std::max(var, 1e-12);
      const Eigen::MatrixXd AtA = A.transpose() * A;
      const Eigen::MatrixXd E = Eigen::MatrixXd::Identity(A.cols(), A.cols()).rightCols(3);
      const Mat3 cov_b = unit * Mat3(AtA.ldlt().solve(E).bottomRows(3));  // the bias's block of the inverse
      const Eigen::SelfAdjointEigenSolver<Mat3> eig(cov_b);
      Mat3 rows = Mat3::Zero();
      for (int i = 0; i < 3; ++i) {
        const double sd = std::sqrt(std::max(0.0, eig.eigenvalues()[i]));
        const bool measured = sd <= kBiasGate * accel_bias_sigma;
        if (measured) ++out.accel_bias_directions, out.accel_bias_sigma = std::max(out.accel_bias_sigma, sd);
        rows.row(i) =
            (measured ? 1.0 : kPinned) * std::sqrt(unit) / accel_bias_sigma * eig.eigenvectors().col(i).transpose();
      }
      if (out.accel_bias_directions == 0) {  // the fit without the bias, exactly
        A.conservativeResize(data_rows, is + 1);
        b.conservativeResize(data_rows);
        x = x0;
        var = var0;
      } else if (out.accel_bias_directions < 3) {
        A.bottomRightCorner(3, 3) = rows;
        x = A.colPivHouseholderQr().solve(b);
        if (!x.allFinite()) return std::nullopt;
        var = variance(x);
      }
    }
    if (scale_prior && scale_prior->sigma > 0) {
      // One more row, (s - s_prior) / sigma_prior in the units of the fit's residuals.
      const double w = std::sqrt(std::max(var, 1e-12)) / scale_prior->sigma;
      A.conservativeResize(A.rows() + 1, Eigen::NoChange);
      A.row(A.rows() - 1).setZero();
      A(A.rows() - 1, is) = w;
      b.conservativeResize(b.rows() + 1);
      b[b.rows() - 1] = w * scale_prior->scale;
      x = A.colPivHouseholderQr().solve(b);
      if (!x.allFinite()) return std::nullopt;
    }
    // The scale's standard deviation from the fit's own residuals.
    const Eigen::MatrixXd AtA = A.transpose() * A;
    const Eigen::VectorXd e = Eigen::VectorXd::Unit(A.cols(), is);
    out.scale_sigma = std::sqrt(std::max(0.0, var * AtA.ldlt().solve(e)[is]));
    out.velocities.resize(n);
    for (std::size_t k = 0; k < n; ++k) out.velocities[k] = x.segment<3>(static_cast<Eigen::Index>(3 * k));
    out.scale = x[is];
    out.accel_bias = out.accel_bias_directions > 0 ? Vec3(x.segment<3>(is + 1)) : Vec3::Zero();
    if (tangent) {
      out.gravity = (g0 + Bt * x.segment<2>(nv)).normalized() * g_mag;
    } else {
      out.gravity = x.segment<3>(nv);
    }
    g_dir = out.gravity.normalized();
  }
  return out;
}

Initializer::Initializer(const Config& config, std::vector<int> cameras)
    : config_(config), opt_(config.initializer), rig_(CameraRig::fromConfig(config, std::move(cameras))),
      cameras_(rig_.cameras), focal_(rig_.focal), T_body_cam_(rig_.T_body_cam) {}

void Initializer::reset() {
  window_.clear();
  newest_kept_ = true;
}

std::string Initializer::lastFailure() const {
  for (auto it = attempts_.rbegin(); it != attempts_.rend(); ++it)
    if (!it->success) return it->reason;
  return {};
}

double Initializer::minWindowSpan(const std::deque<ImuSample>& imu) {
  for (auto it = std::upper_bound(imu.begin(), imu.end(), noise_fed_until_,
                                  [](Timestamp t, const ImuSample& s) { return t < s.t; });
       it != imu.end(); ++it)
    noise_meter_.add(*it);
  if (!imu.empty()) noise_fed_until_ = std::max(noise_fed_until_, imu.back().t);
  // The estimator's test (estimator.imu_noise_from_data): 1.5 times the configured density.
  const bool vibrating =
      noiseFromData(config_.imu, noise_meter_).accel_noise_density != config_.imu.accel_noise_density;
  if (!vibrating || opt_.min_window_span_vibrating_s <= opt_.min_window_span_s) return opt_.min_window_span_s;
  if (!vibrating_said_) {
    vibrating_said_ = true;
    spdlog::info(
        "initializer: the accelerometer's samples show {:.3g} m/s^2/sqrt(Hz) of noise "
        "(imu.accelerometer_noise_density {:.3g}): a visual-inertial start waits for a window of {} s "
        "(initializer.min_window_span_vibrating_s)",
        noise_meter_.accelDensity().value_or(0), config_.imu.accel_noise_density, opt_.min_window_span_vibrating_s);
  }
  return opt_.min_window_span_vibrating_s;
}

// Mean distance at the focal length between a's bearings and b's, b's rotated by the gyro
// into a's orientation (so only translation counts).
double Initializer::parallaxPx(int slot, const WindowFrame& a, const WindowFrame& b, const std::deque<ImuSample>& imu,
                               int* common, const Vec3& gyro_bias) const {
  const int cam = cameras_[static_cast<std::size_t>(slot)];
  const Bearings ba = bearingsOf(a.frame, cam), bb = bearingsOf(b.frame, cam);
  const auto R_body = integrateGyro(imu, a.t, b.t, gyro_bias);
  const Quat q_bc = T_body_cam_[static_cast<std::size_t>(slot)].q();
  const Mat3 R = R_body ? Mat3(q_bc.conjugate() * Quat(*R_body) * q_bc) : Mat3::Identity();
  double sum = 0;
  int n = 0;
  for (const auto& [id, b1] : ba) {
    auto it = bb.find(id);
    if (it == bb.end()) continue;
    sum += (R * it->second - b1).norm();
    ++n;
  }
  if (common) *common = n;
  return n > 0 ? focal_[static_cast<std::size_t>(slot)] * sum / n : 0.0;
}

std::optional<Initialization> Initializer::addFrame(Timestamp t, const FrontendFrame& frame, const std::deque<ImuSample>& imu) {
  // Window upkeep: the previous newest frame stays only if it moved enough from the one
  // kept before it.
  if (!window_.empty() && t <= window_.back().t) return std::nullopt;
  if (window_.size() >= 2 && !newest_kept_) window_.pop_back();
  window_.push_back({t, frame});
  if (window_.size() >= 2) {
    const WindowFrame& prev = window_[window_.size() - 2];
    double best = 0;
    int linked = -1;  // the most features any camera shares between the two
    std::size_t linked_slot = 0;
    for (std::size_t s = 0; s < cameras_.size(); ++s) {
      int common = 0;
      best = std::max(best, parallaxPx(static_cast<int>(s), prev, window_.back(), imu, &common));
      if (common > linked) linked = common, linked_slot = s;
    }
    restarted_.clear();
    if (linked < config_.estimator.min_tracked_landmarks) {
      restarted_ = fmt::format("the newest frame shares {} features with the one before in {}, its best camera (fewer "
                               "than estimator.min_tracked_landmarks = {}): the window starts again from it",
                               linked, config_.cameras[static_cast<std::size_t>(cameras_[linked_slot])].name,
                               config_.estimator.min_tracked_landmarks);
      // The newest frame has (almost) nothing in common with the last one kept: the window
      // before it cannot be tied to what comes next, and measured against a frame without
      // features no later frame ever has parallax. It starts again from the newest. (Kept,
      // a first frame taken in the dark — a lens cap, a blind spell before a reset — held
      // the window for good: 12 s of good frames after a 1 s dark start, none estimated.)
      window_.erase(window_.begin(), window_.end() - 1);
      newest_kept_ = true;
    } else {
      // Enough parallax, and spaced so that a full window can span the time it must.
      const double spacing = minWindowSpan(imu) / std::max(1, config_.estimator.window_size);
      newest_kept_ = best >= config_.estimator.keyframe_parallax_px && toSeconds(window_.back().t - prev.t) >= 0.9 * spacing;
    }
  }
  while (static_cast<int>(window_.size()) > config_.estimator.window_size + 1) window_.pop_front();

  if (opt_.allow_static_start)
    if (auto s = tryStatic(imu)) {
      attempts_.push_back({t, true, "static", -1, ""});
      return s;
    }
  InitAttempt attempt{t, false, "visual-inertial", -1, ""};
  auto r = tryVisualInertial(imu, attempt);
  attempt.success = r.has_value();
  if (!attempt.success) spdlog::debug("initialisation at t={} failed: {}", formatSeconds(t), attempt.reason);
  attempts_.push_back(attempt);
  return r;
}

std::optional<Initialization> Initializer::tryStatic(const std::deque<ImuSample>& imu) {
  const Timestamp t = window_.back().t;
  const Timestamp t0 = t - fromSeconds(opt_.static_window_s);
  std::vector<ImuSample> s;
  for (const auto& x : imu)
    if (x.t >= t0 && x.t <= t) s.push_back(x);
  if (s.size() < 20 || toSeconds(s.back().t - s.front().t) < 0.9 * opt_.static_window_s) return std::nullopt;
  const ImuStats st = imuStats(s);
  const Vec3 mg = st.gyro_mean, ma = st.accel_mean;
  const double sg = st.gyro_std, sa = st.accel_std;
  spdlog::debug("static start: gyro std {:.3f} accel std {:.3f} mean rate {:.3f}", sg, sa, mg.norm());
  if (sg > opt_.static_max_gyro_std || sa > opt_.static_max_accel_std || mg.norm() > opt_.static_max_gyro_bias)
    return std::nullopt;
  if (std::abs(ma.norm() - config_.imu.gravity_magnitude) > opt_.max_gravity_error) return std::nullopt;
  // The images must not move either: constant velocity looks like rest to an IMU.
  // Against the youngest window frame that is about static_window_s old.
  const WindowFrame* old = nullptr;
  for (const auto& w : window_)
    if (w.t <= t - fromSeconds(0.9 * opt_.static_window_s)) old = &w;
  if (!old) return std::nullopt;
  int seen = 0;
  for (std::size_t c = 0; c < cameras_.size(); ++c) {
    int common = 0;
    // With the mean rate as the gyro bias: a standing rig's images do not move at all.
    const double px = parallaxPx(static_cast<int>(c), *old, window_.back(), imu, &common, mg);
    if (common >= opt_.min_tracked_features && px > opt_.static_max_pixel_motion) {
      spdlog::debug("static start: camera {} moved {:.2f} px in {:.2f} s", c, px, toSeconds(t - old->t));
      return std::nullopt;
    }
    seen += common >= opt_.min_tracked_features;
  }
  if (seen == 0) return std::nullopt;
  // At rest the accelerometer measures R^T (0, 0, |g|): roll and pitch from it, yaw 0.
  const Vec3 up = ma.normalized();
  const Quat q = Quat::FromTwoVectors(up, Vec3::UnitZ());
  Initialization init;
  init.state.t = t;
  init.state.T_world_body = Pose(q, Vec3::Zero());
  init.state.bias_gyro = mg;
  init.source = "static";
  init.sigmas << 1e-3, 1e-3, 1e-3, 0.01, 0.01, 1e-3, 0.02, 0.02, 0.02, 0.2, 0.2, 0.2, 0.005, 0.005, 0.005;
  return init;
}

std::optional<Initialization> Initializer::tryVisualInertial(const std::deque<ImuSample>& imu, InitAttempt& attempt) {
  std::size_t n = window_.size();
  if (n < 2) {
    attempt.reason = restarted_.empty() ? "one frame so far" : restarted_;
    return std::nullopt;
  }
  const WindowFrame& newest = window_.back();
  // ---- principal camera: most features first, qualified by tracking and parallax ----
  std::vector<int> order(cameras_.size());
  for (std::size_t i = 0; i < order.size(); ++i) order[i] = static_cast<int>(i);
  std::vector<std::size_t> counts(cameras_.size());
  for (std::size_t s = 0; s < cameras_.size(); ++s) counts[s] = bearingsOf(newest.frame, cameras_[s]).size();
  std::stable_sort(order.begin(), order.end(), [&](int a, int b) { return counts[static_cast<std::size_t>(a)] > counts[static_cast<std::size_t>(b)]; });
  std::vector<std::string> reasons;
  for (int p : order) {
    const std::string name = config_.cameras[static_cast<std::size_t>(cameras_[static_cast<std::size_t>(p)])].name;
    int ref = -1, best_common = 0;
    double best_px = 0;
    // The newest frame that has both: the most correspondences among those with parallax.
    for (std::size_t j = n - 1; j-- > 0;) {
      int common = 0;
      const double px = parallaxPx(p, window_[j], newest, imu, &common);
      best_common = std::max(best_common, common);
      if (common > opt_.min_tracked_features) best_px = std::max(best_px, px);
      if (common > opt_.min_tracked_features && px >= opt_.min_parallax_px) {
        ref = static_cast<int>(j);
        break;
      }
    }
    if (ref < 0) {
      reasons.push_back(best_common <= opt_.min_tracked_features
                            ? fmt::format("{}: at most {} correspondences (needs > {})", name, best_common, opt_.min_tracked_features)
                            : fmt::format("{}: parallax {:.1f} px (needs {:.0f})", name, best_px, opt_.min_parallax_px));
      continue;
    }
    if (static_cast<int>(n) < opt_.min_window_frames) {
      reasons.push_back(fmt::format("{}: window has {} frames (initializer.min_window_frames = {})", name, n,
                                    opt_.min_window_frames));
      continue;
    }
    // ---- vision-only SfM on the principal camera ----
    const int cam = cameras_[static_cast<std::size_t>(p)];
    std::vector<Bearings> obs(n);
    for (std::size_t k = 0; k < n; ++k) obs[k] = bearingsOf(window_[k].frame, cam);
    std::vector<Vec3> b1, b2;
    std::vector<std::uint64_t> ids;
    for (const auto& [id, b] : obs[static_cast<std::size_t>(ref)])
      if (auto it = obs[n - 1].find(id); it != obs[n - 1].end()) b1.push_back(b), b2.push_back(it->second), ids.push_back(id);
    FivePointRansacOptions ro;
    ro.threshold_rad = 1.5 / focal_[static_cast<std::size_t>(p)];
    ro.seed = static_cast<std::uint64_t>(newest.t);
    const auto rel = fivePointRansac(b1, b2, ro);
    // Inliers: most of the correspondences, and enough to triangulate from.
    if (!rel || rel->inlier_count < std::max(opt_.min_tracked_features / 2, static_cast<int>(0.6 * b1.size()))) {
      reasons.push_back(fmt::format("{}: five-point RANSAC found {} inliers of {}", name, rel ? rel->inlier_count : 0, b1.size()));
      continue;
    }
    // Camera poses in the reference camera's frame; the reference-to-newest baseline is 1.
    std::vector<std::optional<Pose>> T_w_c(n);
    T_w_c[static_cast<std::size_t>(ref)] = Pose();
    T_w_c[n - 1] = Pose(Quat(rel->pose.R.transpose()), -rel->pose.R.transpose() * rel->pose.t);
    std::map<std::uint64_t, Vec3> points;
    auto triangulateWith = [&](std::size_t a, std::size_t b) {
      for (const auto& [id, ba] : obs[a]) {
        if (points.count(id)) continue;
        auto it = obs[b].find(id);
        if (it == obs[b].end()) continue;
        const auto X = triangulateRays({*T_w_c[a], *T_w_c[b]}, {ba, it->second});
        if (!X) continue;
        const Vec3 xa = T_w_c[a]->inverse() * *X, xb = T_w_c[b]->inverse() * *X;
        if (xa.dot(ba) <= 0 || xb.dot(it->second) <= 0) continue;
        if ((xa.normalized() - ba).norm() > 3 * ro.threshold_rad || (xb.normalized() - it->second).norm() > 3 * ro.threshold_rad) continue;
        points[id] = *X;
      }
    };
    triangulateWith(static_cast<std::size_t>(ref), n - 1);
    spdlog::debug("SfM {}: frames {} ref {} common {} inliers {} triangulated {}", name, n, ref, b1.size(), rel->inlier_count, points.size());
    auto pnp = [&](std::size_t k, const Pose& guess) {
      std::vector<Vec3> X, b;
      for (const auto& [id, bk] : obs[k])
        if (auto it = points.find(id); it != points.end()) X.push_back(it->second), b.push_back(bk);
      return solvePnP(X, b, guess, ro.threshold_rad);
    };
    bool ok = true;
    for (std::size_t k = static_cast<std::size_t>(ref) + 1; k + 1 < n && ok; ++k) {
      T_w_c[k] = pnp(k, *T_w_c[k - 1]);
      if (!T_w_c[k]) ok = false;
      else triangulateWith(k, n - 1);
    }
    if (!ok) {
      reasons.push_back(fmt::format("{}: PnP failed for a frame after the reference", name));
      continue;
    }
    // Older frames: each from the points of the ones solved so far. Frames that share too
    // little with them (tracks ended) leave the window for good: they could not connect to
    // any later frame either.
    for (std::size_t a = static_cast<std::size_t>(ref); a < n; ++a)
      for (std::size_t b = a + 1; b < n; ++b) triangulateWith(a, b);
    std::size_t first = 0;
    for (int k = ref - 1; k >= 0; --k) {
      const auto kk = static_cast<std::size_t>(k);
      T_w_c[kk] = pnp(kk, *T_w_c[kk + 1]);
      if (!T_w_c[kk]) {
        first = kk + 1;
        break;
      }
      for (std::size_t b = kk + 1; b < n; ++b) triangulateWith(kk, b);
    }
    if (first > 0) {
      window_.erase(window_.begin(), window_.begin() + static_cast<std::ptrdiff_t>(first));
      obs.erase(obs.begin(), obs.begin() + static_cast<std::ptrdiff_t>(first));
      T_w_c.erase(T_w_c.begin(), T_w_c.begin() + static_cast<std::ptrdiff_t>(first));
      n -= first;
      ref -= static_cast<int>(first);
    }
    // Scale comes from accelerations: the aligned frames must span enough time.
    const double span = toSeconds(window_.back().t - window_.front().t);
    if (const double need = minWindowSpan(imu); n < 5 || span < need) {
      reasons.push_back(
          fmt::format("{}: the window frames that connect to the newest span {:.2f} s ({} frames; "
                      "initializer.min_window_span{}_s = {})",
                      name, span, n, need > opt_.min_window_span_s ? "_vibrating" : "", need));
      continue;
    }
    for (std::size_t a = 0; a < n; ++a)
      for (std::size_t b = a + 1; b < n; ++b) triangulateWith(a, b);
    // The IMU between the window frames (gyro bias 0 for now).
    std::vector<std::unique_ptr<Preintegration>> pre(n);
    auto integrate = [&](const Vec3& bg) {
      for (std::size_t k = 1; k < n; ++k) {
        double gap = 0;
        const auto s = imuInterval(imu, window_[k - 1].t, window_[k].t, &gap);
        if (s.size() < 2 || gap > config_.estimator.max_imu_gap_s) return false;
        pre[k] = std::make_unique<Preintegration>(s.front(), Vec3::Zero(), bg, config_.imu);
        for (std::size_t i = 1; i < s.size(); ++i) pre[k]->add(s[i]);
      }
      return true;
    };
    if (!integrate(Vec3::Zero())) {
      reasons.push_back("the IMU does not cover the window");
      break;
    }

    // Bundle adjustment over the window, residuals in units of the bearing noise.
    const double sigma_rad = config_.estimator.pixel_noise_px / focal_[static_cast<std::size_t>(p)];
    std::vector<PoseArray> poses(n);
    for (std::size_t k = 0; k < n; ++k) poses[k] = toArray(*T_w_c[k]);
    std::map<std::uint64_t, std::array<double, 3>> pts;
    for (const auto& [id, X] : points) pts[id] = {X.x(), X.y(), X.z()};
    ceres::Problem problem;
    for (std::size_t k = 0; k < n; ++k) problem.AddParameterBlock(poses[k].data(), 7, makePoseManifold());
    // Gauge: the reference camera fixed, the newest one's distance from it held at 1 (its
    // five-point pose is from a minimal sample and must be refined like the rest).
    problem.SetParameterBlockConstant(poses[static_cast<std::size_t>(ref)].data());
    problem.AddResidualBlock(new ceres::AutoDiffCostFunction<UnitDistanceResidual, 1, 7>(new UnitDistanceResidual),
                             nullptr, poses[n - 1].data());
    for (std::size_t k = 0; k < n; ++k)
      for (const auto& [id, b] : obs[k])
        if (auto it = pts.find(id); it != pts.end())
          problem.AddResidualBlock(PointBearingResidual::create(b, 1.0 / sigma_rad), new ceres::CauchyLoss(1.0),
                                   poses[k].data(), it->second.data());
    // The gyro: relative rotations with the bias as a variable (visual-gyro BA).
    std::array<double, 3> bg_ba{0, 0, 0};
    const Quat q_bc_p = T_body_cam_[static_cast<std::size_t>(p)].q();
    for (std::size_t k = 1; k < n; ++k) {
      const Mat3 cov = pre[k]->covariance().block<3, 3>(3, 3) + 1e-12 * Mat3::Identity();
      const Mat3 L = Eigen::LLT<Mat3>(cov.inverse()).matrixL().transpose();
      auto* f = new GyroRotationResidual{pre[k]->deltaQ(), q_bc_p, pre[k]->jacobian().block<3, 3>(3, 12), Vec3::Zero(), L};
      problem.AddResidualBlock(new ceres::AutoDiffCostFunction<GyroRotationResidual, 3, 7, 7, 3>(f), nullptr,
                               poses[k - 1].data(), poses[k].data(), bg_ba.data());
    }
    // Eq. 2 over all cameras: each subordinate camera's own relative rotations between
    // consecutive window frames (five-point), weighted by their precision, robustly.
    for (std::size_t s2 = 0; s2 < cameras_.size(); ++s2) {
      if (static_cast<int>(s2) == p) continue;
      const Mat3 Rbc_s = T_body_cam_[s2].R();
      for (std::size_t k = 1; k < n; ++k) {
        const Bearings a = bearingsOf(window_[k - 1].frame, cameras_[s2]), b = bearingsOf(window_[k].frame, cameras_[s2]);
        std::vector<Vec3> x1, x2;
        for (const auto& [id, v] : a)
          if (auto it = b.find(id); it != b.end()) x1.push_back(v), x2.push_back(it->second);
        if (static_cast<int>(x1.size()) <= opt_.min_tracked_features) continue;
        FivePointRansacOptions so2 = ro;
        so2.threshold_rad = 1.5 / focal_[s2];
        const auto r = fivePointRansac(x1, x2, so2);
        if (!r || r->inlier_count < static_cast<int>(0.7 * x1.size())) continue;
        // x2 = R x1 + t maps camera k-1 coordinates to camera k: the camera rotation k-1 -> k
        // is R^T, the body's R_bc R^T R_bc^T.
        const Mat3 R_rel_body = Rbc_s * r->pose.R.transpose() * Rbc_s.transpose();
        // Precision of a rotation from N bearings with noise sigma: about sigma / sqrt(N);
        // a factor 3 for the translation it is entangled with.
        const double sigma = 3.0 * config_.estimator.pixel_noise_px / focal_[s2] / std::sqrt(r->inlier_count);
        problem.AddResidualBlock(new ceres::AutoDiffCostFunction<RelativeRotationResidual, 3, 7, 7>(
                                     new RelativeRotationResidual{Quat(R_rel_body), q_bc_p, 1.0 / sigma}),
                                 new ceres::CauchyLoss(1.0), poses[k - 1].data(), poses[k].data());
      }
    }
    ceres::Solver::Options so;
    so.linear_solver_type = ceres::DENSE_SCHUR;
    so.max_num_iterations = 15;
    so.logging_type = ceres::SILENT;
    ceres::Solver::Summary sum;
    ceres::Solve(so, &problem, &sum);
    if (sum.termination_type == ceres::FAILURE) {
      reasons.push_back(fmt::format("{}: bundle adjustment failed", name));
      continue;
    }
    std::vector<Pose> Tc(n);
    for (std::size_t k = 0; k < n; ++k) Tc[k] = fromArray(poses[k]);

    // ---- body rotations (eq. 1) and the gyroscope bias from all cameras (eq. 2) ----
    const Pose& Tbc = T_body_cam_[static_cast<std::size_t>(p)];
    std::vector<Mat3> Rb(n);
    for (std::size_t k = 0; k < n; ++k) Rb[k] = Tc[k].R() * Tbc.R().transpose();
    const Vec3 bg(bg_ba[0], bg_ba[1], bg_ba[2]);
    if (!bg.allFinite() || bg.norm() > config_.estimator.max_gyro_bias) {
      reasons.push_back(fmt::format("{}: gyroscope bias {:.3f} rad/s implausible", name, bg.norm()));
      continue;
    }
    integrate(bg);

    // ---- velocities, gravity and scale (linear alignment), gravity refinement ----
    std::vector<Vec3> pc(n);
    std::vector<const Preintegration*> pre_ptr(n, nullptr);
    for (std::size_t k = 0; k < n; ++k) pc[k] = Tc[k].p(), pre_ptr[k] = pre[k].get();
    // The rig's own measurement of the scale: the other cameras' tracks through their
    // lever arms from the principal camera (needs rotation; nullopt or a large sigma without).
    std::optional<ScalePrior> rig_prior;
    if (opt_.rig_scale && cameras_.size() > 1) {
      std::vector<RigScaleCamera> subs;
      for (std::size_t s2 = 0; s2 < cameras_.size(); ++s2) {
        if (static_cast<int>(s2) == p) continue;
        RigScaleCamera rc{T_body_cam_[s2], {}, config_.estimator.pixel_noise_px / focal_[s2]};
        for (std::size_t k = 0; k < n; ++k) rc.bearings.push_back(bearingsOf(window_[k].frame, cameras_[s2]));
        subs.push_back(std::move(rc));
      }
      if (const auto rs = rigScale(pc, Rb, Tbc.p(), subs, 0.0)) {
        spdlog::debug("rig scale {}: {:.4f} +- {:.4f} from {} points, window turns {:.1f} deg in {:.2f} s", name, rs->scale,
                      rs->sigma, rs->features, Eigen::AngleAxisd(Rb.front().transpose() * Rb.back()).angle() * 180 / M_PI,
                      toSeconds(window_.back().t - window_.front().t));
        if (rs->scale > 0) rig_prior = ScalePrior{rs->scale, rs->sigma};
      }
    }
    const double ba_sigma = opt_.accel_bias_sigma;
    auto al = alignVisualInertial(Rb, pc, pre_ptr, Tbc.p(), config_.imu.gravity_magnitude, 0, std::nullopt, rig_prior,
                                  ba_sigma);
    // A ground robot's floor: the known height of the cameras above it measures the scale too,
    // in gravity's direction from the alignment above (determined even where the scale is
    // not); fused, the alignment is solved again.
    std::optional<ScalePrior> prior = rig_prior;
    if (opt_.ground_height_m > 0 && al && al->gravity.norm() > 0) {
      const Vec3 down = al->gravity.normalized();
      std::vector<Vec3> X;
      X.reserve(pts.size());
      for (const auto& [id, x] : pts) X.emplace_back(x[0], x[1], x[2]);
      GroundScaleOptions go;
      go.camera_height_m = opt_.ground_height_m - (Rb[n - 1] * Tbc.p()).dot(down);
      if (const auto gs = groundScale(X, pc[n - 1], down, go)) {
        spdlog::debug("ground scale {}: {:.4f} +- {:.4f} from {} floor points ({} beneath, tilt {:.1f} deg); "
                      "without it {:.4f} +- {:.4f}",
                      name, gs->scale, gs->sigma, gs->points, gs->below, gs->tilt_deg, al->scale, al->scale_sigma);
        // Where the IMU (and rig) already fix the scale, a floor far from it is a wrong
        // height in the config or not a floor: dropped. 5 sigma: on straights the IMU's own
        // sigma is optimistic (the correct floors reached 3).
        const double z = (gs->scale - al->scale) / std::hypot(gs->sigma, al->scale_sigma);
        if (std::abs(z) <= 5.0) {
          prior = fuseScales(prior, ScalePrior{gs->scale, gs->sigma});
          al = alignVisualInertial(Rb, pc, pre_ptr, Tbc.p(), config_.imu.gravity_magnitude, 0, std::nullopt, prior,
                                   ba_sigma);
        } else {
          spdlog::debug("ground scale {}: dropped, {:.1f} sigma from the IMU's (initializer.ground_height_m = {} m?)",
                        name, z, opt_.ground_height_m);
        }
      } else {
        spdlog::debug("ground scale {}: no floor among {} points", name, X.size());
      }
    }
    if (!al) {
      reasons.push_back(fmt::format("{}: linear alignment has no solution", name));
      continue;
    }
    if (!(al->scale > 0) || std::abs(al->gravity.norm() - config_.imu.gravity_magnitude) > opt_.max_gravity_error) {
      reasons.push_back(fmt::format("{}: alignment gave scale {:.3f} and |g| {:.2f} m/s^2 (expected {:.2f} +- {:.2f})", name,
                                    al->scale, al->gravity.norm(), config_.imu.gravity_magnitude, opt_.max_gravity_error));
      continue;
    }
    const auto refined =
        alignVisualInertial(Rb, pc, pre_ptr, Tbc.p(), config_.imu.gravity_magnitude, 4, al->gravity, prior, ba_sigma);
    if (!refined || !(refined->scale > 0)) {
      reasons.push_back(fmt::format("{}: refined scale not positive", name));
      continue;
    }
    if (prior)
      spdlog::debug("scale {}: rig / floor {:.4f} +- {:.4f}, joint with the IMU {:.4f} +- {:.4f}", name, prior->scale, prior->sigma,
                    refined->scale, refined->scale_sigma);
    const Vec3 gvec = refined->gravity;
    const double scale = refined->scale;
    spdlog::debug(
        "alignment {}: scale {:.4f} +- {:.4f} ({:.1f} %), accelerometer bias {:.3f} {:.3f} {:.3f} m/s^2 (measured "
        "along {} directions, sigma {:.3f})",
        name, scale, refined->scale_sigma, 100 * refined->scale_sigma / scale, refined->accel_bias.x(),
        refined->accel_bias.y(), refined->accel_bias.z(), refined->accel_bias_directions, refined->accel_bias_sigma);
    // The fit's own uncertainty tells a window whose accelerations do not yet fix the scale
    // (constant speed, a plane): wait for more motion, or let the next camera try.
    if (!(refined->scale_sigma <= opt_.max_scale_uncertainty * scale)) {
      reasons.push_back(fmt::format("{}: scale {:.3f} uncertain by {:.1f} % (initializer.max_scale_uncertainty = {:.1f} %)", name, scale,
                                    100 * refined->scale_sigma / scale, 100 * opt_.max_scale_uncertainty));
      continue;
    }

    const Vec3 p_bc = Tbc.p();

    // ---- into a gravity-aligned world ----
    const Quat q_w_c0 = Quat::FromTwoVectors(gvec.normalized(), -Vec3::UnitZ());
    Initialization init;
    init.source = fmt::format("visual-inertial, principal camera {}", name);
    init.scale_rel_sigma = refined->scale_sigma / scale;
    std::vector<NavState> states(n);
    for (std::size_t k = 0; k < n; ++k) {
      const Vec3 pb = scale * Tc[k].p() - Rb[k] * p_bc;
      states[k].t = window_[k].t;
      states[k].T_world_body = Pose(q_w_c0 * Quat(Rb[k]), q_w_c0 * pb);
      states[k].v_world = q_w_c0 * refined->velocities[k];
      states[k].bias_gyro = bg;
      states[k].bias_accel = refined->accel_bias;
    }
    const Vec3 origin = states.front().T_world_body.p();
    for (auto& s : states) s.T_world_body = Pose(s.T_world_body.q(), s.T_world_body.p() - origin);
    init.state = states.back();
    for (std::size_t k = 0; k + 1 < n; ++k) init.history.push_back({window_[k].frame, states[k]});
    // The prior on the oldest state fixes the gauge (position, yaw); velocity and the gyro's
    // bias stay free for the window's IMU and features to settle. The accelerometer's bias
    // and the tilt are held as the alignment left them, within the bias's prior: across
    // gravity the window may not have measured the bias, and what it did not shows as a tilt
    // of up to sigma / g. Free (0.5 m/s^2, 0.05 rad, as before the bias was estimated), the
    // first optimisation traded one for the other along that weak direction: on the V1_01
    // rendering it moved the bias 0.5 m/s^2 and gravity by 3 deg (docs/benchmarks.md).
    const double ba_s = ba_sigma > 0 ? ba_sigma : 0.5;
    const double tilt_s = ba_sigma > 0 ? ba_sigma / config_.imu.gravity_magnitude : 0.05;
    init.sigmas << 1e-3, 1e-3, 1e-3, tilt_s, tilt_s, 1e-3, 1.0, 1.0, 1.0, ba_s, ba_s, ba_s, 0.05, 0.05, 0.05;
    attempt.principal = p;
    return init;
  }
  attempt.reason = fmt::format("{}", fmt::join(reasons, "; "));
  return std::nullopt;
}

InitSource makeBuiltinInitSource(const Config& config, std::vector<int> cameras) {
  auto init = std::make_shared<Initializer>(config, std::move(cameras));
  return [init](Timestamp t, const FrontendFrame& frame, const std::deque<ImuSample>& imu) {
    auto r = init->addFrame(t, frame, imu);
    if (r) init->reset();
    return r;
  };
}

}  // namespace mcvio
