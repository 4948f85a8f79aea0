#pragma once
// Camera models behind one interface. Everything is expressed with unit bearings, not
// normalised image planes, so fields of view beyond 180 degrees work where a model allows it.
//
// Parameter order of each model (the `intrinsics` and `distortion` lists of the config):
//   pinhole-radtan  intrinsics [fx fy cx cy]          distortion [k1 k2 p1 p2 (k3)] or []
//   kannala-brandt  intrinsics [fx fy cx cy]          distortion [k1 k2 k3 k4]
//   mei             intrinsics [xi fx fy cx cy]       distortion [k1 k2 p1 p2]
//   double-sphere   intrinsics [fx fy cx cy xi alpha] distortion []
//   eucm            intrinsics [fx fy cx cy alpha beta] distortion []
#include <cstdint>
#include <memory>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "mcvio/core/geometry.hpp"

namespace mcvio {

enum class CameraModelType { PinholeRadtan, KannalaBrandt, Mei, DoubleSphere, Eucm };

/// Canonical name ("pinhole-radtan", ...).
std::string_view cameraModelName(CameraModelType type);
/// Accepts the canonical names and common aliases (radtan, equidistant, fisheye, kb4, omni,
/// unified, ds, ...). Returns nullopt for an unknown name.
std::optional<CameraModelType> parseCameraModelType(std::string_view name);

class CameraModel {
 public:
  virtual ~CameraModel() = default;

  virtual CameraModelType type() const = 0;
  std::string_view name() const { return cameraModelName(type()); }
  int width() const { return width_; }
  int height() const { return height_; }

  /// Pixel of a point in the camera frame, or nullopt if the point is outside the model's
  /// domain (behind a pinhole camera, past a fisheye's maximum angle, non-finite). The point
  /// need not fall inside the image. J, if given, receives d(pixel)/d(point).
  virtual std::optional<Vec2> project(const Vec3& p_cam, Mat23* J = nullptr) const = 0;
  /// Unit bearing of a pixel, or nullopt if no ray of the model maps there.
  virtual std::optional<Vec3> unproject(const Vec2& pixel) const = 0;

  virtual std::vector<double> intrinsics() const = 0;
  virtual std::vector<double> distortion() const = 0;
  /// Mean focal length in pixels: converts angles on the bearing sphere to "pixels".
  virtual double focalLength() const = 0;
  virtual std::unique_ptr<CameraModel> clone() const = 0;
  /// The lens's field of view [deg] when one limits the model (limitFieldOfView), else 0: the
  /// model's whole domain.
  virtual double fieldOfViewDeg() const { return 0.0; }

  bool inImage(const Vec2& pixel, double border = 0.0) const {
    return pixel.x() >= border && pixel.y() >= border && pixel.x() <= width_ - 1 - border &&
           pixel.y() <= height_ - 1 - border;
  }
  /// width*height bytes, 255 where a pixel has a ray that projects back onto it (to 0.01 px),
  /// 0 elsewhere (the black border of a fisheye, the fold of a strong distortion).
  std::vector<std::uint8_t> validMask() const;
  /// One line for people: "pinhole-radtan 752x480 [458.654 ...] [-0.283 ...]".
  std::string describe() const;

 protected:
  CameraModel(int width, int height) : width_(width), height_(height) {}
  CameraModel(const CameraModel&) = default;
  CameraModel& operator=(const CameraModel&) = default;

 private:
  int width_, height_;
};

using CameraModelPtr = std::shared_ptr<const CameraModel>;

/// Builds a model from config-style parameter lists; throws mcvio::Error on a wrong count or
/// a non-positive focal length / image size (the message names the model and the list).
std::unique_ptr<CameraModel> makeCameraModel(CameraModelType type, const std::vector<double>& intrinsics,
                                             const std::vector<double>& distortion, int width, int height);

/// `model` restricted to rays within fov_deg / 2 of its optical axis (+z): the image circle of
/// the lens. A projection model is valid far past what a lens delivers (Kannala-Brandt's
/// polynomial up to 180 degrees off the axis, i.e. a 360-degree view, on every pixel of the
/// sensor); a 190-degree fisheye's image ends at 95 degrees, and pixels beyond it are black.
/// Rays outside have no pixel, pixels outside no ray, so validMask() excludes them. Throws
/// mcvio::Error unless 0 < fov_deg <= 360.
std::unique_ptr<CameraModel> limitFieldOfView(std::unique_ptr<CameraModel> model, double fov_deg);

}  // namespace mcvio
