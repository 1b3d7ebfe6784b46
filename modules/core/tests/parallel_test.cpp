// pugs/core/parallel.h: both backends (oneTBB and std::thread) give every index once, cut
// ranges as documented, propagate exceptions, honour the thread-count scope, and a
// partition-invariant reduction gives the same bits whatever the backend and thread count.
#include "pugs/core/parallel.h"

#include <gtest/gtest.h>

#include <atomic>
#include <chrono>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <mutex>
#include <set>
#include <stdexcept>
#include <string>
#include <thread>
#include <utility>
#include <vector>

namespace pugs {
namespace {

struct TbbBackend {
  using Arena = parallel_tbb::Arena;
  static constexpr bool kStdThreads = false;
  template <typename I, typename F>
  static void For(I first, I last, const F& f) {
    parallel_tbb::For(first, last, f);
  }
  template <typename I, typename F>
  static void ForRange(I first, I last, I grain, const F& f) {
    parallel_tbb::ForRange(first, last, grain, f);
  }
  static int ThreadIndex() { return parallel_tbb::ThreadIndex(); }
};

struct StdBackend {
  using Arena = parallel_std::Arena;
  static constexpr bool kStdThreads = true;
  template <typename I, typename F>
  static void For(I first, I last, const F& f) {
    parallel_std::For(first, last, f);
  }
  template <typename I, typename F>
  static void ForRange(I first, I last, I grain, const F& f) {
    parallel_std::ForRange(first, last, grain, f);
  }
  static int ThreadIndex() { return parallel_std::ThreadIndex(); }
};

template <typename B>
class ParallelTest : public ::testing::Test {
 protected:
  void SetUp() override {
#if defined(PUGS_PARALLEL_STD_THREADS)
    // A TSan build cannot see libtbb's synchronisation: only the backend it uses is checked.
    if (!B::kStdThreads) GTEST_SKIP() << "oneTBB backend not checked under TSan";
#endif
  }
};
using Backends = ::testing::Types<TbbBackend, StdBackend>;
TYPED_TEST_SUITE(ParallelTest, Backends);

TYPED_TEST(ParallelTest, ForVisitsEveryIndexOnce) {
  for (const int threads : {1, 2, 4}) {
    typename TypeParam::Arena arena(threads);
    for (const std::size_t n : {std::size_t(0), std::size_t(1), std::size_t(7), std::size_t(1000)}) {
      std::vector<std::atomic<int>> hits(n + 5);
      arena.Execute([&] { TypeParam::For(std::size_t(5), n + 5, [&](std::size_t i) { ++hits[i]; }); });
      for (std::size_t i = 0; i < n + 5; ++i) ASSERT_EQ(hits[i].load(), i < 5 ? 0 : 1) << threads << " " << n << " " << i;
    }
    std::vector<std::atomic<int>> hits(20);
    arena.Execute([&] { TypeParam::For(-10, 10, [&](int i) { ++hits[std::size_t(i + 10)]; }); });
    for (auto& h : hits) EXPECT_EQ(h.load(), 1);
    int calls = 0;
    TypeParam::For(3, 3, [&](int) { ++calls; });
    TypeParam::For(4, 3, [&](int) { ++calls; });
    EXPECT_EQ(calls, 0);
  }
}

// Subranges are disjoint, non-empty and cover the range; one no longer than the grain is not
// cut; the std::thread backend cuts exactly grain-long chunks.
TYPED_TEST(ParallelTest, ForRangeChunking) {
  struct Case {
    int first, last, grain;
  };
  for (const int threads : {1, 3}) {
    typename TypeParam::Arena arena(threads);
    for (const Case c : {Case{0, 1000, 7}, Case{0, 1000, 1}, Case{-50, 50, 10}, Case{3, 10, 7}, Case{3, 10, 100},
                         Case{0, 1, 1}, Case{5, 5, 3}}) {
      std::mutex mutex;
      std::set<std::pair<int, int>> pieces;
      arena.Execute([&] {
        TypeParam::ForRange(c.first, c.last, c.grain, [&](int b, int e) {
          const std::lock_guard<std::mutex> lock(mutex);
          pieces.insert({b, e});
        });
      });
      const std::string what = std::to_string(c.first) + ".." + std::to_string(c.last) + " grain " +
                               std::to_string(c.grain) + " threads " + std::to_string(threads);
      if (c.first == c.last) {
        EXPECT_TRUE(pieces.empty()) << what;
        continue;
      }
      int expect = c.first;
      for (const auto& [b, e] : pieces) {
        EXPECT_EQ(b, expect) << what;
        EXPECT_LT(b, e) << what;
        if (TypeParam::kStdThreads) {
          EXPECT_EQ(e - b, std::min(c.grain, c.last - b)) << what;
        }
        expect = e;
      }
      EXPECT_EQ(expect, c.last) << what;
      if (c.last - c.first <= c.grain) {
        EXPECT_EQ(pieces.size(), 1u) << what;
      }
    }
  }
  // size_t ranges (the rasterizer's per-Gaussian loops).
  std::vector<std::atomic<int>> hits(10000);
  TypeParam::ForRange(std::size_t(0), hits.size(), std::size_t(512), [&](std::size_t b, std::size_t e) {
    for (std::size_t i = b; i < e; ++i) ++hits[i];
  });
  for (auto& h : hits) ASSERT_EQ(h.load(), 1);
}

TYPED_TEST(ParallelTest, ExceptionsPropagate) {
  for (const int threads : {1, 4}) {
    typename TypeParam::Arena arena(threads);
    try {
      arena.Execute([&] {
        TypeParam::For(0, 1000, [&](int i) {
          if (i == 321) throw std::runtime_error("body failed at 321");
        });
      });
      ADD_FAILURE() << "no exception";
    } catch (const std::runtime_error& e) {
      EXPECT_STREQ(e.what(), "body failed at 321");
    }
    EXPECT_THROW(TypeParam::ForRange(0, 100, 10,
                                     [&](int b, int) {
                                       if (b >= 50) throw std::out_of_range("range");
                                     }),
                 std::out_of_range);
    // The arena is still usable afterwards.
    std::atomic<int> sum{0};
    arena.Execute([&] { TypeParam::For(0, 100, [&](int i) { sum += i; }); });
    EXPECT_EQ(sum.load(), 4950);
  }
}

TYPED_TEST(ParallelTest, ArenaLimitsThreads) {
  for (const int threads : {1, 2, 3}) {
    typename TypeParam::Arena arena(threads);
    EXPECT_EQ(arena.max_concurrency(), threads);
    std::mutex mutex;
    std::set<std::thread::id> ids;
    std::set<int> slots;
    arena.Execute([&] {
      TypeParam::For(0, 200, [&](int) {
        const std::lock_guard<std::mutex> lock(mutex);
        ids.insert(std::this_thread::get_id());
        slots.insert(TypeParam::ThreadIndex());
      });
    });
    EXPECT_LE(int(ids.size()), threads);
    for (const int s : slots) {
      EXPECT_GE(s, 0);
      EXPECT_LT(s, threads);
    }
    if (threads == 1) {
      EXPECT_EQ(*ids.begin(), std::this_thread::get_id());
    }
  }
  // Execute returns the callable's value.
  typename TypeParam::Arena arena(2);
  EXPECT_EQ(arena.Execute([] { return 42; }), 42);
}

// The std::thread backend really runs `threads` threads at once: each of three chunks waits
// until three different threads hold one (a deadlock, ended by the 60 s guard, if fewer ran).
TEST(ParallelStdThreads, RunsConcurrently) {
  parallel_std::Arena arena(3);
  std::atomic<int> arrived{0};
  std::atomic<bool> all_met{true};
  std::mutex mutex;
  std::set<int> slots;
  arena.Execute([&] {
    parallel_std::For(0, 3, [&](int) {
      {
        const std::lock_guard<std::mutex> lock(mutex);
        slots.insert(parallel_std::ThreadIndex());
      }
      ++arrived;
      const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(60);
      while (arrived.load() < 3)
        if (std::chrono::steady_clock::now() > deadline) {
          all_met = false;
          break;
        } else {
          std::this_thread::yield();
        }
    });
  });
  EXPECT_TRUE(all_met.load());
  EXPECT_EQ(slots, (std::set<int>{0, 1, 2}));
}

// Round robin: chunk c on slot c % threads, so neighbouring chunks always run on different
// threads and TSan sees any race between them, however the threads were scheduled.
TEST(ParallelStdThreads, NeighbouringChunksOnDifferentThreads) {
  parallel_std::Arena arena(3);
  std::vector<int> slot(10, -1);
  std::vector<std::thread::id> id(10);
  arena.Execute([&] {
    parallel_std::ForRange(0, 100, 10, [&](int b, int) {
      slot[std::size_t(b / 10)] = parallel_std::ThreadIndex();
      id[std::size_t(b / 10)] = std::this_thread::get_id();
    });
  });
  for (std::size_t c = 0; c < slot.size(); ++c) {
    EXPECT_EQ(slot[c], int(c % 3)) << c;
    if (c > 0) {
      EXPECT_NE(id[c], id[c - 1]) << c;
    }
  }
  EXPECT_EQ(id[0], std::this_thread::get_id());  // the caller is slot 0
}

// Nested loops run serially inside the body's thread and still cover everything.
TYPED_TEST(ParallelTest, NestedLoops) {
  typename TypeParam::Arena arena(2);
  std::vector<std::atomic<int>> hits(40 * 30);
  arena.Execute([&] {
    TypeParam::For(0, 40, [&](int i) {
      TypeParam::ForRange(0, 30, 4, [&](int b, int e) {
        for (int j = b; j < e; ++j) ++hits[std::size_t(i * 30 + j)];
      });
    });
  });
  for (auto& h : hits) ASSERT_EQ(h.load(), 1);
}

// Without an explicit arena the std::thread backend takes oneTBB's limit (pugs::App --threads).
TEST(ParallelStdThreads, DefaultHonoursGlobalControl) {
  {
    const tbb::global_control limit(tbb::global_control::max_allowed_parallelism, 1);
    EXPECT_EQ(parallel_std::Arena().max_concurrency(), 1);
    std::set<std::thread::id> ids;
    std::mutex mutex;
    parallel_std::For(0, 100, [&](int) {
      const std::lock_guard<std::mutex> lock(mutex);
      ids.insert(std::this_thread::get_id());
    });
    EXPECT_EQ(ids.size(), 1u);
  }
  const int unlimited = parallel_std::Arena().max_concurrency();
  EXPECT_GE(unlimited, 1);
  EXPECT_LE(unlimited, std::max(1, tbb::info::default_concurrency()));
}

// What the rasterizer and the image loss rely on: fixed chunks summed in order give the same
// bits whatever the backend, thread count and how the chunks were scheduled.
double ChunkedSum(const std::vector<double>& x, int threads, bool std_threads) {
  constexpr std::size_t kChunk = 1000;
  std::vector<double> partial((x.size() + kChunk - 1) / kChunk, 0.0);
  auto body = [&](std::size_t c) {
    double acc = 0;
    for (std::size_t i = c * kChunk; i < std::min(x.size(), (c + 1) * kChunk); ++i) acc += std::sin(x[i]) * 1e3;
    partial[c] = acc;
  };
  if (std_threads) {
    parallel_std::Arena arena(threads);
    arena.Execute([&] { parallel_std::For(std::size_t(0), partial.size(), body); });
  } else {
    parallel_tbb::Arena arena(threads);
    arena.Execute([&] { parallel_tbb::For(std::size_t(0), partial.size(), body); });
  }
  double total = 0;
  for (const double p : partial) total += p;
  return total;
}

TEST(ParallelReduction, IdenticalAcrossBackendsAndThreadCounts) {
  std::vector<double> x(100003);
  for (std::size_t i = 0; i < x.size(); ++i) x[i] = double(i) * 0.37 + 1.0 / double(i + 1);
  const double reference = ChunkedSum(x, 1, true);
  for (const int threads : {1, 2, 3, 8}) {
    for (const bool std_threads : {true, false}) {
#if defined(PUGS_PARALLEL_STD_THREADS)
      if (!std_threads) continue;
#endif
      const double sum = ChunkedSum(x, threads, std_threads);
      EXPECT_EQ(std::memcmp(&sum, &reference, sizeof sum), 0) << threads << " threads, std " << std_threads;
    }
  }
}

TEST(ParallelBackend, Name) {
#if defined(PUGS_PARALLEL_STD_THREADS)
  EXPECT_STREQ(kParallelBackend, "std::thread");
#else
  EXPECT_STREQ(kParallelBackend, "tbb");
#endif
}

}  // namespace
}  // namespace pugs
