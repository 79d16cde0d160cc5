// The library's one way of running work on several threads.
#pragma once

#include <pthread.h>

#include <algorithm>
#include <atomic>
#include <condition_variable>
#include <cstddef>
#include <cstdint>
#include <mutex>
#include <thread>
#include <vector>

namespace voxnorm::detail {

// Helper threads kept between calls: starting a thread costs about 50 µs on the project's
// machine, as much as a whole small pass of a Kirov-size model. One caller at a time uses the
// pool; a concurrent or nested caller gets false and starts its own threads. The threads are
// never stopped (they wait on a condition variable); a forked child starts a new pool.
class ThreadPool {
 public:
  static constexpr unsigned max_helpers = 63;

  static ThreadPool& instance() {
    static const bool registered = [] {
      // The threads stay in the parent; the child keeps the old pool reachable but unused.
      pthread_atfork(nullptr, nullptr, [] {
        if (ThreadPool* old = current().exchange(nullptr)) {
          old->abandoned_ = abandoned();
          abandoned() = old;
        }
      });
      return true;
    }();
    (void)registered;
    ThreadPool* pool = current().load(std::memory_order_acquire);
    if (!pool) {
      static std::mutex create;
      const std::lock_guard<std::mutex> lock(create);
      pool = current().load(std::memory_order_acquire);
      if (!pool) current().store(pool = new ThreadPool, std::memory_order_release);  // never freed
    }
    return *pool;
  }

  // Runs run(context) on the calling thread and on `helpers` (≤ max_helpers) pool threads and
  // returns when all have returned; false (and nothing run) when the pool is in use.
  bool try_run(unsigned helpers, void (*run)(void*), void* context) {
    if (!in_use_.try_lock()) return false;
    const std::lock_guard<std::mutex> release(in_use_, std::adopt_lock);
    // Where the threads start matters (measured on the project's machine, `voxnorm normals
    // ta_omcv.vxl`, a new process each run): started at the beginning of a long region, a new
    // thread joined it 2.6–3.0 ms late in 2 of 4 runs; started in a short one (OccupancyBits, a
    // Kirov-size model's first), it began within 20–170 µs, and woken for later regions within
    // about 50 µs. Making the caller sleep until new threads had gone to sleep, and then waking
    // them, cost about 1 ms a process (medians of 40 interleaved runs), so it is not done.
    {
      const std::lock_guard<std::mutex> lock(mutex_);
      while (threads_.size() < helpers) {
        const unsigned index = static_cast<unsigned>(threads_.size());
        threads_.emplace_back([this, index, seen = generation_] { serve(index, seen); });
        threads_.back().detach();
      }
      run_ = run;
      context_ = context;
      wanted_ = helpers;
      running_.store(helpers);
      ++generation_;
    }
    wake_.notify_all();
    struct WaitForHelpers {
      std::atomic<unsigned>& running;
      ~WaitForHelpers() {  // also when run throws: the helpers use the caller's stack
        for (unsigned r; (r = running.load()) != 0;) running.wait(r);
      }
    } wait{running_};
    run(context);
    return true;
  }

 private:
  static std::atomic<ThreadPool*>& current() {
    static std::atomic<ThreadPool*> pool{nullptr};
    return pool;
  }
  static ThreadPool*& abandoned() {
    static ThreadPool* list = nullptr;
    return list;
  }

  // `seen`: the last generation before the thread was started (it serves every later one).
  void serve(unsigned index, std::uint64_t seen) {
    std::unique_lock<std::mutex> lock(mutex_);
    for (;;) {
      wake_.wait(lock, [&] { return generation_ != seen; });
      seen = generation_;
      if (index >= wanted_) continue;
      void (*const run)(void*) = run_;
      void* const context = context_;
      lock.unlock();
      run(context);
      if (running_.fetch_sub(1) == 1) running_.notify_all();
      lock.lock();
    }
  }

  std::mutex in_use_;
  std::mutex mutex_;
  std::condition_variable wake_;
  std::vector<std::thread> threads_;  // detached; kept for their count
  std::uint64_t generation_ = 0;
  unsigned wanted_ = 0;
  void (*run_)(void*) = nullptr;
  void* context_ = nullptr;
  std::atomic<unsigned> running_{0};
  ThreadPool* abandoned_ = nullptr;  // pools of parent processes (fork), kept reachable
};

// Runs fn(begin, end) over [0, count) on up to `threads` threads (0 = all cores), at least
// `min_per_thread` items per thread. The range is cut into contiguous chunks that the threads
// take in turn as they finish (the calling thread works too), each a share of what is left
// (large first, down to 1/32 of a thread's share at the end), so a thread that the machine
// slows down holds the others up by a small chunk at most. fn may thus be called several times
// on one thread; how the range is cut and which thread does which chunk must never change a
// result.
template <typename Fn>
void parallel_for(std::size_t count, unsigned threads, std::size_t min_per_thread, Fn fn) {
  if (threads == 0) threads = std::max(1u, std::thread::hardware_concurrency());
  threads = static_cast<unsigned>(
      std::min<std::size_t>(threads, std::max<std::size_t>(1, count / std::max<std::size_t>(1, min_per_thread))));
  if (threads <= 1) return fn(std::size_t{0}, count);
  const std::size_t smallest = std::max<std::size_t>(1, count / (std::size_t{32} * threads));
  std::atomic<std::size_t> next{0};
  auto work = [&] {
    for (std::size_t begin = next.load(std::memory_order_relaxed);;) {
      if (begin >= count) return;
      const std::size_t size = std::max(smallest, (count - begin) / (std::size_t{2} * threads));
      if (next.compare_exchange_weak(begin, begin + size, std::memory_order_relaxed)) {
        fn(begin, std::min(count, begin + size));
        begin = next.load(std::memory_order_relaxed);
      }
    }
  };
  const unsigned helpers = threads - 1;
  if (helpers <= ThreadPool::max_helpers &&
      ThreadPool::instance().try_run(helpers, [](void* w) { (*static_cast<decltype(work)*>(w))(); }, &work))
    return;
  std::vector<std::thread> pool;
  pool.reserve(helpers);
  struct JoinAll {
    std::vector<std::thread>& pool;
    ~JoinAll() {
      for (auto& th : pool)
        if (th.joinable()) th.join();
    }
  } join_all{pool};  // also when fn or starting a thread throws
  for (unsigned t = 0; t < helpers; ++t) pool.emplace_back(work);
  work();
}

}  // namespace voxnorm::detail
