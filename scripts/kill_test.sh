#!/usr/bin/env bash
# Fault injection (issue 12, docs/reliability.md): runs an app on a sample input N times, sends
# SIGKILL at a random moment of each run, and checks that every output file is then absent,
# the previous complete output, or the new complete output (byte-identical to a reference run;
# JSON compared without its timing fields) - never truncated or corrupt. Every run starts from
# either no output or a previous complete output (made by a different command), alternately.
# After each kill the same command is rerun to completion (as the pipeline would on resume) and
# must reproduce the reference exactly (after every kill; every 10th for reconstruct).
#   scripts/kill_test.sh APP [N]     APP: convert_pcd convert_ply convert_colmap reconstruct
#                                    volume vlm eval masks region_features segment sources
#                                    clip propagate capture, or all (default N 100)
#   scripts/kill_test.sh diskfull    a 64 KiB tmpfs (root) or ulimit -f: each app must fail
#                                    with exit 1, a clear error and no partial file
# Env: PUGS_BUILD_DIR (default build), PUGS_KILL_SEED (default 1), PUGS_KILL_RESUME_EVERY.
# Exit 1 when any run left a corrupt file, a resumed run failed or left a killed run's
# temporary behind, or an output written as a whole (WHOLE=1) held files of two runs.
# New apps: add a spec_<name>.
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
build="${PUGS_BUILD_DIR:-$root/build}"
case "$build" in /*) ;; *) build="$root/$build";; esac
bin="$build/bin"
mode="${1:-}"
runs="${2:-100}"
seed="${PUGS_KILL_SEED:-1}"
samples="$root/samples"
# The system interpreter: a pyenv shim costs seconds per call on a loaded machine.
python=python3
[ -x /usr/bin/python3 ] && python=/usr/bin/python3
mug="$samples/scenes/pugs_mug_0001"
stool="$samples/scenes/pugs_stool_0002"
work="$(mktemp -d "${TMPDIR:-/tmp}/pugs_kill.XXXXXX")"
trap 'rm -rf "$work"' EXIT

# Shared inputs: a Gaussian PCD (the mug's mesh-sampled Gaussians) and a second, different one.
prepare_inputs() {
  [ -f "$work/in/mug.pcd" ] && return
  mkdir -p "$work/in"
  "$bin/pugs_convert" -q "$mug/gaussians_on_mesh.ply" "$work/in/mug.pcd"
  "$bin/pugs_convert" -q "$mug/gaussians_on_mesh.ply" "$work/in/mug_ascii.pcd" --pcd-encoding ascii
  printf '{"PUGS": {"pugs_mug_0001": [0.25, 0.4], "pugs_stool_0002": [1.0, 2.5], "pugs_pan_0003": 0.9}}\n' > "$work/in/preds_all.json"
  printf '{"pugs_mug_0001": [0.2, 0.3], "pugs_stool_0002": [1.5, 2.0], "pugs_pan_0003": [0.5, 1.1]}\n' > "$work/in/preds.json"
  printf '{"pugs_mug_0001": 0.5}\n' > "$work/in/preds_other.json"
}

# Tiny inputs for the later stages (each run well under two seconds): the mug with 2 views
# (masks) or 4 views, 2000 of its mesh-sampled Gaussians, and each stage's input made once.
prepare_stage_inputs() {
  [ -f "$work/in/clip/sources.pcd" ] && return
  prepare_inputs
  local in="$work/in"
  "$python" - "$mug" "$in" <<'PY'
import json, os, sys
mug, out = sys.argv[1], sys.argv[2]
doc = json.load(open(os.path.join(mug, "transforms.json")))
for name, step in (("tiny2", 24), ("tiny4", 12)):
    d = dict(doc); d["frames"] = doc["frames"][::step]
    os.makedirs(os.path.join(out, name), exist_ok=True)
    json.dump(d, open(os.path.join(out, name, "transforms.json"), "w"), indent=1)
    for entry in ("images", "gt", "ground_truth.json", "mesh.ply"):
        link = os.path.join(out, name, entry)
        if not os.path.lexists(link): os.symlink(os.path.join(mug, entry), link)
# Every 5th point of the ascii PCD (10000 -> 2000 Gaussians).
lines = open(os.path.join(out, "mug_ascii.pcd")).read().splitlines()
data = next(i for i, l in enumerate(lines) if l.startswith("DATA")) + 1
rows = lines[data:][::5]
head = [("WIDTH %d" % len(rows)) if l.startswith("WIDTH") else ("POINTS %d" % len(rows)) if l.startswith("POINTS") else l
        for l in lines[:data]]
open(os.path.join(out, "small.pcd"), "w").write("\n".join(head + rows) + "\n")
os.makedirs(os.path.join(out, "photos"), exist_ok=True)
for i in range(0, 36, 6):
    name = "pugs_mug_0001_%02d.png" % i
    link = os.path.join(out, "photos", name)
    if not os.path.lexists(link): os.symlink(os.path.join(mug, "images", name), link)
PY
  "$bin/pugs_masks" -q "$in/tiny2" "$in/masks" --threads 1
  "$bin/pugs_region_features" -q "$in/small.pcd" "$in/tiny2" "$in/masks" "$in/features" --iterations 10 --feature-images 0 --threads 1
  "$bin/pugs_vlm" -q "$mug" "$in/materials.json" --response "$mug/reference_answer.json" --no-cache
  "$bin/pugs_sources" -q "$in/features/gaussians.pcd" "$in/tiny4" "$in/sources" --threads 1
  "$bin/pugs_sources" -q "$in/features/gaussians.pcd" "$in/tiny4" "$in/sources_coarse" --voxel 0.05 --threads 1
  "$bin/pugs_clip" -q "$in/sources/sources.pcd" "$in/tiny4" "$in/materials.json" "$in/clip" --part-labels --threads 1
}

# spec_<app> sets CMD and ALT (arrays; the word OUT is replaced by the output folder) and may
# set RESUME_EVERY (rerun after every k-th kill; default every kill).
spec_convert_pcd() { CMD=(pugs_convert "$mug/gaussians_on_mesh.ply" OUT/g.pcd); ALT=(pugs_convert "$work/in/mug_ascii.pcd" OUT/g.pcd --pcd-encoding ascii --min-opacity 0.5); }
spec_convert_ply() { CMD=(pugs_convert "$work/in/mug.pcd" OUT/g.ply); ALT=(pugs_convert "$work/in/mug.pcd" OUT/g.ply --ascii-ply --sh-degree 0); }
spec_convert_colmap() { WHOLE=1; CMD=(pugs_convert "$mug" OUT/model --colmap-format bin); ALT=(pugs_convert "$stool" OUT/model --colmap-format bin); }
spec_reconstruct() { WHOLE=1; CMD=(pugs_reconstruct "$mug" OUT/r --iterations 20 --downscale 4 --seed 1 --threads 1); ALT=(pugs_reconstruct "$mug" OUT/r --iterations 10 --downscale 4 --seed 2 --threads 1); RESUME_EVERY=10; }
spec_volume() { WHOLE=1; CMD=(pugs_volume "$work/in/mug.pcd" OUT/v --no-vdb --opacity-threshold 0.3 --threads 1); ALT=(pugs_volume "$work/in/mug.pcd" OUT/v --no-vdb --opacity-threshold 0.5 --threads 1); }
spec_vlm() { CMD=(pugs_vlm "$mug" OUT/materials.json --response "$mug/reference_answer.json" --no-cache); ALT=(pugs_vlm "$stool" OUT/materials.json --response "$stool/reference_answer.json" --no-cache); }
spec_eval() { WHOLE=1; CMD=(pugs_eval "$work/in/preds.json" OUT/eval --truth "$samples"); ALT=(pugs_eval "$work/in/preds_other.json" OUT/eval --truth "$samples" --skip-missing); }
# The later stages (inputs from prepare_stage_inputs; STAGE=1). WHOLE=1: the output folder is
# written as a whole (staging folder swapped in), so a kill must leave it entirely previous,
# entirely new or absent ("mixed" fails).
spec_masks() { STAGE=1; WHOLE=1; CMD=(pugs_masks "$work/in/tiny2" OUT/m --threads 1); ALT=(pugs_masks "$work/in/tiny2" OUT/m --superpixel-size 12 --threads 1); }
spec_region_features() { STAGE=1; WHOLE=1; CMD=(pugs_region_features "$work/in/small.pcd" "$work/in/tiny2" "$work/in/masks" OUT/f --iterations 20 --feature-images 1 --seed 1 --threads 1); ALT=(pugs_region_features "$work/in/small.pcd" "$work/in/tiny2" "$work/in/masks" OUT/f --iterations 10 --feature-images 1 --seed 2 --threads 1); }
spec_segment() { STAGE=1; WHOLE=1; CMD=(pugs_segment "$work/in/features/gaussians.pcd" OUT/s --clusters 3 --threads 1); ALT=(pugs_segment "$work/in/features/gaussians.pcd" OUT/s --clusters 2 --threads 1); }
spec_sources() { STAGE=1; WHOLE=1; CMD=(pugs_sources "$work/in/features/gaussians.pcd" "$work/in/tiny4" OUT/src --threads 1); ALT=(pugs_sources "$work/in/features/gaussians.pcd" "$work/in/tiny4" OUT/src --voxel 0.05 --threads 1); }
spec_clip() { STAGE=1; WHOLE=1; CMD=(pugs_clip "$work/in/sources/sources.pcd" "$work/in/tiny4" "$work/in/materials.json" OUT/c --part-labels --threads 1); ALT=(pugs_clip "$work/in/sources_coarse/sources.pcd" "$work/in/tiny4" "$work/in/materials.json" OUT/c --part-labels --threads 1); }
spec_propagate() { STAGE=1; WHOLE=1; CMD=(pugs_propagate "$work/in/features/gaussians.pcd" "$work/in/clip/sources.pcd" "$work/in/materials.json" OUT/p --render-views 1 --scene "$work/in/tiny4" --threads 1); ALT=(pugs_propagate "$work/in/features/gaussians.pcd" "$work/in/clip/sources.pcd" "$work/in/materials.json" OUT/p --method knn --render-views 1 --scene "$work/in/tiny4" --threads 1); }
spec_capture() { STAGE=1; WHOLE=1; CMD=(pugs_capture frames "$work/in/photos" OUT/fr --threads 1); ALT=(pugs_capture frames "$work/in/photos" OUT/fr --max-frames 3 --threads 1); }
all_apps=(convert_pcd convert_ply convert_colmap reconstruct volume vlm eval masks region_features segment sources clip propagate capture)

# run_cmd OUTDIR CMD... : the command with OUT replaced, in the background or not.
expand() {
  local out="$1"; shift
  EXPANDED=("$bin/$1"); shift
  local a
  for a in "$@"; do EXPANDED+=("${a//OUT/$out}"); done
}

# Compares OUT against the reference and the previous output: prints one verdict line.
check() {
  "$python" - "$@" <<'PY'
import json, os, re, sys
run, ref, prev = sys.argv[1], sys.argv[2], sys.argv[3]
VOLATILE = {"timings_s", "timing", "seconds", "ms", "threads", "wall_s", "date", "created"}
# Temporaries: WriteFileAtomically/WriteFolderAtomically's ".<name>.<pid>[-<host>].<n>.tmp"
# and the staging/aside folders of writers with their own scheme (".<name>.<pid>.tmp|old",
# "<name>.tmp|old.<pid>"); anything inside such a folder is part of it.
TMP = re.compile(r"^\..*\.(tmp|old)$|\.(tmp|old)\.[0-9]+$")
def is_tmp(rel): return any(TMP.search(part) for part in rel.split(os.sep))
def files(d):
    out = {}
    if not os.path.isdir(d): return out
    for base, _, names in os.walk(d):
        for n in names:
            p = os.path.join(base, n)
            out[os.path.relpath(p, d)] = p
    return out
def strip(j):
    if isinstance(j, dict): return {k: strip(v) for k, v in j.items() if k not in VOLATILE}
    if isinstance(j, list): return [strip(v) for v in j]
    return j
def same(a, b):
    with open(a, "rb") as f: x = f.read()
    with open(b, "rb") as f: y = f.read()
    if x == y: return True
    if a.endswith(".json"):
        try: return strip(json.loads(x)) == strip(json.loads(y))
        except ValueError: return False
    return False
r, R, P = files(run), files(ref), files(prev) if prev != "-" else {}
tmp = [k for k in r if is_tmp(k)]
kinds, corrupt = set(), []
for name in sorted(set(R) | set(P) | set(r)):
    if name in tmp: continue
    if name not in R and name in P and name in r and same(r[name], P[name]):
        continue  # a previous run's file this command does not write (another label): stale, intact
    if name not in r: kinds.add("absent"); continue
    # A file both outputs have alike (the same cameras.bin of two scenes) says nothing.
    if name in R and name in P and same(R[name], P[name]) and same(r[name], R[name]): continue
    if name in R and same(r[name], R[name]): kinds.add("new"); continue
    if name in P and same(r[name], P[name]): kinds.add("previous"); continue
    corrupt.append(name)
if corrupt: verdict = "corrupt:" + ",".join(corrupt)
elif not kinds and r: verdict = "previous"  # only files the two outputs share: intact either way
elif kinds <= {"absent"}: verdict = "none"
elif kinds == {"new"}: verdict = "new"
elif kinds == {"previous"}: verdict = "previous"
elif kinds == {"previous", "absent"} and not set(P) - set(r) - set(R): verdict = "previous"
elif kinds == {"new", "absent"} and not set(R) - set(r): verdict = "new"  # the previous run's extra files went with it
else: verdict = "mixed:" + "+".join(sorted(kinds))
print(verdict, len(tmp))
PY
}

# Temporaries left in OUT (files or folders, counted once): "CORE OTHER", CORE those in the
# format of core's atomic writers (which the next run of the same output removes).
count_temps() {
  "$python" - "$1" <<'PY'
import os, re, sys
CORE = re.compile(r"^\..+\.[0-9]+(-[A-Za-z0-9_-]+)?\.[0-9]+\.tmp$")
OTHER = re.compile(r"^\..*\.(tmp|old)$|\.(tmp|old)\.[0-9]+$")
core = other = 0
for base, dirs, names in os.walk(sys.argv[1]):
    for n in list(dirs) + names:
        if CORE.match(n): core += 1
        elif OTHER.search(n): other += 1
        else: continue
        if n in dirs: dirs.remove(n)
print(core, other)
PY
}

# True when every file of the reference exists in OUT with the reference's content.
check_all_new() {
  "$python" - "$1" "$2" <<'PY'
import json, os, sys
run, ref = sys.argv[1], sys.argv[2]
VOLATILE = {"timings_s", "timing", "seconds", "ms", "threads", "wall_s", "date", "created"}
def strip(j):
    if isinstance(j, dict): return {k: strip(v) for k, v in j.items() if k not in VOLATILE}
    if isinstance(j, list): return [strip(v) for v in j]
    return j
for base, _, names in os.walk(ref):
    for n in names:
        r = os.path.join(base, n); o = os.path.join(run, os.path.relpath(r, ref))
        if not os.path.isfile(o): sys.exit(1)
        x, y = open(r, "rb").read(), open(o, "rb").read()
        if x != y and not (n.endswith(".json") and strip(json.loads(x)) == strip(json.loads(y))): sys.exit(1)
PY
}

kill_app() {
  local app="$1" n="$2"
  RESUME_EVERY=1 STAGE=0 WHOLE=0
  "spec_$app"
  [ "$STAGE" = 0 ] || prepare_stage_inputs
  local wall_start=$SECONDS
  local resume_every="${PUGS_KILL_RESUME_EVERY:-$RESUME_EVERY}"
  local base="$work/$app"
  rm -rf "$base"; mkdir -p "$base"
  # Reference and previous outputs, and the reference run time.
  expand "$base/ref" "${CMD[@]}"
  local t0 t1
  t0=$(date +%s.%N)
  "${EXPANDED[@]}" -q
  t1=$(date +%s.%N)
  local duration
  duration=$(awk -v a="$t0" -v b="$t1" 'BEGIN{print b-a}')
  expand "$base/prev" "${ALT[@]}"
  "${EXPANDED[@]}" -q
  local none=0 previous=0 new=0 mixed=0 corrupt=0 tmp_total=0 resumed=0 resume_failed=0
  local stale_core=0 stale_other=0 mixed_failed=0
  local i
  for ((i = 1; i <= n; i++)); do
    local out="$base/run" prev="-"
    rm -rf "$out"; mkdir -p "$out"
    if (( i % 2 == 0 )); then cp -a "$base/prev/." "$out/"; prev="$base/prev"; fi
    # Half the kills anywhere in the run, half in its last third (where outputs are written).
    local delay
    delay=$(awk -v s="$((seed * 100003 + i))" -v t="$duration" -v i="$i" \
      'BEGIN{srand(s); r=rand(); if (i % 4 < 2) print r*t*1.05; else print t*(0.67+0.4*r)}')
    expand "$out" "${CMD[@]}"
    "${EXPANDED[@]}" -q > /dev/null 2>&1 &
    local pid=$!
    sleep "$delay"
    kill -KILL "$pid" 2> /dev/null || true
    wait "$pid" 2> /dev/null || true
    local verdict tmps
    read -r verdict tmps < <(check "$out" "$base/ref" "$prev")
    tmp_total=$((tmp_total + tmps))
    case "$verdict" in
      none) none=$((none + 1));;
      previous) previous=$((previous + 1));;
      new) new=$((new + 1));;
      mixed*) mixed=$((mixed + 1)); echo "kill_test: $app run $i (delay ${delay}s): $verdict" >&2
              [ "$WHOLE" = 0 ] || mixed_failed=$((mixed_failed + 1));;
      *) corrupt=$((corrupt + 1)); echo "kill_test: $app run $i (delay ${delay}s): $verdict" >&2
         mkdir -p "$build/kill-test-failures"; cp -a "$out" "$build/kill-test-failures/$app-$i";;
    esac
    if (( resume_every > 0 && i % resume_every == 0 )); then
      resumed=$((resumed + 1))
      if ! "${EXPANDED[@]}" -q > /dev/null 2>&1; then
        resume_failed=$((resume_failed + 1)); echo "kill_test: $app run $i: rerun after the kill failed" >&2
      else
        # Every reference file must now be the new one (a previous run's file the new run
        # does not write, another label say, may stay).
        check_all_new "$out" "$base/ref" || {
          resume_failed=$((resume_failed + 1)); echo "kill_test: $app run $i: rerun did not reproduce the reference" >&2; }
        # The killed run's temporaries: the rerun of the same output removes core's kind.
        local left_core left_other
        read -r left_core left_other < <(count_temps "$out")
        stale_core=$((stale_core + left_core)); stale_other=$((stale_other + left_other))
        (( left_core == 0 )) || echo "kill_test: $app run $i: $left_core temporaries of the killed run left after the rerun" >&2
      fi
    fi
  done
  printf 'kill_test: %-15s %3d kills (reference run %.2fs): none %d, previous %d, new %d, mixed %d%s, corrupt %d; temp files left by kills %d; reruns %d, failed %d, temporaries left after them %d (+%d of other writers); wall %d s\n' \
    "$app" "$n" "$duration" "$none" "$previous" "$new" "$mixed" "$([ "$WHOLE" = 1 ] && echo ' (whole-folder output)')" \
    "$corrupt" "$tmp_total" "$resumed" "$resume_failed" "$stale_core" "$stale_other" "$((SECONDS - wall_start))"
  [ "$corrupt" -eq 0 ] && [ "$resume_failed" -eq 0 ] && [ "$mixed_failed" -eq 0 ] && [ "$stale_core" -eq 0 ]
}

# Full disk: each app writes into a full 64 KiB file system (a tmpfs filled up, when we may
# mount one; else ulimit -f with SIGXFSZ ignored so writes past 64 KiB fail with EFBIG). It must exit 1 with one error line
# naming the output, leave no file (not even its temporary), and keep a previous output intact.
diskfull() {
  prepare_inputs
  local disk="$work/disk" how
  mkdir -p "$disk"
  if [ "$(id -u)" = 0 ] && mount -t tmpfs -o size=64k pugs_kill_test "$disk" 2> /dev/null; then
    how="tmpfs 64 KiB"
    trap 'umount "$work/disk" 2> /dev/null; rm -rf "$work"' EXIT
  else
    how="ulimit -f 128 (64 KiB)"
  fi
  local failed=0 app
  for app in convert_pcd convert_ply convert_colmap reconstruct vlm; do
    "spec_$app"
    rm -rf "${disk:?}"/*
    mkdir -p "$disk/out"
    printf 'previous\n' > "$disk/out/keep.txt"
    # Fill what is left (tmpfs): the app finds a full disk.
    [ "$how" = "tmpfs 64 KiB" ] && { dd if=/dev/zero of="$disk/filler" bs=4k 2> /dev/null || true; }
    expand "$disk/out" "${CMD[@]}"
    local rc=0 err
    if [ "$how" = "tmpfs 64 KiB" ]; then
      err=$("${EXPANDED[@]}" -q 2>&1 > /dev/null) || rc=$?
    else
      err=$( (trap '' XFSZ; ulimit -f 128; exec "${EXPANDED[@]}" -q) 2>&1 > /dev/null) || rc=$?
    fi
    local left
    left=$(find "$disk/out" -type f ! -name keep.txt | wc -l)
    local verdict=ok
    if [ "$rc" -ne 1 ] || [ "$(printf '%s\n' "$err" | wc -l)" -ne 1 ] || [ "$left" -ne 0 ] || \
       [ "$(cat "$disk/out/keep.txt")" != previous ]; then
      verdict=FAILED; failed=1
    fi
    printf 'kill_test: diskfull %-15s (%s): %s, exit %d, files left %d: %s\n' "$app" "$how" "$verdict" "$rc" "$left" "$err"
  done
  return $failed
}

case "$mode" in
  diskfull) diskfull; exit $? ;;
  all) apps=("${all_apps[@]}") ;;
  convert_pcd|convert_ply|convert_colmap|reconstruct|volume|vlm|eval|masks|region_features|segment|sources|clip|propagate|capture) apps=("$mode") ;;
  *) echo "usage: scripts/kill_test.sh APP|all|diskfull [N]   (APP: ${all_apps[*]})" >&2; exit 2 ;;
esac
case "$runs" in ''|*[!0-9]*) echo "kill_test.sh: N must be a whole number" >&2; exit 2;; esac
for app in "${apps[@]}"; do
  "spec_$app"
  [ -x "$bin/${CMD[0]}" ] || { echo "kill_test.sh: $bin/${CMD[0]} is not built" >&2; exit 1; }
done
prepare_inputs
status=0
for app in "${apps[@]}"; do kill_app "$app" "$runs" || status=1; done
exit $status
