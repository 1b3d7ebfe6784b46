/// \file parallel.h
/// \brief Parallel loops and a thread-count scope: oneTBB normally, std::thread under TSan.
///
/// Every parallel loop of pugs goes through these few functions so that a ThreadSanitizer
/// build can see its synchronisation. Debian's libtbb is not instrumented: TSan sees neither
/// the hand-over of a task to a TBB worker nor its completion, and reports every buffer the
/// caller fills before a `tbb::parallel_for` and the workers read as a race. A TSan build
/// (`-DPUGS_SANITIZE=thread`, which defines `PUGS_PARALLEL_STD_THREADS`; also picked when the
/// compiler says it builds with TSan) therefore runs the same loops on std::threads that it
/// starts and joins itself, which TSan understands. Any other build calls oneTBB exactly as
/// before (same partitioner, same grain sizes): the release build's behaviour and speed do
/// not depend on this header.
///
/// Semantics shared by both backends (tests: modules/core/tests/parallel_test.cpp):
/// - `ParallelFor(first, last, body)` calls `body(i)` once for every i in [first, last).
/// - `ParallelForRange(first, last, grain, body)` calls `body(b, e)` on disjoint, non-empty
///   subranges covering [first, last); a range of at most `grain` is never cut. oneTBB
///   (`blocked_range` with the default partitioner) halves ranges longer than `grain` as far
///   as its load balancing wants, so subranges may be longer than `grain`; the std::thread
///   backend cuts exactly `grain`-long chunks (the last one shorter). Bodies must not depend
///   on where the range is cut: then results are identical whatever the thread count and
///   the backend.
/// - An exception thrown by a body ends the loop early (bodies not yet started may not run)
///   and is rethrown in the caller; with several, one of them.
/// - `ParallelArena(n)` limits the loops run inside `Execute` to n threads (0: the default,
///   all cores allowed by `--threads`/`tbb::global_control`). `ParallelThreadIndex()` is the
///   calling thread's slot in the running loop's arena, in [0, max_concurrency()), for
///   per-thread scratch buffers.
/// - The std::thread backend runs a loop nested inside another loop's body serially on the
///   calling thread.
#pragma once

#include <tbb/blocked_range.h>
#include <tbb/global_control.h>
#include <tbb/info.h>
#include <tbb/parallel_for.h>
#include <tbb/task_arena.h>

#include <algorithm>
#include <atomic>
#include <cstddef>
#include <exception>
#include <mutex>
#include <system_error>
#include <thread>
#include <type_traits>
#include <utility>
#include <vector>

#if !defined(PUGS_PARALLEL_STD_THREADS)
#if defined(__SANITIZE_THREAD__)
#define PUGS_PARALLEL_STD_THREADS 1
#elif defined(__has_feature)
#if __has_feature(thread_sanitizer)
#define PUGS_PARALLEL_STD_THREADS 1
#endif
#endif
#endif

namespace pugs {

/// \brief oneTBB backend (every build but TSan's).
namespace parallel_tbb {

class Arena {
 public:
  explicit Arena(int max_threads = 0)
      : arena_(max_threads > 0 ? max_threads : int(tbb::task_arena::automatic)) {
    arena_.initialize();
  }
  Arena(const Arena&) = delete;
  Arena& operator=(const Arena&) = delete;
  int max_concurrency() const { return arena_.max_concurrency(); }
  template <typename F>
  decltype(auto) Execute(F&& f) {
    return arena_.execute(std::forward<F>(f));
  }

