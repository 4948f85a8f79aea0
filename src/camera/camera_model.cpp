#include <algorithm>
#include <cmath>
#include <sstream>

#include "mcvio/camera/models.hpp"
#include "mcvio/core/error.hpp"

namespace mcvio {

std::string_view cameraModelName(CameraModelType type) {
  switch (type) {
    case CameraModelType::PinholeRadtan: return "pinhole-radtan";
    case CameraModelType::KannalaBrandt: return "kannala-brandt";
    case CameraModelType::Mei: return "mei";
    case CameraModelType::DoubleSphere: return "double-sphere";
    case CameraModelType::Eucm: return "eucm";
  }
  return "unknown";
}

std::optional<CameraModelType> parseCameraModelType(std::string_view name) {
  std::string n(name);
  std::transform(n.begin(), n.end(), n.begin(), [](unsigned char c) { return static_cast<char>(std::tolower(c)); });
  std::replace(n.begin(), n.end(), '_', '-');
  if (n == "pinhole-radtan" || n == "radtan" || n == "pinhole" || n == "radial-tangential")
    return CameraModelType::PinholeRadtan;
  if (n == "kannala-brandt" || n == "equidistant" || n == "pinhole-equi" || n == "fisheye" || n == "kb4" ||
      n == "equi")
    return CameraModelType::KannalaBrandt;
  if (n == "mei" || n == "omni" || n == "omni-radtan" || n == "unified") return CameraModelType::Mei;
  if (n == "double-sphere" || n == "ds") return CameraModelType::DoubleSphere;
  if (n == "eucm" || n == "extended-unified") return CameraModelType::Eucm;
  return std::nullopt;
}

std::vector<std::uint8_t> CameraModel::validMask() const {
  std::vector<std::uint8_t> mask(static_cast<std::size_t>(width_) * height_, 0);
  for (int y = 0; y < height_; ++y) {
    for (int x = 0; x < width_; ++x) {
      const Vec2 px(x, y);
      const auto bearing = unproject(px);
      if (!bearing) continue;
      const auto back = project(*bearing);
      if (back && (*back - px).norm() < 0.01) mask[static_cast<std::size_t>(y) * width_ + x] = 255;
    }
  }
  return mask;
}

std::string CameraModel::describe() const {
  std::ostringstream os;
  os << name() << ' ' << width_ << 'x' << height_ << " [";
  const auto in = intrinsics();
  for (std::size_t i = 0; i < in.size(); ++i) os << (i ? " " : "") << in[i];
  os << "] [";
  const auto d = distortion();
  for (std::size_t i = 0; i < d.size(); ++i) os << (i ? " " : "") << d[i];
  os << ']';
  if (fieldOfViewDeg() > 0) os << " fov " << fieldOfViewDeg() << " deg";
  return os.str();
}

namespace {

// Any model behind a lens's field of view: the model's mapping inside the image circle,
// nothing outside it.
class FovLimitedCamera final : public CameraModel {
 public:
  FovLimitedCamera(std::unique_ptr<CameraModel> inner, double fov_deg)
      : CameraModel(inner->width(), inner->height()), inner_(std::move(inner)), fov_deg_(fov_deg),
        cos_half_(std::cos(fov_deg * M_PI / 360.0)) {}
  CameraModelType type() const override { return inner_->type(); }
  std::optional<Vec2> project(const Vec3& p, Mat23* J) const override {
    if (!(p.z() >= cos_half_ * p.norm())) return std::nullopt;  // also rejects NaN
    return inner_->project(p, J);
  }
  std::optional<Vec3> unproject(const Vec2& px) const override {
    auto b = inner_->unproject(px);
    if (b && b->z() < cos_half_) return std::nullopt;
    return b;
  }
  std::vector<double> intrinsics() const override { return inner_->intrinsics(); }
  std::vector<double> distortion() const override { return inner_->distortion(); }
  double focalLength() const override { return inner_->focalLength(); }
  std::unique_ptr<CameraModel> clone() const override { return std::make_unique<FovLimitedCamera>(inner_->clone(), fov_deg_); }
  double fieldOfViewDeg() const override { return fov_deg_; }

