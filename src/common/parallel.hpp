// The library's one way of running work on several threads.
#pragma once

#include <algorithm>
#include <cstddef>
#include <thread>
#include <vector>

namespace voxnorm::detail {

// Runs fn(begin, end) over [0, count) in contiguous blocks, one per thread (0 = all cores), with
// at least `min_per_thread` items each. Which thread does which block never changes a result.
template <typename Fn>
void parallel_for(std::size_t count, unsigned threads, std::size_t min_per_thread, Fn fn) {
  if (threads == 0) threads = std::max(1u, std::thread::hardware_concurrency());
  threads = static_cast<unsigned>(std::min<std::size_t>(threads, std::max<std::size_t>(1, count / min_per_thread)));
  if (threads <= 1) return fn(std::size_t{0}, count);
  std::vector<std::thread> pool;
  const std::size_t block = (count + threads - 1) / threads;
  for (unsigned t = 0; t < threads; ++t) {
    const std::size_t begin = std::min(count, t * block), end = std::min(count, begin + block);
    pool.emplace_back([=, &fn] { fn(begin, end); });
  }
  for (auto& th : pool) th.join();
}

}  // namespace voxnorm::detail
