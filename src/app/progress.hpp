#pragma once
// Progress for long work: a bar with rate and ETA redrawn in place on a terminal, plain lines
// at every 10% otherwise (logs, CI), nothing when disabled. Writes to stderr.
#include <chrono>
#include <cstddef>
#include <functional>
#include <memory>
#include <string>

namespace mcvio::app {

class Progress {
 public:
  Progress(std::string label, std::size_t total, bool enabled = true);
  ~Progress();
  void update(std::size_t done);
  void finish();

 private:
  std::string label_;
  std::size_t total_;
  bool enabled_, tty_, finished_ = false;
  int last_decile_ = -1;
  std::chrono::steady_clock::time_point start_, last_draw_;
};

/// The (done, total) callback the library reports through, drawing into `bar`, which it
/// opens at the first report (only then is the total known). The caller finishes `bar`
/// before printing its results.
std::function<void(std::size_t, std::size_t)> progressCallback(std::unique_ptr<Progress>& bar, std::string label);

}  // namespace mcvio::app
