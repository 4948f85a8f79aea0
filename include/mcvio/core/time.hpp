#pragma once
// Time inside mcvio is int64 nanoseconds since an arbitrary epoch (EuRoC uses Unix time).
// Seconds appear only in TUM files and in text for people.
#include <cmath>
#include <cstdint>
#include <string>

namespace mcvio {

using Timestamp = std::int64_t;  ///< nanoseconds
using Duration = std::int64_t;   ///< nanoseconds

constexpr Duration kNanosPerSecond = 1'000'000'000;

/// Nanoseconds to seconds (double keeps ~0.1 us resolution at Unix-epoch magnitudes).
constexpr double toSeconds(Duration ns) { return static_cast<double>(ns) * 1e-9; }

/// Seconds to nanoseconds, rounded to the nearest nanosecond.
inline Timestamp fromSeconds(double s) { return static_cast<Timestamp>(std::llround(s * 1e9)); }

constexpr Duration fromMillis(double ms) { return static_cast<Duration>(ms * 1e6); }
constexpr double toMillis(Duration ns) { return static_cast<double>(ns) * 1e-6; }

/// "1403715273.262142976" — exact, for messages and TUM output.
std::string formatSeconds(Timestamp ns);

}  // namespace mcvio
