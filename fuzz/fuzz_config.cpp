// mcvio's YAML config: parseConfig on any text. What it accepts must survive the way back:
// written out (every option) and read again it must be accepted and write the same text,
// or `mcvio config import` would write configs mcvio refuses or reads differently. Numbers
// may move in their last bits: a rotation is kept as a unit quaternion and written as a
// matrix, so a matrix that is orthonormal only to rounding comes back rounded differently.
#include <cmath>
#include <cstdlib>
#include <cstring>

#include "fuzz_support.hpp"
#include "mcvio/io/config.hpp"

namespace {

// The same text but for numbers, which must agree to 1e-12 (relative, or absolute near 0).
bool sameUpToRounding(const std::string& a, const std::string& b) {
  const char *p = a.c_str(), *q = b.c_str();
  auto numberStart = [](const char* s) {
    return std::isdigit(static_cast<unsigned char>(*s)) ||
           ((*s == '-' || *s == '.') && std::isdigit(static_cast<unsigned char>(s[1])));
  };
  while (*p && *q) {
    if (numberStart(p) && numberStart(q)) {
      char *pe = nullptr, *qe = nullptr;
      const double x = std::strtod(p, &pe), y = std::strtod(q, &qe);
      if (!(std::abs(x - y) <= 1e-12 * std::max(1.0, std::abs(x))) && !(x == y)) return false;
      p = pe, q = qe;
    } else if (*p++ != *q++) {
      return false;
    }
  }
  return *p == *q;
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string text(reinterpret_cast<const char*>(data), size);
  mcvio::fuzz::expectOnlyMcvioErrors([&] {
    const mcvio::Config cfg = mcvio::parseConfig(text, "fuzz.yaml");
    for (const auto& cam : cfg.cameras)
      if (!cam.makeModel()) mcvio::fuzz::finding("an accepted camera gives no model");
    const std::string written = mcvio::configToYaml(cfg, true);
    mcvio::Config again;
    try {
      again = mcvio::parseConfig(written, "written.yaml");
    } catch (const mcvio::Error& e) {
      std::fprintf(stderr, "written config refused: %s\n---\n%s\n---\n", e.what(), written.c_str());
      mcvio::fuzz::finding("an accepted config, written out, is refused");
    }
    if (const std::string rewritten = mcvio::configToYaml(again, true); !sameUpToRounding(rewritten, written)) {
      std::fprintf(stderr, "---\n%s\n--- read back and written again:\n%s\n---\n", written.c_str(), rewritten.c_str());
      mcvio::fuzz::finding("an accepted config reads back differently");
    }
  });
  return 0;
}
