#!/usr/bin/env bash
# Installs every dependency, builds pugs with its tests and runs the whole suite.
# This is the README's test command and what CI (.ci/run) calls; with PUGS_CI_SANITIZE=1 it
# then runs the TSan rasterizer tests and the whole ASan+UBSan unit suite.
#   scripts/test.sh [ctest args...]     e.g. scripts/test.sh -L unit   or   -LE slow
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
# --batch: Snakemake, which the workflow tests (tests/pipeline_test.cpp) run; --models:
# python3-onnx, which the scripts/prepare_onnx_model.py test runs.
bash "$root/scripts/setup.sh" --batch --models
build_dir="${PUGS_BUILD_DIR:-$root/build}"
# Strict: a module listing a missing source file fails here instead of being skipped.
bash "$root/scripts/build.sh" "$build_dir" -DPUGS_BUILD_TESTS=ON -DPUGS_ALLOW_INCOMPLETE=OFF -DPUGS_MODULES=
(cd "$build_dir" && ctest --output-on-failure -j "${PUGS_JOBS:-$(nproc)}" --timeout 900 "$@")
# Sanitizer suites (issue 12, docs/reliability.md), after the suite above passed:
# PUGS_CI_SANITIZE=1 (what .ci/run sets) runs the TSan rasterizer tests (build-tsan) and the
# whole ASan+UBSan unit suite (build-asan, clang: every module, app tests and the bad-input
# corpus); unset or 0 skips them (local runs). Any sanitizer report fails the run.
sanitize="${PUGS_CI_SANITIZE:-0}"
case "$sanitize" in
  0) ;;
  1)
    PUGS_JOBS="${PUGS_JOBS:-$(nproc)}" bash "$root/scripts/sanitize.sh" tsan
    PUGS_JOBS="${PUGS_JOBS:-$(nproc)}" bash "$root/scripts/sanitize.sh" asan -L unit
    ;;
  *) echo "test.sh: PUGS_CI_SANITIZE must be 0 or 1, not '$sanitize'" >&2; exit 2 ;;
esac
