#!/usr/bin/env bash
# The main job on a shipped sample: installs dependencies, builds pugs, then runs every stage
# (scripts/pugs_run.sh) on the sample, offline: the sample's hand-written reference answer stands
# in for the language model, and without a configured CLIP model pugs_clip falls back to uniform
# material probabilities (it says so). Prints the object's mass and the report's path.
#   scripts/run_sample.sh [SAMPLE_ID] [pugs_run.sh options]     default: pugs_stool_0002
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
sample="pugs_stool_0002"
if [ $# -gt 0 ] && [ "${1#-}" = "$1" ]; then sample="$1"; shift; fi
scene="$root/samples/scenes/$sample"
[ -d "$scene" ] || { echo "run_sample.sh: no sample '$sample' in samples/scenes" >&2; exit 2; }
bash "$root/scripts/setup.sh"
mkdir -p "$root/out"
echo "run_sample.sh: building (log: out/build.log)"
PUGS_TARGETS=pugs_apps \
  bash "$root/scripts/build.sh" "$root/build" -DPUGS_ALLOW_INCOMPLETE=OFF -DPUGS_MODULES= > "$root/out/build.log" 2>&1 ||
  { tail -40 "$root/out/build.log"; echo "run_sample.sh: build failed (full log: out/build.log)" >&2; exit 1; }
exec bash "$root/scripts/pugs_run.sh" "$scene" "$root/out/$sample" --bin "$root/build/bin" "$@"
