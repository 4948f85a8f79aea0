#include "mcvio/core/thread_pool.hpp"

namespace mcvio {

ThreadPool::ThreadPool(std::size_t threads) {
  for (std::size_t i = 1; i < threads; ++i) workers_.emplace_back([this] { workerLoop(); });
}

ThreadPool::~ThreadPool() {
  {
    std::lock_guard lock(mutex_);
    stop_ = true;
  }
  start_.notify_all();
  for (auto& w : workers_) w.join();
}

void ThreadPool::drain(std::unique_lock<std::mutex>& lock) {
  // Takes indices until none are left; the task runs without the lock.
  while (next_ < n_) {
    const std::size_t i = next_++;
    ++running_;
    lock.unlock();
    try {
      (*task_)(i);
    } catch (...) {
      lock.lock();
      if (!error_) error_ = std::current_exception();
      lock.unlock();
    }
    lock.lock();
    --running_;
  }
}

void ThreadPool::workerLoop() {
  std::uint64_t seen = 0;
  std::unique_lock lock(mutex_);
  while (true) {
    start_.wait(lock, [&] { return stop_ || generation_ != seen; });
    if (stop_) return;
    seen = generation_;
    drain(lock);
    done_.notify_all();
  }
}

void ThreadPool::parallelFor(std::size_t n, const std::function<void(std::size_t)>& task) {
  if (n == 0) return;
  if (workers_.empty() || n == 1) {
    for (std::size_t i = 0; i < n; ++i) task(i);
    return;
  }
  std::unique_lock lock(mutex_);
  task_ = &task;
  n_ = n;
  next_ = 0;
  error_ = nullptr;
  ++generation_;
  start_.notify_all();
  drain(lock);
  done_.wait(lock, [&] { return running_ == 0 && next_ >= n_; });
  task_ = nullptr;
  if (error_) std::rethrow_exception(error_);
}

}  // namespace mcvio
