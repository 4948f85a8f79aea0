#pragma once
// The concrete camera models. Each writes its projection once, as a template on the scalar
// type; Jacobians come from forward-mode automatic differentiation of that template (exact to
// rounding), so there is no hand-derived Jacobian to drift from the projection.
#include <array>
#include <ceres/jet.h>
#include <cmath>
#include <limits>

#include "mcvio/camera/camera_model.hpp"

namespace mcvio {

namespace detail {

/// Implements project()/clone() from Derived::projectRaw<T>() and Derived::inDomain().
template <class Derived>
class CameraModelBase : public CameraModel {
 public:
  std::optional<Vec2> project(const Vec3& p, Mat23* J) const final {
    const auto& self = static_cast<const Derived&>(*this);
    if (!p.allFinite() || !self.inDomain(p)) return std::nullopt;
    Vec2 uv;
    if (J == nullptr) {
      double out[2];
      self.projectRaw(p.data(), out);
      uv = Vec2(out[0], out[1]);
    } else {
      using Jet = ceres::Jet<double, 3>;
      const Jet in[3] = {Jet(p.x(), 0), Jet(p.y(), 1), Jet(p.z(), 2)};
      Jet out[2];
      self.projectRaw(in, out);
      uv = Vec2(out[0].a, out[1].a);
      J->row(0) = out[0].v.transpose();
      J->row(1) = out[1].v.transpose();
      if (!J->allFinite()) return std::nullopt;
    }
    if (!uv.allFinite()) return std::nullopt;
    return uv;
  }
  std::unique_ptr<CameraModel> clone() const final {
    return std::make_unique<Derived>(static_cast<const Derived&>(*this));
  }

 protected:
  using CameraModel::CameraModel;
};

/// Radial-tangential distortion on a normalised point m = (x, y); k = [k1 k2 p1 p2 k3].
template <typename T>
void radtanDistort(const std::array<double, 5>& k, const T& x, const T& y, T& xd, T& yd) {
  const T x2 = x * x, y2 = y * y, xy = x * y, r2 = x2 + y2;
  const T radial = 1.0 + r2 * (k[0] + r2 * (k[1] + r2 * k[4]));
  xd = x * radial + 2.0 * k[2] * xy + k[3] * (r2 + 2.0 * x2);
  yd = y * radial + k[2] * (r2 + 2.0 * y2) + 2.0 * k[3] * xy;
}

/// Inverts radtanDistort by Gauss-Newton; nullopt if it does not converge to 1e-12.
std::optional<Vec2> radtanUndistort(const std::array<double, 5>& k, const Vec2& md);
/// Largest normalised radius up to which the radial part r*(1+k1 r^2+...) is increasing
/// (the model folds back beyond it); +inf if it never stops increasing.
double radtanMaxRadius(const std::array<double, 5>& k);

}  // namespace detail

/// Pinhole with radial-tangential distortion (Kalibr radtan, OpenCV k1 k2 p1 p2 [k3]).
class PinholeRadtanCamera final : public detail::CameraModelBase<PinholeRadtanCamera> {
 public:
  PinholeRadtanCamera(int width, int height, double fx, double fy, double cx, double cy,
                      const std::array<double, 5>& k = {0, 0, 0, 0, 0});
  CameraModelType type() const override { return CameraModelType::PinholeRadtan; }
  std::optional<Vec3> unproject(const Vec2& pixel) const override;
  std::vector<double> intrinsics() const override { return {fx_, fy_, cx_, cy_}; }
  std::vector<double> distortion() const override;
  double focalLength() const override { return 0.5 * (fx_ + fy_); }

  bool inDomain(const Vec3& p) const;
  template <typename T>
  void projectRaw(const T* p, T* uv) const {
    const T x = p[0] / p[2], y = p[1] / p[2];
    T xd, yd;
    detail::radtanDistort(k_, x, y, xd, yd);
    uv[0] = fx_ * xd + cx_;
    uv[1] = fy_ * yd + cy_;
  }

 private:
  double fx_, fy_, cx_, cy_;
  std::array<double, 5> k_;
  bool has_k3_;
  double r_max_;
};

/// Kannala-Brandt / equidistant: theta_d = theta (1 + k1 theta^2 + ... + k4 theta^8), with
/// theta the angle from the optical axis (Kalibr pinhole-equi, OpenCV fisheye, basalt kb4,
/// camodocal KANNALA_BRANDT whose k2..k5 are these k1..k4). Valid up to the angle where
/// theta_d stops increasing, which may be beyond 90 degrees.
class KannalaBrandtCamera final : public detail::CameraModelBase<KannalaBrandtCamera> {
 public:
  KannalaBrandtCamera(int width, int height, double fx, double fy, double cx, double cy,
                      const std::array<double, 4>& k);
  CameraModelType type() const override { return CameraModelType::KannalaBrandt; }
  std::optional<Vec3> unproject(const Vec2& pixel) const override;
  std::vector<double> intrinsics() const override { return {fx_, fy_, cx_, cy_}; }
  std::vector<double> distortion() const override { return {k_[0], k_[1], k_[2], k_[3]}; }
  double focalLength() const override { return 0.5 * (fx_ + fy_); }
  double maxAngle() const { return theta_max_; }

