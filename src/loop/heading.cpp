#include "mcvio/loop/heading.hpp"

#include <cmath>

namespace mcvio {

Mat3 rotationAboutZ(double psi) {
  const double c = std::cos(psi), s = std::sin(psi);
  Mat3 R;
  R << c, -s, 0, s, c, 0, 0, 0, 1;
  return R;
}

double headingOf(const Mat3& R) {
  const Vec3 x = R.col(0);
  if (std::hypot(x.x(), x.y()) > 0.2) return std::atan2(x.y(), x.x());
  const Vec3 y = R.col(1);
  return std::atan2(y.y(), y.x()) - M_PI / 2;
}

}  // namespace mcvio