 private:
  tbb::task_arena arena_;
};

inline int ThreadIndex() { return tbb::this_task_arena::current_thread_index(); }

template <typename Index, typename F>
void For(Index first, Index last, const F& body) {
  tbb::parallel_for(first, last, body);
}

template <typename Index, typename F>
void ForRange(Index first, Index last, Index grain, const F& body) {
  tbb::parallel_for(tbb::blocked_range<Index>(first, last, std::size_t(grain)),
                    [&](const tbb::blocked_range<Index>& r) { body(r.begin(), r.end()); });
}

}  // namespace parallel_tbb

/// \brief std::thread backend (TSan builds): threads started and joined per loop; every
/// hand-over is a thread start or a join, which TSan sees. Chunk c runs on thread
/// c % threads (round robin, not load-balanced): neighbouring chunks always run on different
/// threads, so TSan reports a race between two chunks whatever the timing was.
namespace parallel_std {
namespace detail {
inline thread_local int arena_concurrency = 0;  // 0: not inside Arena::Execute
inline thread_local int thread_index = 0;
inline thread_local bool inside_loop = false;

/// The threads oneTBB would use by default: the process's cores, capped by
/// `tbb::global_control::max_allowed_parallelism` (pugs::App's --threads).
inline int DefaultConcurrency() {
  const std::size_t allowed = tbb::global_control::active_value(tbb::global_control::max_allowed_parallelism);
  const int cores = std::max(1, tbb::info::default_concurrency());
  return int(std::max<std::size_t>(1, std::min<std::size_t>(std::size_t(cores), allowed)));
}

// Restores the calling thread's loop state on scope exit (also when a body throws).
struct ThreadState {
  int concurrency = arena_concurrency, index = thread_index;
  bool inside = inside_loop;
  ~ThreadState() {
    arena_concurrency = concurrency;
    thread_index = index;
    inside_loop = inside;
  }
};

/// Runs `chunk(c)` for c in [0, chunks).
template <typename G>
void RunChunks(std::size_t chunks, const G& chunk) {
  if (chunks == 0) return;
  const int concurrency = arena_concurrency > 0 ? arena_concurrency : DefaultConcurrency();
  const std::size_t threads = std::min<std::size_t>(std::size_t(concurrency), chunks);
  if (inside_loop || threads <= 1) {
    const ThreadState saved;
    inside_loop = true;
    for (std::size_t c = 0; c < chunks; ++c) chunk(c);
    return;
  }
  std::atomic<bool> failed{false};
  std::mutex error_mutex;
  std::exception_ptr error;
  auto work = [&](int index) {
    const ThreadState saved;
    arena_concurrency = concurrency;
    thread_index = index;
    inside_loop = true;
    for (std::size_t c = std::size_t(index); c < chunks && !failed.load(std::memory_order_relaxed); c += threads) {
      try {
        chunk(c);
      } catch (...) {
        const std::lock_guard<std::mutex> lock(error_mutex);
        if (!error) error = std::current_exception();
        failed.store(true, std::memory_order_relaxed);
      }
    }
  };
  std::vector<std::thread> workers;
  workers.reserve(threads - 1);
  for (std::size_t t = 1; t < threads; ++t) {
    try {
      workers.emplace_back(work, int(t));
    } catch (const std::system_error&) {
      break;  // no more threads to be had: the caller runs the remaining slots' chunks
    }
  }
  work(0);
  for (std::size_t t = workers.size() + 1; t < threads; ++t) work(int(t));
  for (std::thread& w : workers) w.join();
  if (error) std::rethrow_exception(error);
}
}  // namespace detail

class Arena {
 public:
  explicit Arena(int max_threads = 0)
      : concurrency_(max_threads > 0 ? max_threads : detail::DefaultConcurrency()) {}
  Arena(const Arena&) = delete;
  Arena& operator=(const Arena&) = delete;
  int max_concurrency() const { return concurrency_; }
  template <typename F>
  decltype(auto) Execute(F&& f) {
    const detail::ThreadState saved;
    detail::arena_concurrency = concurrency_;
    if (!detail::inside_loop) detail::thread_index = 0;
    return std::forward<F>(f)();
  }

 private:
  int concurrency_;
};

inline int ThreadIndex() { return detail::thread_index; }

template <typename Index, typename F>
void For(Index first, Index last, const F& body) {
  if (!(first < last)) return;
  detail::RunChunks(std::size_t(last - first), [&](std::size_t c) { body(Index(first + Index(c))); });
}

template <typename Index, typename F>
void ForRange(Index first, Index last, Index grain, const F& body) {
  if (!(first < last)) return;
  const std::size_t n = std::size_t(last - first);
  const std::size_t g = grain > Index(0) ? std::size_t(grain) : 1;
  detail::RunChunks((n + g - 1) / g, [&](std::size_t c) {
    const Index b = Index(first + Index(c * g));
    const Index e = (c + 1) * g >= n ? last : Index(first + Index((c + 1) * g));
    body(b, e);
  });
}

}  // namespace parallel_std

#if defined(PUGS_PARALLEL_STD_THREADS)
namespace parallel_backend = parallel_std;
/// \brief Name of the backend in use, for logs ("tbb" or "std::thread").
inline constexpr const char* kParallelBackend = "std::thread";
#else
namespace parallel_backend = parallel_tbb;
inline constexpr const char* kParallelBackend = "tbb";
#endif

/// \brief Thread-count scope (`tbb::task_arena` in the TBB backend): loops run inside
/// `Execute` use at most `max_concurrency()` threads.
using ParallelArena = parallel_backend::Arena;

/// \brief The calling thread's slot in the current arena, in [0, max_concurrency()); may be
/// negative (TBB: a thread outside any arena), so clamp before indexing.
inline int ParallelThreadIndex() { return parallel_backend::ThreadIndex(); }

/// \brief `body(i)` for every i in [first, last), in parallel (`tbb::parallel_for(first, last, body)`).
template <typename Index, typename F>
void ParallelFor(Index first, Index last, const F& body) {
  parallel_backend::For(first, last, body);
}

/// \brief `body(b, e)` on disjoint subranges covering [first, last), cut no finer than
/// `grain` (`tbb::parallel_for(tbb::blocked_range<Index>(first, last, grain), ...)`).
template <typename Index, typename F>
void ParallelForRange(Index first, Index last, Index grain, const F& body) {
  parallel_backend::ForRange(first, last, grain, body);
}

}  // namespace pugs
