#!/usr/bin/env bash
# Builds the libFuzzer targets of fuzz/ (clang, ASan+UBSan, own build folder) and runs each
# for SECONDS, one after the other, at nice 19; writes a JSON and a Markdown summary
# (executions, cov:/ft: from libFuzzer's final stats, crashes) to BUILD/fuzz-results/.
#   scripts/fuzz.sh [SECONDS] [TARGET...]    (default 60 s, every target)
# Env: PUGS_FUZZ_BUILD (default build-fuzz), PUGS_JOBS (default 1), PUGS_FUZZ_NICE (default 19),
# PUGS_FUZZ_NO_BUILD=1 to
# reuse a build, PUGS_FUZZ_ARGS extra libFuzzer flags. Exit status 1 if any target found a
# crash, hang, leak or sanitizer report (its input is kept in fuzz-results/<target>/).
# The corpus grows in BUILD/corpus/<target> across runs; seeds come from fuzz_make_seeds
# (pugs' own writers) and the shipped fixtures (tests/data, samples/). See docs/reliability.md.
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
seconds="${1:-60}"
shift || true
case "$seconds" in ''|*[!0-9]*) echo "fuzz.sh: SECONDS must be a whole number, got '$seconds'" >&2; exit 2;; esac
all_targets=(pcd ply colmap_bin colmap_txt transforms answer materials_json mask_index visibility)
targets=("$@")
[ ${#targets[@]} -eq 0 ] && targets=("${all_targets[@]}")
for t in "${targets[@]}"; do
  [[ " ${all_targets[*]} " == *" $t "* ]] || { echo "fuzz.sh: unknown target '$t' (known: ${all_targets[*]})" >&2; exit 2; }
done
build="${PUGS_FUZZ_BUILD:-$root/build-fuzz}"
case "$build" in /*) ;; *) build="$root/$build";; esac

if [ "${PUGS_FUZZ_NO_BUILD:-0}" != 1 ]; then
  command -v clang++ > /dev/null || { echo "fuzz.sh: clang++ not found (scripts/setup.sh installs clang, libclang-rt-14-dev)" >&2; exit 1; }
  fuzz_targets=(fuzz_make_seeds)
  for t in "${targets[@]}"; do fuzz_targets+=("fuzz_$t"); done
  CC=clang CXX=clang++ PUGS_JOBS="${PUGS_JOBS:-1}" PUGS_TARGETS="${fuzz_targets[*]}" nice -n 10 \
    "$root/scripts/build.sh" "$build" -DPUGS_BUILD_FUZZERS=ON -DPUGS_MODULES='core;io' \
    -DPUGS_BUILD_TESTS=OFF -DPUGS_BUILD_BENCHMARKS=OFF -DPUGS_BUILD_APPS=OFF -DPUGS_ALLOW_INCOMPLETE=OFF \
    -DCMAKE_CXX_FLAGS_RELEASE=-O1  # -O1 with assertions on: the usual fuzzing trade-off
fi

# Seeds: generated files plus the shipped fixtures (small ones: libFuzzer's default max_len
# follows the largest seed).
seeds="$build/seeds"
rm -rf "$seeds"
"$build/fuzz/fuzz_make_seeds" "$seeds"
marker=$'\n%%pugs-fuzz-next-file%%\n'
mkdir -p "$seeds/transforms"
for f in "$root"/tests/data/colmap_cube/transforms.json "$root"/tests/data/abo500_layout/scenes/*/transforms.json; do
  cp "$f" "$seeds/transforms/$(basename "$(dirname "$f")").json"
done
for f in "$root"/samples/scenes/*/reference_answer.json; do
  cp "$f" "$seeds/answer/$(basename "$(dirname "$f")").json"
done
mug="$root/samples/scenes/pugs_mug_0001/colmap/sparse/0"
if [ -f "$mug/cameras.txt" ]; then  # the mug's model, with its first 20 points
  { cat "$mug/cameras.txt"; printf '%s' "$marker"; cat "$mug/images.txt"; printf '%s' "$marker"; head -n 23 "$mug/points3D.txt"; } \
    > "$seeds/colmap_txt/pugs_mug_0001"
fi

results="$build/fuzz-results"
mkdir -p "$results"
# Stack traces in the logs; leaks count (LSan is part of ASan here).
export UBSAN_OPTIONS="print_stacktrace=1${UBSAN_OPTIONS:+:$UBSAN_OPTIONS}"
export ASAN_OPTIONS="detect_leaks=1${ASAN_OPTIONS:+:$ASAN_OPTIONS}"
fuzz_tmp="$(mktemp -d "${TMPDIR:-/tmp}/pugs_fuzz.XXXXXX")"
trap 'rm -rf "$fuzz_tmp"' EXIT
status=0
json_rows=()
md_rows=()
for t in "${targets[@]}"; do
  corpus="$build/corpus/$t"
  out="$results/$t"
  mkdir -p "$corpus" "$out"
  rm -f "$out"/crash-* "$out"/timeout-* "$out"/leak-* "$out"/oom-* "$out"/slow-unit-*
  dict=()
  [ -f "$root/fuzz/dicts/$t.dict" ] && dict=(-dict="$root/fuzz/dicts/$t.dict")
  echo "fuzz.sh: $t for ${seconds}s"
  start=$(date +%s)
  set +e
  # -timeout: one input may take at most 10 s (a hang); -rss_limit_mb: 2 GB (an allocation
  # bomb is a finding); -close_fd_mask=1 keeps the parsers' stdout out of the log.
  # CPU seconds matter more than wall seconds on a shared machine: bash's `time` records them.
  TIMEFORMAT='%U %S'
  { time PUGS_FUZZ_TMP="$fuzz_tmp" nice -n "${PUGS_FUZZ_NICE:-19}" "$build/fuzz/fuzz_$t" "$corpus" "$seeds/$t" "${dict[@]}" \
    -max_total_time="$seconds" -timeout=10 -rss_limit_mb=2048 -print_final_stats=1 \
    -artifact_prefix="$out/" -close_fd_mask=1 ${PUGS_FUZZ_ARGS:-} > "$out/log.txt" 2>&1 ; } 2> "$out/cpu.txt"
  rc=$?
  cpu=$(awk '{printf "%.0f", $1 + $2}' "$out/cpu.txt" 2> /dev/null || echo 0)
  set -e
  wall=$(( $(date +%s) - start ))
  last=$(grep -E '^#[0-9]+' "$out/log.txt" | tail -n 1 || true)
  execs=$(grep -oE 'stat::number_of_executed_units: +[0-9]+' "$out/log.txt" | grep -oE '[0-9]+$' || echo 0)
  cov=$(echo "$last" | grep -oE 'cov: [0-9]+' | grep -oE '[0-9]+' || echo 0)
  ft=$(echo "$last" | grep -oE 'ft: [0-9]+' | grep -oE '[0-9]+' || echo 0)
  corp=$(echo "$last" | grep -oE 'corp: [0-9]+' | grep -oE '[0-9]+' || echo 0)
  rss=$(grep -oE 'stat::peak_rss_mb: +[0-9]+' "$out/log.txt" | grep -oE '[0-9]+$' || echo 0)
  findings=$(find "$out" -maxdepth 1 \( -name 'crash-*' -o -name 'timeout-*' -o -name 'leak-*' -o -name 'oom-*' \) | wc -l)
  verdict=ok
  if [ "$rc" -ne 0 ] || [ "$findings" -ne 0 ]; then verdict=FINDING; status=1; fi
  echo "fuzz.sh: $t: $verdict (exit $rc, ${execs:-0} executions, cov ${cov:-0}, ft ${ft:-0}, corpus ${corp:-0}, ${wall}s, ${cpu:-0} CPU s)"
  json_rows+=("{\"target\": \"$t\", \"seconds\": $wall, \"cpu_seconds\": ${cpu:-0}, \"executions\": ${execs:-0}, \"cov\": ${cov:-0}, \"ft\": ${ft:-0}, \"corpus\": ${corp:-0}, \"peak_rss_mb\": ${rss:-0}, \"exit\": $rc, \"findings\": $findings}")
  md_rows+=("| $t | $wall | ${cpu:-0} | ${execs:-0} | ${cov:-0} | ${ft:-0} | ${corp:-0} | ${rss:-0} | $findings |")
done

stamp="$(date -u +%Y-%m-%dT%H:%M:%SZ)"
{
  echo "{\"date\": \"$stamp\", \"seconds_per_target\": $seconds, \"targets\": ["
  for i in "${!json_rows[@]}"; do
    sep=","; [ "$i" -eq $(( ${#json_rows[@]} - 1 )) ] && sep=""
    echo "  ${json_rows[$i]}$sep"
  done
  echo "]}"
} > "$results/summary.json"
{
  echo "Fuzzing, $stamp, ${seconds} s per target, $(nproc) cores, load $(cut -d' ' -f1-3 /proc/loadavg)"
  echo
  echo "| target | wall s | CPU s | executions | cov | ft | corpus | peak RSS MB | findings |"
  echo "|---|---|---|---|---|---|---|---|---|"
  printf '%s\n' "${md_rows[@]}"
} > "$results/summary.md"
cat "$results/summary.md"
exit $status
