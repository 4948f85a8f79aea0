#pragma once
// Line-oriented text tables (CSV and whitespace-separated) with file:line in every error.
#include <cstdint>
#include <filesystem>
#include <fstream>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

namespace mcvio {

/// Plain decimal seconds ("1311868164.363181": digits and at most one dot) as exact
/// nanoseconds, the tenth decimal rounded; nullopt for anything else (signs, exponents).
std::optional<std::int64_t> decimalSecondsAsNanos(std::string_view text);

class TableReader {
 public:
  enum class Separator { Comma, Whitespace };
  /// Throws mcvio::Error if the file cannot be opened.
  TableReader(const std::filesystem::path& path, Separator sep);

  /// Next data row (blank lines and lines starting with '#' or '%' are skipped); false at
  /// the end of the file. A trailing empty field ("a,b,") is dropped.
  bool next();
  const std::vector<std::string_view>& fields() const { return fields_; }
  std::size_t size() const { return fields_.size(); }
  std::size_t line() const { return line_; }
  const std::string& file() const { return file_; }
  std::string where() const;

  /// Field i as a number; errors name the column and the text.
  double number(std::size_t i, const char* column) const;
  std::int64_t integer(std::size_t i, const char* column) const;
  /// A time in decimal seconds ("1311868164.363181") as exact nanoseconds: parsing through a
  /// double would round Unix-epoch stamps to 256 ns.
  std::int64_t secondsAsNanos(std::size_t i, const char* column) const;
  std::string_view text(std::size_t i) const { return fields_.at(i); }
  /// Throws unless the row has between min and max fields.
  void expectFields(std::size_t min, std::size_t max, const char* layout) const;

 private:
  std::ifstream in_;
  std::string file_, buffer_;
  Separator sep_;
  std::size_t line_ = 0;
  std::vector<std::string_view> fields_;
};

}  // namespace mcvio
