#pragma once
// Helpers shared by the test binaries.
#include <unistd.h>
#include <algorithm>
#include <cstddef>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <random>
#include <string>
#include <vector>

namespace mcvio::test {

/// Built with AddressSanitizer (MCVIO_SANITIZE, the fuzzers' build), as the compiler itself
/// says. Some scenario tests repeat one check over several seeds; under the sanitizers, which
/// make the estimator ~9 times slower and are there for memory and undefined behaviour, not for
/// the figures, they run the first of them only (the release stage runs every one):
/// `sanitizedCount(n, k)` is k there, n otherwise.
#if defined(__SANITIZE_ADDRESS__)
constexpr bool kSanitized = true;
#elif defined(__has_feature)
#if __has_feature(address_sanitizer)
constexpr bool kSanitized = true;
#else
constexpr bool kSanitized = false;
#endif
#else
constexpr bool kSanitized = false;
#endif
constexpr std::size_t sanitizedCount(std::size_t all, std::size_t under_sanitizers) {
  return kSanitized ? std::min(all, under_sanitizers) : all;
}

/// ../shared/data (or $MCVIO_DATA); empty path if absent.
inline std::filesystem::path sharedData() {
  if (const char* env = std::getenv("MCVIO_DATA"); env && *env) return env;
  std::filesystem::path p(MCVIO_DEFAULT_DATA_DIR);
  return std::filesystem::exists(p) ? p : std::filesystem::path();
}

/// Path under the shared data, or "" when absent (callers GTEST_SKIP with the message).
inline std::filesystem::path sharedFile(const std::string& rel) {
  const auto root = sharedData();
  if (root.empty()) return {};
  const auto p = root / rel;
  return std::filesystem::exists(p) ? p : std::filesystem::path();
}

#define MCVIO_REQUIRE_SHARED(var, rel)                                                          \
  const auto var = ::mcvio::test::sharedFile(rel);                                             \
  if (var.empty()) GTEST_SKIP() << "shared data '" << (rel)                                     \
                                << "' not found (set MCVIO_DATA or place ../shared beside the " \
                                   "checkout); skipping"

inline std::filesystem::path testData(const std::string& rel) { return std::filesystem::path(MCVIO_TEST_DATA_DIR) / rel; }

/// Removes, when the test binary exits, every directory tempDir() made — a simulated dataset is
/// ~100 MB and CI runs the suite many times. MCVIO_KEEP_TEST_DATA=1 keeps them for inspection.
struct TempDirRegistry {
  std::vector<std::filesystem::path> dirs;
  ~TempDirRegistry() {
    if (const char* keep = std::getenv("MCVIO_KEEP_TEST_DATA"); keep && *keep && *keep != '0') return;
    std::error_code ec;
    for (const auto& d : dirs) std::filesystem::remove_all(d, ec);
  }
  static TempDirRegistry& instance() {
    static TempDirRegistry r;
    return r;
  }
};

/// A fresh, empty temporary directory for one test; removed when the binary exits.
inline std::filesystem::path tempDir(const std::string& name) {
  auto p = std::filesystem::temp_directory_path() / ("mcvio_test_" + name + "_" + std::to_string(::getpid()));
  std::filesystem::remove_all(p);
  std::filesystem::create_directories(p);
  auto& reg = TempDirRegistry::instance().dirs;
  if (std::find(reg.begin(), reg.end(), p) == reg.end()) reg.push_back(p);
  return p;
}

inline void writeFile(const std::filesystem::path& p, const std::string& text) {
  std::filesystem::create_directories(p.parent_path());
  std::ofstream(p) << text;
}

/// The whole file, byte for byte (empty if it cannot be read).
inline std::string readFile(const std::filesystem::path& p) {
  std::ifstream in(p, std::ios::binary);
  return {std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>()};
}

}  // namespace mcvio::test
