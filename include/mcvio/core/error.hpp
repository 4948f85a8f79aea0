#pragma once
// Errors at the edges (files, configs, sensor streams) carry what went wrong and where:
// a file and line, a config key, a timestamp. The message is "<where>: <what>".
#include <cstddef>
#include <stdexcept>
#include <string>

#include "mcvio/core/time.hpp"

namespace mcvio {

class Error : public std::runtime_error {
 public:
  Error(std::string where, const std::string& what)
      : std::runtime_error(where.empty() ? what : where + ": " + what), where_(std::move(where)) {}
  const std::string& where() const { return where_; }

 private:
  std::string where_;
};

/// "path:line"
std::string atLine(const std::string& file, std::size_t line);
/// "path: key 'a.b.c' (line N)"; line 0 means unknown.
std::string atKey(const std::string& file, const std::string& key, std::size_t line = 0);
/// "path: t=1403715273.262142976 s"
std::string atTime(const std::string& source, Timestamp t);

}  // namespace mcvio
