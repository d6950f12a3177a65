#pragma once
// A small thread pool whose tasks' exceptions reach the caller, and a
// parallel-for with dynamic scheduling and a thread index for per-thread state.

#include <condition_variable>
#include <cstdint>
#include <functional>
#include <future>
#include <mutex>
#include <queue>
#include <thread>
#include <vector>

namespace geoalign {

// `requested` <= 0 means every hardware thread.
int EffectiveNumThreads(int requested);

class ThreadPool {
 public:
  explicit ThreadPool(int num_threads = 0);
  ~ThreadPool();  // waits for queued tasks
  ThreadPool(const ThreadPool&) = delete;
  ThreadPool& operator=(const ThreadPool&) = delete;

  int NumThreads() const { return static_cast<int>(workers_.size()); }

  // The future re-throws the task's exception on get().
  template <typename F>
  std::future<void> Submit(F&& task) {
    auto packaged = std::make_shared<std::packaged_task<void()>>(std::forward<F>(task));
    std::future<void> result = packaged->get_future();
    {
      std::lock_guard<std::mutex> lock(mu_);
      queue_.emplace([packaged] { (*packaged)(); });
    }
    cv_.notify_one();
    return result;
  }

 private:
  void WorkerLoop();
  std::vector<std::thread> workers_;
  std::queue<std::function<void()>> queue_;
  std::mutex mu_;
  std::condition_variable cv_;
  bool stop_ = false;
};

// Calls fn(i, thread_index) for i in [begin, end), thread_index in
// [0, num_threads). Items are handed out in chunks of `grain`. The first
// exception thrown by any call stops the remaining items and is re-thrown.
// An interruption (core/cancel.h) is a safe point between chunks: the loop
// stops and throws Interrupted, so a long render or search stops within a
// chunk's time of SIGINT/SIGTERM.
void ParallelFor(int64_t begin, int64_t end,
                 const std::function<void(int64_t index, int thread_index)>& fn,
                 int num_threads = 0, int64_t grain = 1);

}  // namespace geoalign
