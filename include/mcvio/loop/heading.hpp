#pragma once
// Turns about the vertical (world z), which is what loop closure corrects: gravity holds
// roll and pitch.
#include "mcvio/core/geometry.hpp"

namespace mcvio {

/// The rotation by psi about z.
Mat3 rotationAboutZ(double psi);

/// The turn about world z of a rotation whose roll and pitch are taken away: the angle of
/// R's x column projected on the horizontal, or of its y column where x is nearly vertical.
double headingOf(const Mat3& R);

}  // namespace mcvio
