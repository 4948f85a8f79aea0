#include "mcvio/core/error.hpp"

#include <cstdio>

namespace mcvio {

std::string formatSeconds(Timestamp ns) {
  const bool negative = ns < 0;
  const auto abs_ns = negative ? -static_cast<unsigned long long>(ns) : static_cast<unsigned long long>(ns);
  char buf[48];
  std::snprintf(buf, sizeof buf, "%s%llu.%09llu", negative ? "-" : "", abs_ns / 1000000000ULL,
                abs_ns % 1000000000ULL);
  return buf;
}

std::string atLine(const std::string& file, std::size_t line) { return file + ":" + std::to_string(line); }

std::string atKey(const std::string& file, const std::string& key, std::size_t line) {
  std::string s = file + ": key '" + key + "'";
  if (line > 0) s += " (line " + std::to_string(line) + ")";
  return s;
}

std::string atTime(const std::string& source, Timestamp t) { return source + ": t=" + formatSeconds(t) + " s"; }

}  // namespace mcvio