  bool inDomain(const Vec3& p) const;
  template <typename T>
  void projectRaw(const T* p, T* uv) const {
    using std::atan2;
    using std::sqrt;
    const T r2 = p[0] * p[0] + p[1] * p[1];
    if (r2 < 1e-24 * (r2 + p[2] * p[2])) {
      // On the axis theta_d / r -> 1 / z: the limit of the general formula, differentiable.
      uv[0] = fx_ * p[0] / p[2] + cx_;
      uv[1] = fy_ * p[1] / p[2] + cy_;
      return;
    }
    const T r = sqrt(r2);
    const T theta = atan2(r, p[2]);
    const T t2 = theta * theta;
    const T theta_d = theta * (1.0 + t2 * (k_[0] + t2 * (k_[1] + t2 * (k_[2] + t2 * k_[3]))));
    const T s = theta_d / r;
    uv[0] = fx_ * s * p[0] + cx_;
    uv[1] = fy_ * s * p[1] + cy_;
  }

 private:
  double fx_, fy_, cx_, cy_;
  std::array<double, 4> k_;
  double theta_max_;
};

/// MEI / unified omnidirectional model with radial-tangential distortion (camodocal MEI,
/// Kalibr omni-radtan, OpenCV omnidir without skew): the point goes to the unit sphere, is
/// projected from a centre shifted by xi along the axis, distorted, then scaled.
class MeiCamera final : public detail::CameraModelBase<MeiCamera> {
 public:
  MeiCamera(int width, int height, double xi, double fx, double fy, double cx, double cy,
            const std::array<double, 4>& k);
  CameraModelType type() const override { return CameraModelType::Mei; }
  std::optional<Vec3> unproject(const Vec2& pixel) const override;
  std::vector<double> intrinsics() const override { return {xi_, fx_, fy_, cx_, cy_}; }
  std::vector<double> distortion() const override { return {k_[0], k_[1], k_[2], k_[3]}; }
  double focalLength() const override { return 0.5 * (fx_ + fy_) / (1.0 + xi_); }

  bool inDomain(const Vec3& p) const;
  template <typename T>
  void projectRaw(const T* p, T* uv) const {
    using std::sqrt;
    const T rho = sqrt(p[0] * p[0] + p[1] * p[1] + p[2] * p[2]);
    const T denom = p[2] + xi_ * rho;
    T xd, yd;
    detail::radtanDistort(k_, T(p[0] / denom), T(p[1] / denom), xd, yd);
    uv[0] = fx_ * xd + cx_;
    uv[1] = fy_ * yd + cy_;
  }

 private:
  double xi_, fx_, fy_, cx_, cy_;
  std::array<double, 5> k_;
  double r_max_;
};

/// Double Sphere (Usenko, Demmel, Cremers 2018; basalt "ds").
class DoubleSphereCamera final : public detail::CameraModelBase<DoubleSphereCamera> {
 public:
  DoubleSphereCamera(int width, int height, double fx, double fy, double cx, double cy, double xi, double alpha);
  CameraModelType type() const override { return CameraModelType::DoubleSphere; }
  std::optional<Vec3> unproject(const Vec2& pixel) const override;
  std::vector<double> intrinsics() const override { return {fx_, fy_, cx_, cy_, xi_, alpha_}; }
  std::vector<double> distortion() const override { return {}; }
  double focalLength() const override { return 0.5 * (fx_ + fy_) / (1.0 + xi_); }

  bool inDomain(const Vec3& p) const;
  template <typename T>
  void projectRaw(const T* p, T* uv) const {
    using std::sqrt;
    const T d1 = sqrt(p[0] * p[0] + p[1] * p[1] + p[2] * p[2]);
    const T zs = xi_ * d1 + p[2];
    const T d2 = sqrt(p[0] * p[0] + p[1] * p[1] + zs * zs);
    const T denom = alpha_ * d2 + (1.0 - alpha_) * zs;
    uv[0] = fx_ * p[0] / denom + cx_;
    uv[1] = fy_ * p[1] / denom + cy_;
  }

 private:
  double fx_, fy_, cx_, cy_, xi_, alpha_;
};

/// Extended Unified Camera Model (Khomutenko et al. 2016; basalt "eucm").
class EucmCamera final : public detail::CameraModelBase<EucmCamera> {
 public:
  EucmCamera(int width, int height, double fx, double fy, double cx, double cy, double alpha, double beta);
  CameraModelType type() const override { return CameraModelType::Eucm; }
  std::optional<Vec3> unproject(const Vec2& pixel) const override;
  std::vector<double> intrinsics() const override { return {fx_, fy_, cx_, cy_, alpha_, beta_}; }
  std::vector<double> distortion() const override { return {}; }
  double focalLength() const override { return 0.5 * (fx_ + fy_); }

  bool inDomain(const Vec3& p) const;
  template <typename T>
  void projectRaw(const T* p, T* uv) const {
    using std::sqrt;
    const T d = sqrt(beta_ * (p[0] * p[0] + p[1] * p[1]) + p[2] * p[2]);
    const T denom = alpha_ * d + (1.0 - alpha_) * p[2];
    uv[0] = fx_ * p[0] / denom + cx_;
    uv[1] = fy_ * p[1] / denom + cy_;
  }

 private:
  double fx_, fy_, cx_, cy_, alpha_, beta_;
};

}  // namespace mcvio
