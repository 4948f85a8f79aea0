#pragma once
// A fixed set of worker threads that run one batch of indexed tasks at a time
// (parallel-for), used to process the cameras of a frame concurrently. The calling thread
// takes part, so a pool of n threads uses n-1 workers. Waiting uses condition variables:
// idle workers do not spin.
#include <condition_variable>
#include <cstddef>
#include <cstdint>
#include <exception>
#include <functional>
#include <mutex>
#include <thread>
#include <vector>

namespace mcvio {

class ThreadPool {
 public:
  explicit ThreadPool(std::size_t threads);
  ~ThreadPool();
  ThreadPool(const ThreadPool&) = delete;
  ThreadPool& operator=(const ThreadPool&) = delete;

  /// Runs task(0..n-1), returns when all are done; rethrows the first exception.
  void parallelFor(std::size_t n, const std::function<void(std::size_t)>& task);
  std::size_t threads() const { return workers_.size() + 1; }

 private:
  void workerLoop();
  void drain(std::unique_lock<std::mutex>& lock);
  std::vector<std::thread> workers_;
  std::mutex mutex_;
  std::condition_variable start_, done_;
  const std::function<void(std::size_t)>* task_ = nullptr;
  std::size_t n_ = 0, next_ = 0, running_ = 0;
  std::uint64_t generation_ = 0;
  bool stop_ = false;
  std::exception_ptr error_;
};

}  // namespace mcvio
