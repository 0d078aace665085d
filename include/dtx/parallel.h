#pragma once
//! \file parallel.h
//! The two loops dtx runs on several threads, shared by correspond, transfer
//! and write. Header-only part of core; namespace detail: a helper, not a
//! stable API. Both run on the calling thread alone when one thread is
//! enough, and rethrow the first exception a worker threw once all joined.

#include <algorithm>
#include <atomic>
#include <exception>
#include <mutex>
#include <thread>
#include <vector>

namespace dtx::detail {

//! Threads to use when the caller gives none (<= 0): the hardware's.
inline int default_threads(int threads) {
  return threads > 0 ? threads : static_cast<int>(std::max(1u, std::thread::hardware_concurrency()));
}

//! fn(i) for every i in [0, count), indices handed out one at a time to up
//! to `threads` threads (for items of uneven cost, such as frames).
template <class Fn>
void parallel_for_each(int count, int threads, Fn&& fn) {
  threads = std::max(1, std::min(threads, count));
  if (threads == 1) {
    for (int i = 0; i < count; ++i) fn(i);
    return;
  }
  std::atomic<int> next{0};
  std::exception_ptr error;
  std::mutex error_mutex;
  auto work = [&] {
    for (int i; (i = next.fetch_add(1)) < count;) {
      try {
        fn(i);
      } catch (...) {
        std::lock_guard lock(error_mutex);
        if (!error) error = std::current_exception();
      }
    }
  };
  std::vector<std::thread> pool;
  pool.reserve(static_cast<std::size_t>(threads - 1));
  for (int w = 1; w < threads; ++w) pool.emplace_back(work);
  work();
  for (auto& t : pool) t.join();
  if (error) std::rethrow_exception(error);
}

//! body(begin, end) over [0, n) split in contiguous chunks, one per thread,
//! each of at least `grain` items (fewer threads for small n).
template <class Fn>
void parallel_for(int n, int threads, Fn&& body, int grain = 256) {
  threads = std::max(1, std::min(threads, n / std::max(1, grain) + 1));
  if (threads == 1) {
    body(0, n);
    return;
  }
  std::vector<std::exception_ptr> errors(static_cast<std::size_t>(threads));
  const int chunk = (n + threads - 1) / threads;
  auto run = [&](int t) {
    try {
      body(std::min(n, t * chunk), std::min(n, (t + 1) * chunk));
    } catch (...) {
      errors[static_cast<std::size_t>(t)] = std::current_exception();
    }
  };
  std::vector<std::thread> pool;
  pool.reserve(static_cast<std::size_t>(threads - 1));
  for (int t = 1; t < threads; ++t) pool.emplace_back(run, t);
  run(0);
  for (auto& th : pool) th.join();
  for (auto& e : errors)
    if (e) std::rethrow_exception(e);
}

}  // namespace dtx::detail
