#pragma once
// Shared by the fuzz targets. Each target defines LLVMFuzzerTestOneInput; built with clang's
// libFuzzer (MCVIO_BUILD_FUZZERS=ON) it searches for inputs, built with any compiler it links
// replay_main.cpp instead and runs the files of its corpus once (a ctest per target), so the
// inputs found once keep being checked in every CI run.
//
// The contract every reader must keep, whatever the bytes: return a result or throw
// mcvio::Error (whose message names the file, line or key). Any other exception, a crash, a
// sanitizer report, a hang or an allocation far beyond the input's size is a finding.
#include <cstddef>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <exception>
#include <filesystem>
#include <fstream>
#include <string>
#include <system_error>
#include <typeinfo>

#include <unistd.h>

#include "mcvio/core/error.hpp"

namespace mcvio::fuzz {

/// The process's own folder under the temporary directory (several fuzzing processes may run
/// side by side), removed when the process exits normally: a replay in every test run would
/// otherwise leave one behind each time. A crash leaves it, with the input that caused it.
class ScratchRoot {
 public:
  ScratchRoot() : path_(std::filesystem::temp_directory_path() / ("mcvio-fuzz-" + std::to_string(::getpid()))) {}
  ~ScratchRoot() {
    std::error_code ignored;
    std::filesystem::remove_all(path_, ignored);
  }
  ScratchRoot(const ScratchRoot&) = delete;
  ScratchRoot& operator=(const ScratchRoot&) = delete;
  const std::filesystem::path& path() const { return path_; }

 private:
  std::filesystem::path path_;
};

/// A folder of this process's own (`name` under it, where given).
inline std::filesystem::path scratchDir(const std::string& name = "") {
  static const ScratchRoot root;
  auto d = root.path();
  if (!name.empty()) d /= name;
  std::filesystem::create_directories(d);
  return d;
}

/// Writes `size` bytes to `path` (its folder made if missing), replacing what was there.
inline void writeBytes(const std::filesystem::path& path, const void* data, std::size_t size) {
  std::filesystem::create_directories(path.parent_path());
  std::ofstream out(path, std::ios::binary | std::ios::trunc);
  out.write(static_cast<const char*>(data), static_cast<std::streamsize>(size));
}

/// The input written to a file of this process's own (readers take paths), named with
/// `extension` where the reader looks at it.
inline std::filesystem::path inputFile(const std::uint8_t* data, std::size_t size,
                                       const std::string& extension = ".txt", const std::string& stem = "input") {
  static const std::filesystem::path dir = scratchDir();
  const auto path = dir / (stem + extension);
  writeBytes(path, data, size);
  return path;
}

[[noreturn]] inline void finding(const char* what) {
  std::fprintf(stderr, "FUZZ FINDING: %s\n", what);
  std::abort();
}

/// Runs `f`; mcvio::Error is an accepted answer to bad bytes, anything else aborts.
template <typename F>
void expectOnlyMcvioErrors(F&& f) {
  try {
    f();
  } catch (const mcvio::Error&) {
  } catch (const std::exception& e) {
    std::fprintf(stderr, "FUZZ FINDING: %s escaped instead of mcvio::Error: %s\n", typeid(e).name(), e.what());
    std::abort();
  } catch (...) {
    finding("a non-std exception escaped");
  }
}

}  // namespace mcvio::fuzz
