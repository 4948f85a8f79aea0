#pragma once
// A minimal test harness for the front-end core, whose tests must build where only a C++
// compiler and nvcc exist (no GoogleTest). Prints one line per test and a closing
// "N passed, N failed" line; exit status 1 on any failure. A test may skip with a reason.
#include <cmath>
#include <cstdio>
#include <cstring>
#include <exception>
#include <functional>
#include <sstream>
#include <string>
#include <vector>

namespace mini_test {

struct Case {
  const char* name;
  std::function<void()> fn;
};
inline std::vector<Case>& registry() {
  static std::vector<Case> r;
  return r;
}
inline int& failures() {
  static int f = 0;
  return f;
}
inline std::string& skipReason() {
  static std::string s;
  return s;
}
struct Registrar {
  Registrar(const char* n, std::function<void()> f) { registry().push_back({n, std::move(f)}); }
};

inline int runAll(int argc, char** argv) {
  int passed = 0, failed = 0, skipped = 0;
  for (const auto& c : registry()) {
    if (argc > 1 && std::strstr(c.name, argv[1]) == nullptr) continue;
    failures() = 0;
    skipReason().clear();
    try {
      c.fn();
    } catch (const std::exception& e) {  // a test that throws fails, and the others still run
      std::printf("  exception: %s\n", e.what());
      ++failures();
    }
    if (!skipReason().empty()) {
      std::printf("[ SKIPPED ] %s: %s\n", c.name, skipReason().c_str());
      ++skipped;
    } else if (failures() == 0) {
      std::printf("[      OK ] %s\n", c.name);
      ++passed;
    } else {
      std::printf("[  FAILED ] %s\n", c.name);
      ++failed;
    }
  }
  std::printf("%d passed, %d failed, %d skipped\n", passed, failed, skipped);
  return failed == 0 ? 0 : 1;
}

}  // namespace mini_test

#define MT_CONCAT2(a, b) a##b
#define MT_CONCAT(a, b) MT_CONCAT2(a, b)
#define TEST_CASE(name)                                                                        \
  static void MT_CONCAT(mt_fn_, __LINE__)();                                                   \
  static mini_test::Registrar MT_CONCAT(mt_reg_, __LINE__)(name, MT_CONCAT(mt_fn_, __LINE__)); \
  static void MT_CONCAT(mt_fn_, __LINE__)()

#define CHECK_MSG(cond, msg)                                                                         \
  do {                                                                                               \
    if (!(cond)) {                                                                                   \
      std::ostringstream mt_os;                                                                      \
      mt_os << msg;                                                                                  \
      std::printf("  %s:%d: check failed: %s %s\n", __FILE__, __LINE__, #cond, mt_os.str().c_str()); \
      ++mini_test::failures();                                                                       \
    }                                                                                                \
  } while (0)
#define CHECK(cond) CHECK_MSG(cond, "")
#define CHECK_NEAR(a, b, tol)                                                    \
  CHECK_MSG(std::fabs(static_cast<double>(a) - static_cast<double>(b)) <= (tol), \
            "(" << (a) << " vs " << (b) << ", tol " << (tol) << ")")
// Passes when `expr` throws an exception whose what() contains `needle`.
#define CHECK_THROWS_WITH(expr, needle)                                      \
  do {                                                                       \
    std::string mt_what;                                                     \
    try {                                                                    \
      (void)(expr);                                                          \
    } catch (const std::exception& mt_e) {                                   \
      mt_what = mt_e.what();                                                 \
    }                                                                        \
    CHECK_MSG(mt_what.find(needle) != std::string::npos,                     \
              "threw \"" << mt_what << "\", wanted \"" << (needle) << "\""); \
  } while (0)
#define SKIP(reason)                  \
  do {                                \
    mini_test::skipReason() = reason; \
    return;                           \
  } while (0)
#define MINI_TEST_MAIN                    \
  int main(int argc, char** argv) {       \
    return mini_test::runAll(argc, argv); \
  }
