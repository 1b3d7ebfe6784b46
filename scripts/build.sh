#!/usr/bin/env bash
# Configures and builds pugs (Release) in BUILD_DIR (default: build/).
#   scripts/build.sh [BUILD_DIR] [extra cmake args...]
# Set PUGS_JOBS to change the parallelism (default: number of cores) and PUGS_TARGETS to
# build only some targets (default: all).
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
build_dir="${1:-$root/build}"
shift || true
generator=()
if command -v ninja > /dev/null; then generator=(-G Ninja); fi
if [ -f "$build_dir/CMakeCache.txt" ] && ! grep -q "CMAKE_HOME_DIRECTORY:INTERNAL=$root\$" "$build_dir/CMakeCache.txt"; then
  echo "build.sh: $build_dir belongs to another source tree; remove it first" >&2
  exit 2
fi
cmake -S "$root" -B "$build_dir" "${generator[@]}" -DCMAKE_BUILD_TYPE=Release "$@"
targets=()
for t in ${PUGS_TARGETS:-}; do targets+=(--target "$t"); done
cmake --build "$build_dir" -j "${PUGS_JOBS:-$(nproc)}" "${targets[@]}"
