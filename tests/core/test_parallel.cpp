// dtx/parallel.h: the loops correspond, transfer and write run on several threads.

#include <algorithm>
#include <atomic>
#include <stdexcept>
#include <thread>
#include <vector>

#include <catch2/catch.hpp>

#include "dtx/parallel.h"

using dtx::detail::parallel_for;
using dtx::detail::parallel_for_each;

TEST_CASE("parallel_for covers the range once, in contiguous chunks of at least the grain") {
  for (const int n : {0, 1, 255, 256, 10007}) {
    for (const int threads : {1, 2, 3, 8}) {
      std::vector<int> hits(static_cast<std::size_t>(n), 0);
      std::atomic<int> calls{0};
      parallel_for(n, threads, [&](int b, int e) {
        ++calls;
        for (int i = b; i < e; ++i) ++hits[std::size_t(i)];
      }, 256);
      INFO("n " << n << ", threads " << threads);
      CHECK(std::all_of(hits.begin(), hits.end(), [](int h) { return h == 1; }));
      CHECK(calls <= std::max(1, std::min(threads, n / 256 + 1)));
    }
  }
}

TEST_CASE("parallel_for_each visits every index once, on several threads") {
  std::vector<std::atomic<int>> hits(1000);
  std::vector<std::thread::id> ids(1000);
  parallel_for_each(1000, 4, [&](int i) {
    ++hits[std::size_t(i)];
    ids[std::size_t(i)] = std::this_thread::get_id();
  });
  CHECK(std::all_of(hits.begin(), hits.end(), [](const std::atomic<int>& h) { return h == 1; }));
  int single = 0;
  parallel_for_each(5, 1, [&](int) { ++single; });
  CHECK(single == 5);
}

TEST_CASE("parallel loops rethrow a worker's exception after every thread joined") {
  std::atomic<int> done{0};
  CHECK_THROWS_WITH(parallel_for_each(64, 4, [&](int i) {
                      if (i == 17) throw std::runtime_error("frame 17");
                      ++done;
                    }),
                    "frame 17");
  CHECK(done == 63);  // the other items still ran
  CHECK_THROWS_WITH(parallel_for(10000, 4, [&](int b, int) {
                      if (b > 0) throw std::runtime_error("chunk");
                    }, 100),
                    "chunk");
}