 private:
  std::unique_ptr<CameraModel> inner_;
  double fov_deg_, cos_half_;
};

}  // namespace

std::unique_ptr<CameraModel> limitFieldOfView(std::unique_ptr<CameraModel> model, double fov_deg) {
  if (!(fov_deg > 0.0 && fov_deg <= 360.0))
    throw Error(std::string(model->name()), "field of view " + std::to_string(fov_deg) + " deg is not in (0, 360]");
  return std::make_unique<FovLimitedCamera>(std::move(model), fov_deg);
}

std::unique_ptr<CameraModel> makeCameraModel(CameraModelType type, const std::vector<double>& in,
                                             const std::vector<double>& d, int width, int height) {
  const std::string model(cameraModelName(type));
  auto need = [&](const std::vector<double>& v, std::initializer_list<std::size_t> sizes, const char* what,
                  const char* names) {
    if (std::find(sizes.begin(), sizes.end(), v.size()) == sizes.end())
      throw Error(model, std::string(what) + " has " + std::to_string(v.size()) + " values, expected " + names);
  };
  if (width <= 0 || height <= 0)
    throw Error(model, "image size " + std::to_string(width) + "x" + std::to_string(height) + " is not positive");
  for (double v : in)
    if (!std::isfinite(v)) throw Error(model, "intrinsics contain a non-finite value");
  for (double v : d)
    if (!std::isfinite(v)) throw Error(model, "distortion contains a non-finite value");
  std::unique_ptr<CameraModel> cam;
  switch (type) {
    case CameraModelType::PinholeRadtan: {
      need(in, {4}, "intrinsics", "4 [fx fy cx cy]");
      need(d, {0, 4, 5}, "distortion", "0, 4 [k1 k2 p1 p2] or 5 [k1 k2 p1 p2 k3]");
      std::array<double, 5> k{0, 0, 0, 0, 0};
      std::copy(d.begin(), d.end(), k.begin());
      cam = std::make_unique<PinholeRadtanCamera>(width, height, in[0], in[1], in[2], in[3], k);
      break;
    }
    case CameraModelType::KannalaBrandt:
      need(in, {4}, "intrinsics", "4 [fx fy cx cy]");
      need(d, {4}, "distortion", "4 [k1 k2 k3 k4]");
      cam = std::make_unique<KannalaBrandtCamera>(width, height, in[0], in[1], in[2], in[3],
                                                  std::array<double, 4>{d[0], d[1], d[2], d[3]});
      break;
    case CameraModelType::Mei:
      need(in, {5}, "intrinsics", "5 [xi fx fy cx cy]");
      need(d, {0, 4}, "distortion", "0 or 4 [k1 k2 p1 p2]");
      cam = std::make_unique<MeiCamera>(width, height, in[0], in[1], in[2], in[3], in[4],
                                        d.empty() ? std::array<double, 4>{0, 0, 0, 0}
                                                  : std::array<double, 4>{d[0], d[1], d[2], d[3]});
      break;
    case CameraModelType::DoubleSphere:
      need(in, {6}, "intrinsics", "6 [fx fy cx cy xi alpha]");
      need(d, {0}, "distortion", "none");
      if (in[5] < 0 || in[5] > 1) throw Error(model, "alpha must lie in [0, 1]");
      cam = std::make_unique<DoubleSphereCamera>(width, height, in[0], in[1], in[2], in[3], in[4], in[5]);
      break;
    case CameraModelType::Eucm:
      need(in, {6}, "intrinsics", "6 [fx fy cx cy alpha beta]");
      need(d, {0}, "distortion", "none");
      if (in[4] < 0 || in[4] > 1) throw Error(model, "alpha must lie in [0, 1]");
      if (in[5] <= 0) throw Error(model, "beta must be positive");
      cam = std::make_unique<EucmCamera>(width, height, in[0], in[1], in[2], in[3], in[4], in[5]);
      break;
  }
  const auto fi = type == CameraModelType::Mei ? 1u : 0u;
  if (in[fi] <= 0 || in[fi + 1] <= 0) throw Error(model, "focal lengths must be positive");
  return cam;
}

namespace detail {

std::optional<Vec2> radtanUndistort(const std::array<double, 5>& k, const Vec2& md) {
  // Newton with the distortion's Jacobian written out (it is symmetric: d xd / dy = d yd / dx).
  double x = md.x(), y = md.y();
  for (int it = 0; it < 30; ++it) {
    const double x2 = x * x, y2 = y * y, xy = x * y, r2 = x2 + y2;
    const double radial = 1.0 + r2 * (k[0] + r2 * (k[1] + r2 * k[4]));
    const double q = k[0] + r2 * (2.0 * k[1] + r2 * 3.0 * k[4]);  // d radial / d r2
    const double rx = x * radial + 2.0 * k[2] * xy + k[3] * (r2 + 2.0 * x2) - md.x();
    const double ry = y * radial + k[2] * (r2 + 2.0 * y2) + 2.0 * k[3] * xy - md.y();
    if (rx * rx + ry * ry < 1e-26) return Vec2(x, y);
    const double jxx = radial + 2.0 * x2 * q + 2.0 * k[2] * y + 6.0 * k[3] * x;
    const double jyy = radial + 2.0 * y2 * q + 6.0 * k[2] * y + 2.0 * k[3] * x;
    const double jxy = 2.0 * xy * q + 2.0 * k[2] * x + 2.0 * k[3] * y;
    const double det = jxx * jyy - jxy * jxy;
    if (!(det > 1e-12)) return std::nullopt;  // folded region: no unique inverse
    x -= (jyy * rx - jxy * ry) / det;
    y -= (jxx * ry - jxy * rx) / det;
    if (!std::isfinite(x) || !std::isfinite(y)) return std::nullopt;
  }
  Vec2 check;
  radtanDistort(k, x, y, check.x(), check.y());
  if ((check - md).norm() < 1e-11) return Vec2(x, y);
  return std::nullopt;
}

double radtanMaxRadius(const std::array<double, 5>& k) {
  auto slope = [&](double r) {
    const double r2 = r * r;
    return 1.0 + r2 * (3.0 * k[0] + r2 * (5.0 * k[1] + r2 * 7.0 * k[4]));
  };
  // Scan outwards to a normalised radius of 20 (87 degrees off-axis), then bisect the first sign change.
  double prev = 0.0;
  for (double r = 1e-3; r <= 20.0; r += 1e-3) {
    if (slope(r) <= 0.0) {
      double lo = prev, hi = r;
      for (int i = 0; i < 60; ++i) {
        const double mid = 0.5 * (lo + hi);
        (slope(mid) > 0.0 ? lo : hi) = mid;
      }
      return lo;
    }
    prev = r;
  }
  return std::numeric_limits<double>::infinity();
}

}  // namespace detail

// ---- pinhole-radtan ------------------------------------------------------------------------

PinholeRadtanCamera::PinholeRadtanCamera(int width, int height, double fx, double fy, double cx, double cy,
                                         const std::array<double, 5>& k)
    : CameraModelBase(width, height), fx_(fx), fy_(fy), cx_(cx), cy_(cy), k_(k), has_k3_(k[4] != 0.0),
      r_max_(detail::radtanMaxRadius(k)) {}

std::vector<double> PinholeRadtanCamera::distortion() const {
  if (has_k3_) return {k_[0], k_[1], k_[2], k_[3], k_[4]};
  if (k_[0] == 0 && k_[1] == 0 && k_[2] == 0 && k_[3] == 0) return {};
  return {k_[0], k_[1], k_[2], k_[3]};
}

bool PinholeRadtanCamera::inDomain(const Vec3& p) const {
  if (!(p.z() > 1e-9 * p.norm())) return false;
  return std::hypot(p.x(), p.y()) / p.z() < r_max_;
}

std::optional<Vec3> PinholeRadtanCamera::unproject(const Vec2& px) const {
  if (!px.allFinite()) return std::nullopt;
  const auto m = detail::radtanUndistort(k_, Vec2((px.x() - cx_) / fx_, (px.y() - cy_) / fy_));
  if (!m || m->norm() >= r_max_) return std::nullopt;
  return Vec3(m->x(), m->y(), 1.0).normalized();
}

// ---- Kannala-Brandt ------------------------------------------------------------------------

KannalaBrandtCamera::KannalaBrandtCamera(int width, int height, double fx, double fy, double cx, double cy,
                                         const std::array<double, 4>& k)
    : CameraModelBase(width, height), fx_(fx), fy_(fy), cx_(cx), cy_(cy), k_(k), theta_max_(M_PI) {
  // theta_d(theta) must increase for the model to be invertible; stop where it turns.
  auto slope = [&](double t) {
    const double t2 = t * t;
    return 1.0 + t2 * (3 * k[0] + t2 * (5 * k[1] + t2 * (7 * k[2] + t2 * 9 * k[3])));
  };
  for (double t = 1e-3; t <= M_PI; t += 1e-3) {
    if (slope(t) <= 0.0) {
      double lo = t - 1e-3, hi = t;
      for (int i = 0; i < 60; ++i) {
        const double mid = 0.5 * (lo + hi);
        (slope(mid) > 0.0 ? lo : hi) = mid;
      }
      theta_max_ = lo;
      break;
    }
  }
}

bool KannalaBrandtCamera::inDomain(const Vec3& p) const {
  const double r = std::hypot(p.x(), p.y());
  if (r == 0.0 && p.z() <= 0.0) return false;  // the axis behind the camera has no direction
  return std::atan2(r, p.z()) < theta_max_;
}

std::optional<Vec3> KannalaBrandtCamera::unproject(const Vec2& px) const {
  if (!px.allFinite()) return std::nullopt;
  const Vec2 m((px.x() - cx_) / fx_, (px.y() - cy_) / fy_);
  const double theta_d = m.norm();
  if (theta_d < 1e-15) return Vec3(0, 0, 1);
  auto f = [&](double t) {
    const double t2 = t * t;
    return t * (1.0 + t2 * (k_[0] + t2 * (k_[1] + t2 * (k_[2] + t2 * k_[3]))));
  };
  if (theta_d >= f(theta_max_)) return std::nullopt;
  // Newton from theta = theta_d, safeguarded by the bracket [0, theta_max]; it stops on the
  // residual (a few ulps of theta_d). Stopping on the step instead let a converged iterate that
  // rounding put on a bracket's end fall back to bisection: 10 iterations on average, up to 48.
  double lo = 0.0, hi = theta_max_, t = std::min(theta_d, theta_max_ * 0.999);
  const double tolerance = 1e-15 * std::max(1.0, theta_d);
  for (int it = 0; it < 60; ++it) {
    const double e = f(t) - theta_d;
    if (std::abs(e) <= tolerance) break;
    if (e > 0) hi = t; else lo = t;
    const double t2 = t * t;
    const double df = 1.0 + t2 * (3 * k_[0] + t2 * (5 * k_[1] + t2 * (7 * k_[2] + t2 * 9 * k_[3])));
    double next = t - e / df;
    if (!(next >= lo && next <= hi)) next = 0.5 * (lo + hi);
    if (next == t) break;
    t = next;
  }
  const double s = std::sin(t) / theta_d;
  return Vec3(s * m.x(), s * m.y(), std::cos(t));
}

// ---- MEI -----------------------------------------------------------------------------------

MeiCamera::MeiCamera(int width, int height, double xi, double fx, double fy, double cx, double cy,
                     const std::array<double, 4>& k)
    : CameraModelBase(width, height), xi_(xi), fx_(fx), fy_(fy), cx_(cx), cy_(cy), k_{k[0], k[1], k[2], k[3], 0.0},
      r_max_(detail::radtanMaxRadius(k_)) {}

bool MeiCamera::inDomain(const Vec3& p) const {
  // The ray from the shifted centre must hit the sphere point first: z/|p| > -min(xi, 1/xi).
  const double rho = p.norm();
  if (rho == 0.0) return false;
  const double limit = xi_ > 1.0 ? 1.0 / xi_ : xi_;
  if (!(p.z() > -limit * rho + 1e-12 * rho)) return false;
  const double denom = p.z() + xi_ * rho;
  return std::hypot(p.x(), p.y()) / denom < r_max_;
}

std::optional<Vec3> MeiCamera::unproject(const Vec2& px) const {
  if (!px.allFinite()) return std::nullopt;
  const auto m = detail::radtanUndistort(k_, Vec2((px.x() - cx_) / fx_, (px.y() - cy_) / fy_));
  if (!m || m->norm() >= r_max_) return std::nullopt;
  const double r2 = m->squaredNorm();
  const double disc = 1.0 + (1.0 - xi_ * xi_) * r2;
  if (disc < 0.0) return std::nullopt;
  const double factor = (xi_ + std::sqrt(disc)) / (1.0 + r2);
  Vec3 b(factor * m->x(), factor * m->y(), factor - xi_);
  if (!inDomain(b)) return std::nullopt;
  return b.normalized();
}

// ---- Double Sphere -------------------------------------------------------------------------

DoubleSphereCamera::DoubleSphereCamera(int width, int height, double fx, double fy, double cx, double cy, double xi,
                                       double alpha)
    : CameraModelBase(width, height), fx_(fx), fy_(fy), cx_(cx), cy_(cy), xi_(xi), alpha_(alpha) {}

bool DoubleSphereCamera::inDomain(const Vec3& p) const {
  // Validity test of the DS paper, eq. (43).
  const double w1 = alpha_ <= 0.5 ? alpha_ / (1.0 - alpha_) : (1.0 - alpha_) / alpha_;
  const double w2 = (w1 + xi_) / std::sqrt(2.0 * w1 * xi_ + xi_ * xi_ + 1.0);
  const double d1 = p.norm();
  return d1 > 0.0 && p.z() > -w2 * d1;
}

std::optional<Vec3> DoubleSphereCamera::unproject(const Vec2& px) const {
  if (!px.allFinite()) return std::nullopt;
  const double mx = (px.x() - cx_) / fx_, my = (px.y() - cy_) / fy_;
  const double r2 = mx * mx + my * my;
  if (alpha_ > 0.5 && r2 > 1.0 / (2.0 * alpha_ - 1.0)) return std::nullopt;
  const double mz = (1.0 - alpha_ * alpha_ * r2) / (alpha_ * std::sqrt(1.0 - (2.0 * alpha_ - 1.0) * r2) + 1.0 - alpha_);
  const double disc = mz * mz + (1.0 - xi_ * xi_) * r2;
  if (disc < 0.0) return std::nullopt;
  const double k = (mz * xi_ + std::sqrt(disc)) / (mz * mz + r2);
  Vec3 b(k * mx, k * my, k * mz - xi_);
  if (!b.allFinite() || !inDomain(b)) return std::nullopt;
  return b.normalized();
}

// ---- EUCM ----------------------------------------------------------------------------------

EucmCamera::EucmCamera(int width, int height, double fx, double fy, double cx, double cy, double alpha, double beta)
    : CameraModelBase(width, height), fx_(fx), fy_(fy), cx_(cx), cy_(cy), alpha_(alpha), beta_(beta) {}

bool EucmCamera::inDomain(const Vec3& p) const {
  const double rho = std::hypot(p.x(), p.y());
  const double d = std::sqrt(beta_ * rho * rho + p.z() * p.z());
  if (!(alpha_ * d + (1.0 - alpha_) * p.z() > 0.0)) return false;
  if (alpha_ <= 0.5) return true;
  // Beyond this angle the projection folds back (the image radius reaches 1/sqrt(beta(2a-1))).
  return p.z() > -(1.0 - alpha_) * std::sqrt(beta_ / (2.0 * alpha_ - 1.0)) * rho;
}

std::optional<Vec3> EucmCamera::unproject(const Vec2& px) const {
  if (!px.allFinite()) return std::nullopt;
  const double mx = (px.x() - cx_) / fx_, my = (px.y() - cy_) / fy_;
  const double r2 = mx * mx + my * my;
  const double g = 1.0 - (2.0 * alpha_ - 1.0) * beta_ * r2;
  if (g < 0.0) return std::nullopt;
  const double mz = (1.0 - beta_ * alpha_ * alpha_ * r2) / (alpha_ * std::sqrt(g) + (1.0 - alpha_));
  Vec3 b(mx, my, mz);
  if (!inDomain(b)) return std::nullopt;
  return b.normalized();
}

}  // namespace mcvio
