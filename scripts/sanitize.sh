#!/usr/bin/env bash
# Sanitizer builds of the test suite (issue 12, docs/reliability.md).
#   scripts/sanitize.sh asan [ctest args...]   ASan+UBSan (clang if present): whole project in build-asan, runs
#                                              ctest (default -L unit; pass e.g. -LE slow)
#   scripts/sanitize.sh tsan [ctest args...]   TSan: the rasterizer (modules/raster), the parallel
#                                              loops and the mask-set reader/writer (modules/masks)
#                                              in build-tsan
# Any sanitizer report fails the test that produced it: UBSan halts on the first error,
# ASan/LSan/TSan exit non-zero (TSan with exitcode=66). Env: PUGS_JOBS (default 1),
# PUGS_SANITIZE_BUILD (build folder), PUGS_TARGETS (limit targets), PUGS_SANITIZE_NO_BUILD=1.
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
kind="${1:-}"
shift || true
case "$kind" in
  asan)
    build="${PUGS_SANITIZE_BUILD:-$root/build-asan}"
    # clang by default: it builds this project with ASan+UBSan in about half of GCC's time and
    # memory (occupancy.cpp: 98 s / 1.4 GB against 176 s / 3.2 GB), which is what lets CI run
    # the whole suite. CC/CXX choose another compiler; an existing build folder keeps its own.
    if [ -z "${CXX:-}" ] && command -v clang++ > /dev/null; then export CC=clang CXX=clang++; fi
    cmake_args=(-DPUGS_SANITIZE=address,undefined -DPUGS_MODULES= -DPUGS_BUILD_BENCHMARKS=OFF)
    default_ctest=(-L unit)
    ;;
  tsan)
    build="${PUGS_SANITIZE_BUILD:-$root/build-tsan}"
    # core for pugs/core/parallel.h's test, raster, and masks for its parallel PNG reading and
    # writing (which brings io, and so PCL); the loops run on std::thread
    # (PUGS_PARALLEL_STD_THREADS), which TSan sees.
    cmake_args=(-DPUGS_SANITIZE=thread "-DPUGS_MODULES=core;io;raster;masks" -DPUGS_BUILD_BENCHMARKS=OFF
                -DPUGS_BUILD_APPS=OFF)
    default_targets="raster_test core_parallel_test masks_test"
    default_ctest=(-R '^(raster_test[.]|core_parallel_test[.]|masks_test[.]MaskSetTest[.])')
    ;;
  *)
    echo "usage: scripts/sanitize.sh asan|tsan [ctest args...]" >&2
    exit 2
    ;;
esac
ctest_args=("$@")
[ ${#ctest_args[@]} -eq 0 ] && ctest_args=("${default_ctest[@]}")

# Before the build: gtest_discover_tests runs each test binary as it is linked.
mkdir -p "$build"
# Suppressions (written into the build folder; each entry says why; docs/reliability.md).
cat > "$build/lsan.supp" <<'SUPP'
SUPP
# UBSan: clang checks the alignment of every static_cast downcast (GCC does not). oneTBB's
# concurrent_hash_map (used by OpenVDB's ValueAccessor registry, reached from our occupancy
# grids) casts its tagged sentinel pointers (rehash_req = 3) to node* before testing them with
# is_valid(); the value is never dereferenced. Third-party header, benign idiom.
cat > "$build/ubsan.supp" <<'SUPP'
alignment:oneapi/tbb/concurrent_hash_map.h
SUPP
# TSan: pugs' loops run on std::thread in the TSan build (pugs/core/parallel.h), so no TBB task
# code runs; libtbb itself (global_control, info) is not instrumented and never reported. Any
# entry added here must name the third-party frame and the reason.
# - libOpenNI2 (linked through PCL's io, loaded by every binary that links pugs::io): its static
#   initialisers unlock a mutex they already destroyed, before main; we never call it.
# - libgdal (loaded by OpenCV's imgcodecs): cv::imwrite takes two GDAL mutexes in both orders
#   on one thread (CPLAcquireMutex / CPLCreateOrAcquireMutexEx), a lock-order report that the
#   serial writer of 2026-12-22 gives too; GDAL's own locking, not ours.
cat > "$build/tsan.supp" <<'SUPP'
called_from_lib:libOpenNI2.so.0
mutex:libOpenNI2.so.0
deadlock:libgdal.so.32
SUPP

# Reports go to stderr (ctest --output-on-failure shows them); make every report fatal.
export ASAN_OPTIONS="detect_leaks=1:abort_on_error=0:strict_string_checks=1:detect_stack_use_after_return=1:check_initialization_order=1${ASAN_OPTIONS:+:$ASAN_OPTIONS}"
export LSAN_OPTIONS="suppressions=$build/lsan.supp:print_suppressions=0${LSAN_OPTIONS:+:$LSAN_OPTIONS}"
export UBSAN_OPTIONS="halt_on_error=1:print_stacktrace=1:suppressions=$build/ubsan.supp${UBSAN_OPTIONS:+:$UBSAN_OPTIONS}"
export TSAN_OPTIONS="exitcode=66:halt_on_error=1:second_deadlock_stack=1:suppressions=$build/tsan.supp${TSAN_OPTIONS:+:$TSAN_OPTIONS}"
if [ "${PUGS_SANITIZE_NO_BUILD:-0}" != 1 ]; then
  start=$(date +%s)
  generator=()
  command -v ninja > /dev/null && generator=(-G Ninja)
  # -O1 -g1: line tables are all a report needs; -O1 keeps stack traces exact (as the fuzzers).
  cmake -S "$root" -B "$build" "${generator[@]}" -DCMAKE_BUILD_TYPE=RelWithDebInfo \
    "-DCMAKE_CXX_FLAGS_RELWITHDEBINFO=-O1 -g1 -DNDEBUG" "-DCMAKE_C_FLAGS_RELWITHDEBINFO=-O1 -g1 -DNDEBUG" \
    -DPUGS_BUILD_TESTS=ON -DPUGS_ALLOW_INCOMPLETE=OFF "${cmake_args[@]}"
  targets=()
  for t in ${PUGS_TARGETS:-${default_targets:-}}; do targets+=(--target "$t"); done
  keep_going=()
  [ "${PUGS_SANITIZE_KEEP_GOING:-0}" = 1 ] && keep_going=(-- -k 0)
  set +e
  nice -n 10 cmake --build "$build" -j "${PUGS_JOBS:-1}" "${targets[@]}" "${keep_going[@]}"
  build_rc=$?
  set -e
  # PUGS_SANITIZE_KEEP_GOING=1: build what builds and test it (for measuring; CI leaves it off).
  [ "$build_rc" -ne 0 ] && [ "${PUGS_SANITIZE_KEEP_GOING:-0}" != 1 ] && exit "$build_rc"
  echo "sanitize.sh: $kind build took $(( $(date +%s) - start )) s"
fi

start=$(date +%s)
set +e
(cd "$build" && ctest --output-on-failure -j "${PUGS_JOBS:-1}" --timeout 900 "${ctest_args[@]}")
rc=$?
set -e
echo "sanitize.sh: $kind tests took $(( $(date +%s) - start )) s (exit $rc)"
exit $rc
