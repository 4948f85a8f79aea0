#include "progress.hpp"

#include <unistd.h>

#include <cstdio>

namespace mcvio::app {

Progress::Progress(std::string label, std::size_t total, bool enabled)
    : label_(std::move(label)), total_(total), enabled_(enabled && total > 0), tty_(::isatty(STDERR_FILENO) == 1),
      start_(std::chrono::steady_clock::now()), last_draw_(start_) {}

Progress::~Progress() { finish(); }

void Progress::update(std::size_t done) {
  if (!enabled_ || finished_) return;
  const auto now = std::chrono::steady_clock::now();
  const double elapsed = std::chrono::duration<double>(now - start_).count();
  const double frac = total_ ? static_cast<double>(done) / static_cast<double>(total_) : 1.0;
  const double eta = frac > 0 ? elapsed * (1.0 - frac) / frac : 0.0;
  if (tty_) {
    if (now - last_draw_ < std::chrono::milliseconds(100) && done < total_) return;
    last_draw_ = now;
    constexpr int kWidth = 30;
    const int filled = static_cast<int>(frac * kWidth);
    std::fprintf(stderr, "\r%s [%.*s%*s] %5.1f%% %zu/%zu  %.1fs  ETA %.1fs ", label_.c_str(), filled,
                 "##############################", kWidth - filled, "", 100 * frac, done, total_, elapsed, eta);
    std::fflush(stderr);
  } else {
    const int decile = static_cast<int>(frac * 10);
    if (decile == last_decile_) return;
    last_decile_ = decile;
    std::fprintf(stderr, "%s: %3d%% (%zu/%zu) %.1fs elapsed, ETA %.1fs\n", label_.c_str(), decile * 10, done, total_,
                 elapsed, eta);
  }
}

void Progress::finish() {
  if (!enabled_ || finished_) return;
  update(total_);
  finished_ = true;
  if (tty_) std::fprintf(stderr, "\n");
}

std::function<void(std::size_t, std::size_t)> progressCallback(std::unique_ptr<Progress>& bar, std::string label) {
  return [&bar, label = std::move(label)](std::size_t done, std::size_t total) {
    if (!bar) bar = std::make_unique<Progress>(label, total);
    bar->update(done);
  };
}

}  // namespace mcvio::app
