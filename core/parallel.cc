#include "core/parallel.h"

#include <algorithm>
#include <atomic>
#include <exception>

#include "core/cancel.h"

namespace geoalign {

int EffectiveNumThreads(int requested) {
  if (requested > 0) return requested;
  const unsigned hw = std::thread::hardware_concurrency();
  return hw == 0 ? 1 : static_cast<int>(hw);
}

ThreadPool::ThreadPool(int num_threads) {
  const int n = EffectiveNumThreads(num_threads);
  workers_.reserve(n);
  for (int i = 0; i < n; ++i) workers_.emplace_back([this] { WorkerLoop(); });
}

ThreadPool::~ThreadPool() {
  {
    std::lock_guard<std::mutex> lock(mu_);
    stop_ = true;
  }
  cv_.notify_all();
  for (auto& w : workers_) w.join();
}

void ThreadPool::WorkerLoop() {
  for (;;) {
    std::function<void()> task;
    {
      std::unique_lock<std::mutex> lock(mu_);
      cv_.wait(lock, [this] { return stop_ || !queue_.empty(); });
      if (queue_.empty()) return;  // stop_ and drained
      task = std::move(queue_.front());
      queue_.pop();
    }
    task();  // packaged_task captures exceptions into the future
  }
}

void ParallelFor(int64_t begin, int64_t end, const std::function<void(int64_t, int)>& fn,
                 int num_threads, int64_t grain) {
  if (end <= begin) return;
  grain = std::max<int64_t>(1, grain);
  const int64_t chunks = (end - begin + grain - 1) / grain;
  const int n = static_cast<int>(std::min<int64_t>(EffectiveNumThreads(num_threads), chunks));
  std::atomic<int64_t> next{begin};
  std::atomic<bool> failed{false};
  std::exception_ptr error;
  std::mutex error_mu;

  auto worker = [&](int thread_index) {
    try {
      for (;;) {
        if (failed.load(std::memory_order_relaxed)) return;
        ThrowIfInterrupted("a parallel loop");  // SIGINT/SIGTERM: stop within a chunk
        const int64_t start = next.fetch_add(grain);
        if (start >= end) return;
        const int64_t stop = std::min(end, start + grain);
        for (int64_t i = start; i < stop; ++i) fn(i, thread_index);
      }
    } catch (...) {
      std::lock_guard<std::mutex> lock(error_mu);
      if (!error) error = std::current_exception();
      failed = true;
    }
  };

  if (n <= 1) {
    worker(0);
  } else {
    std::vector<std::thread> threads;
    threads.reserve(n - 1);
    for (int t = 1; t < n; ++t) threads.emplace_back(worker, t);
    worker(0);
    for (auto& t : threads) t.join();
  }
  if (error) std::rethrow_exception(error);
}

}  // namespace geoalign
