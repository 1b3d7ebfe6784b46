#!/usr/bin/env bash
# Installs every dependency, builds pugs with its tests and runs the whole suite.
# This is the README's test command and what CI (.ci/run) calls; with PUGS_CI_SANITIZE=1 it
# then runs the TSan rasterizer tests and the ASan+UBSan unit suite.
#   scripts/test.sh [ctest args...]     e.g. scripts/test.sh -L unit   or   -LE slow
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
# --batch: Snakemake, which the workflow tests (tests/pipeline_test.cpp) run.
bash "$root/scripts/setup.sh" --batch
build_dir="${PUGS_BUILD_DIR:-$root/build}"
# Strict: a module listing a missing source file fails here instead of being skipped.
bash "$root/scripts/build.sh" "$build_dir" -DPUGS_BUILD_TESTS=ON -DPUGS_ALLOW_INCOMPLETE=OFF -DPUGS_MODULES=
(cd "$build_dir" && ctest --output-on-failure -j "${PUGS_JOBS:-$(nproc)}" --timeout 900 "$@")
# Sanitizer suites (issue 12, docs/reliability.md), after the suite above passed:
# PUGS_CI_SANITIZE=1 (what .ci/run sets) runs the TSan rasterizer tests and the ASan+UBSan
# unit tests of the parsers and the numerical core (core, io, raster, reconstruct, filters,
# eval, vlm: every fuzzed parser and the rasterizer) in their own build folders (build-tsan,
# build-asan); PUGS_CI_SANITIZE=all runs the ASan+UBSan unit suite of every module (about
# twice the build); unset or 0 skips them (local runs). Any sanitizer report fails the run.
sanitize="${PUGS_CI_SANITIZE:-0}"
if [ "$sanitize" = 1 ] || [ "$sanitize" = all ]; then
  PUGS_JOBS="${PUGS_JOBS:-$(nproc)}" bash "$root/scripts/sanitize.sh" tsan
  if [ "$sanitize" = all ]; then
    PUGS_JOBS="${PUGS_JOBS:-$(nproc)}" bash "$root/scripts/sanitize.sh" asan -L unit
  else
    asan_tests="core_test core_parallel_test core_atomic_file_test io_test raster_test raster_pcl_test reconstruct_test filters_test eval_test vlm_test vlm_answer_regression_test"
    PUGS_JOBS="${PUGS_JOBS:-$(nproc)}" PUGS_TARGETS="$asan_tests" bash "$root/scripts/sanitize.sh" asan \
      -L unit -R "^(${asan_tests// /|})[.]"
  fi
fi
