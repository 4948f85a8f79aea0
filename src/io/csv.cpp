#include "mcvio/io/csv.hpp"

#include <algorithm>
#include <charconv>
#include <cmath>

#include "mcvio/core/error.hpp"

namespace mcvio {

namespace {
std::string_view trim(std::string_view s) {
  while (!s.empty() && (s.front() == ' ' || s.front() == '\t' || s.front() == '\r')) s.remove_prefix(1);
  while (!s.empty() && (s.back() == ' ' || s.back() == '\t' || s.back() == '\r')) s.remove_suffix(1);
  return s;
}
}  // namespace

TableReader::TableReader(const std::filesystem::path& path, Separator sep) : in_(path), file_(path.string()), sep_(sep) {
  if (!in_) throw Error(file_, std::filesystem::exists(path) ? "cannot open file" : "file not found");
}

std::string TableReader::where() const { return atLine(file_, line_); }

bool TableReader::next() {
  while (std::getline(in_, buffer_)) {
    ++line_;
    const std::string_view row = trim(buffer_);
    if (row.empty() || row.front() == '#' || row.front() == '%') continue;
    fields_.clear();
    if (sep_ == Separator::Comma) {
      std::size_t start = 0;
      while (true) {
        const std::size_t comma = row.find(',', start);
        fields_.push_back(trim(row.substr(start, comma == std::string_view::npos ? std::string_view::npos : comma - start)));
        if (comma == std::string_view::npos) break;
        start = comma + 1;
      }
      if (fields_.size() > 1 && fields_.back().empty()) fields_.pop_back();
    } else {
      std::size_t i = 0;
      while (i < row.size()) {
        while (i < row.size() && (row[i] == ' ' || row[i] == '\t' || row[i] == ',')) ++i;
        const std::size_t start = i;
        while (i < row.size() && row[i] != ' ' && row[i] != '\t' && row[i] != ',') ++i;
        if (i > start) fields_.push_back(row.substr(start, i - start));
      }
    }
    return true;
  }
  if (in_.bad()) throw Error(where(), "read error");
  return false;
}

double TableReader::number(std::size_t i, const char* column) const {
  const std::string_view f = fields_.at(i);
  double v = 0;
  const auto res = std::from_chars(f.data(), f.data() + f.size(), v);
  if (res.ec != std::errc() || res.ptr != f.data() + f.size())
    throw Error(where(), std::string("column ") + std::to_string(i + 1) + " (" + column + "): '" + std::string(f) +
                             "' is not a number");
  if (!std::isfinite(v))
    throw Error(where(), std::string("column ") + std::to_string(i + 1) + " (" + column + ") is not finite");
  return v;
}

std::int64_t TableReader::integer(std::size_t i, const char* column) const {
  const std::string_view f = fields_.at(i);
  std::int64_t v = 0;
  const auto res = std::from_chars(f.data(), f.data() + f.size(), v);
  if (res.ec != std::errc() || res.ptr != f.data() + f.size())
    throw Error(where(), std::string("column ") + std::to_string(i + 1) + " (" + column + "): '" + std::string(f) +
                             "' is not an integer");
  return v;
}

std::optional<std::int64_t> decimalSecondsAsNanos(std::string_view f) {
  const bool plain = !f.empty() && f.find_first_not_of("0123456789.") == std::string_view::npos &&
                     std::count(f.begin(), f.end(), '.') <= 1 && f.size() < 30;
  if (!plain) return std::nullopt;
  const std::size_t dot = f.find('.');
  const std::string_view whole = f.substr(0, dot);
  std::string frac(dot == std::string_view::npos ? std::string_view() : f.substr(dot + 1));
  // Stamps of int64 nanoseconds reach 9,223,372,036 s (the year 2262); a larger one is left to
  // the caller's range check.
  std::int64_t ns = 0;
  for (char c : whole) {
    ns = ns * 10 + (c - '0');
    if (ns > 9'223'372'035LL) return std::nullopt;
  }
  ns *= 1'000'000'000LL;
  std::int64_t fr = 0;
  int digits = 0;
  for (char c : frac) {
    if (digits == 9) {
      if (c >= '5') ++fr;  // round the tenth digit
      break;
    }
    fr = fr * 10 + (c - '0');
    ++digits;
  }
  for (; digits < 9; ++digits) fr *= 10;
  return ns + fr;
}

std::int64_t TableReader::secondsAsNanos(std::size_t i, const char* column) const {
  if (const auto ns = decimalSecondsAsNanos(fields_.at(i))) return *ns;
  const double s = number(i, column);  // signs, exponents
  if (!(std::abs(s) < 9.2e9))
    throw Error(where(), std::string("column ") + std::to_string(i + 1) + " (" + column + "): " + std::string(fields_.at(i)) +
                             " s is beyond the range of nanosecond stamps (year 2262)");
  return static_cast<std::int64_t>(std::llround(s * 1e9));
}

void TableReader::expectFields(std::size_t min, std::size_t max, const char* layout) const {
  if (fields_.size() < min || fields_.size() > max)
    throw Error(where(), "expected " + (min == max ? std::to_string(min) : std::to_string(min) + " to " + std::to_string(max)) +
                             " fields (" + layout + "), found " + std::to_string(fields_.size()) +
                             (fields_.size() < min ? " (truncated line?)" : ""));
}

}  // namespace mcvio
