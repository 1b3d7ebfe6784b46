#!/usr/bin/env bash
# The main job on a shipped sample: installs dependencies, builds pugs, then loads the sample
# scene and its Gaussian cloud, prints what they hold and writes the converted files to
# out/<sample>/ (PCD, .splat, a COLMAP model of the cameras).
#   scripts/run_sample.sh [SAMPLE_ID]      default: pugs_mug_0001
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
sample="${1:-pugs_mug_0001}"
scene="$root/samples/scenes/$sample"
[ -d "$scene" ] || { echo "run_sample.sh: no sample '$sample' in samples/scenes" >&2; exit 2; }
bash "$root/scripts/setup.sh"
mkdir -p "$root/out"
PUGS_TARGETS="pugs_info pugs_convert" bash "$root/scripts/build.sh" "$root/build" -DPUGS_ALLOW_INCOMPLETE=OFF -DPUGS_MODULES= > "$root/out/build.log" 2>&1 ||
  { tail -40 "$root/out/build.log"; echo "run_sample.sh: build failed (full log: out/build.log)" >&2; exit 1; }
bin="$root/build/bin"
out="$root/out/$sample"
mkdir -p "$out"
echo "== Scene: $scene"
"$bin/pugs_info" "$scene"
echo "== Gaussians: $scene/gaussians_on_mesh.ply"
"$bin/pugs_info" "$scene/gaussians_on_mesh.ply"
echo "== Converting"
"$bin/pugs_convert" "$scene/gaussians_on_mesh.ply" "$out/gaussians.pcd"
"$bin/pugs_convert" "$out/gaussians.pcd" "$out/gaussians.splat"
"$bin/pugs_convert" "$scene" "$out/colmap/sparse/0" --colmap-format txt
"$bin/pugs_info" "$out/gaussians.pcd" --json > "$out/gaussians_info.json"
echo "== Wrote:"
ls -la "$out" "$out/colmap/sparse/0"
