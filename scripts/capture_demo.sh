#!/usr/bin/env bash
# The whole real-capture chain on the synthetic test capture (docs/capture.md, issue 11), one
# command: render the capture (a textured object with an ArUco marker on a textured table,
# handheld-like orbit), turn it into a scene with the real colmap (scripts/capture_to_scene.sh),
# run every stage (scripts/pugs_run.sh, which ends with the mass, scale source and grasp lines).
# Offline: the fixture's hand-written answer stands in for the language model.
#   scripts/capture_demo.sh [OUT] [--build DIR] [--threads N] [--iterations N]
# Defaults: OUT = out/capture_demo, build/ beside this script, 1 thread, 1500 iterations
# (2 m 11 s on an idle 2-core machine). Needs a build with tests (render_capture_fixture).
# Exit status: 0 done, 1 a step failed, 2 bad options.
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
out="$root/out/capture_demo" build="$root/build" threads=1 iterations=1500
positionals=()
while [ $# -gt 0 ]; do
  case "$1" in
    -h|--help) sed -n '2,10p' "$0" | sed 's/^# \{0,1\}//'; exit 0 ;;
    --build) build="${2:?}"; shift ;;
    --threads) threads="${2:?}"; shift ;;
    --iterations) iterations="${2:?}"; shift ;;
    -*) echo "capture_demo.sh: unknown option '$1' (see --help)" >&2; exit 2 ;;
    *) positionals+=("$1") ;;
  esac
  shift
done
[ ${#positionals[@]} -le 1 ] || { echo "capture_demo.sh: at most one OUT folder (see --help)" >&2; exit 2; }
[ ${#positionals[@]} -eq 1 ] && out="${positionals[0]}"
render="$build/modules/capture/render_capture_fixture"
[ -x "$render" ] || { echo "capture_demo.sh: $render not found: build with tests (scripts/build.sh $build -DPUGS_BUILD_TESTS=ON)" >&2; exit 1; }
answer="$root/modules/capture/tests/data/capture_answer.json"
mkdir -p "$out"
step() { echo "capture_demo.sh: $(date +%H:%M:%S) $*"; }

step "rendering the test capture (30 views) into $out/fixture"
[ -f "$out/fixture/transforms.json" ] || "$render" "$out/fixture" 30
step "capture_to_scene.sh (frames, colmap, masks, marker scale) -> $out/scene"
[ -f "$out/scene/capture.json" ] || bash "$root/scripts/capture_to_scene.sh" "$out/fixture/images" "$out/scene" \
  --camera-model PINHOLE --threads "$threads" --marker-length 0.06 --scale-from-answer "$answer" \
  --bin "$build/bin"
step "pugs_run.sh (every stage) -> $out/results"
bash "$root/scripts/pugs_run.sh" "$out/scene" "$out/results" --bin "$build/bin" --answer "$answer" \
  --iterations "$iterations" --threads "$threads" --gripper-width 0.12

step "done: $out/results/volume/report.html"
