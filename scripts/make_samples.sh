#!/usr/bin/env bash
# Generates the pugs sample benchmark (ABO-500 layout) with Blender, headless, Cycles on CPU.
#   scripts/make_samples.sh [--out DIR] [--objects a,b] [--views N] [--resolution R] [--samples S]
#                           [--colmap a,b] [--shipped]
#   --out DIR        dataset root, default ../pugs_samples_full (outside the source tree)
#   --objects LIST   catalogue names (mug,stool,pan,bottle,cuttingboard,storagebox,pot,shelf,
#                    wirebasket,chair,lamp,cushion) or 'all' (default)
#   --views N        views per object (default 48); --resolution R (default 256); --samples S (32)
#   --colmap LIST    objects that also get colmap/sparse/0/*.txt (default mug,stool)
#   --shipped        regenerate the shipped copies in samples/ (mug,stool,pan; 48 views)
# Installs Blender through scripts/setup.sh --blender when it is missing.  Writes
# DIR/MANIFEST.sha256 (sha256 of every file, relative paths, C-locale sorted).
# Measured on 2 CPU cores shared with compile jobs: 1.5-3 min per object at the defaults
# (all 12: 25 min of rendering + 20 min of verification); --shipped: 32 min (all-view verify).
set -euo pipefail

here="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
root="$(cd "$here/.." && pwd)"
out="$root/../pugs_samples_full"
objects="all" views=48 resolution=256 samples=32 colmap="mug,stool" shipped=0 every=6
while [ $# -gt 0 ]; do
  case "$1" in
    --out) out="$2"; shift 2 ;;
    --objects) objects="$2"; shift 2 ;;
    --views) views="$2"; shift 2 ;;
    --resolution) resolution="$2"; shift 2 ;;
    --samples) samples="$2"; shift 2 ;;
    --colmap) colmap="$2"; shift 2 ;;
    --shipped) out="$root/samples"; objects="mug,stool,pan"; shipped=1; every=1; shift ;;
    -h|--help) sed -n '2,14p' "$0"; exit 0 ;;
    *) echo "make_samples.sh: unknown option '$1'" >&2; exit 2 ;;
  esac
done

if ! command -v blender >/dev/null 2>&1 || ! /usr/bin/python3 -c "import numpy" 2>/dev/null; then
  bash "$root/scripts/setup.sh" --blender
fi

mkdir -p "$out"
out="$(cd "$out" && pwd)"
start=$(date +%s)
blender -b --python-exit-code 1 -P "$root/scripts/blender/pugs_samples.py" -- \
  --out "$out" --objects "$objects" --views "$views" --resolution "$resolution" \
  --samples "$samples" --colmap "$colmap" 2>&1 | grep -v '^Fra:' || { echo "make_samples.sh: blender failed" >&2; exit 1; }
status=0
/usr/bin/python3 "$root/scripts/blender/verify_samples.py" "$out" --every "$every" | tee "$out/verify.jsonl" || status=1
if [ "$shipped" = 1 ]; then /usr/bin/python3 "$root/scripts/blender/gt_table.py" "$out" --readme; fi
(cd "$out" && find . -type f ! -name MANIFEST.sha256 -printf '%P\n' | LC_ALL=C sort | xargs -d '\n' sha256sum > MANIFEST.sha256)
echo "make_samples.sh: wrote $out in $(( $(date +%s) - start )) s"
[ "$status" = 0 ] || echo "make_samples.sh: verification FAILED (see $out/verify.jsonl)" >&2
exit "$status"
