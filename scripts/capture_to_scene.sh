#!/usr/bin/env bash
# Turns a phone video or a folder of photos of one object on a table into a pugs scene:
# sharp frames (pugs_capture frames), COLMAP on the CPU (features, matching, mapping,
# undistortion to PINHOLE), then object masks, metric scale and the scene (pugs_capture scene).
#
#   scripts/capture_to_scene.sh VIDEO_OR_FOLDER OUT [options]
#
# OUT receives images/ (RGBA, alpha = object mask), transforms.json (metres; only when a marker,
# --object-height or the language model's size estimate gave the scale), colmap/sparse/0/ and
# capture.json (its scale.source says which: aruco, known_dimension, language_model or none). Intermediate files and
# one log per COLMAP step go to the work folder (default OUT.work), kept for inspection.
#
# Options:
#   --marker-length M     side of the printed ArUco marker's black square, metres (recommended)
#   --marker-dict D       ArUco dictionary (default DICT_4X4_50)
#   --marker-id I         marker id to use (default: the one seen in most frames)
#   --object-height M     known object height above the table, metres (scale without a marker)
#   --scale-from-answer F a language-model answer (pugs_vlm's materials.json, a raw model answer
#                         or a reference answer) whose object_size_m gives the scale when there is
#                         neither a marker nor --object-height (with either it is only compared)
#   --vlm                 ask the configured model (PUGS_VLM_URL, ...; docs/vlm.md) about the
#                         middle kept frame with --prompt materials_full_v2 and use its answer as
#                         --scale-from-answer (WORK/vlm/materials.json)
#   --every N             keep the sharpest of every N frames (default 5 for a video, 1 for photos)
#   --max-size PX         downscale frames to this longer side (default 1600)
#   --max-frames N        keep at most N frames, evenly spread (default 150)
#   --blur-ratio R        drop frames sharper than less than R x the median (default 0.4)
#   --camera-model M      COLMAP camera model (default SIMPLE_RADIAL; PINHOLE for known-undistorted input)
#   --matcher M           auto (exhaustive up to 150 frames, else sequential), exhaustive, sequential
#   --max-features N      SIFT features per frame (default 4096)
#   --threads N           threads for COLMAP (default: all cores)
#   --work DIR            work folder (default OUT.work)
#   --bin DIR             pugs programs (default: build/bin beside this script)
#   -h, --help            this text
# Exit status: 0 done, 1 a step failed (the message says which and what to try), 2 bad options.
set -euo pipefail

usage() { sed -n '2,/^# Exit status/p' "$0" | sed 's/^# \{0,1\}//'; }
die_usage() { echo "capture_to_scene.sh: $1 (see --help)" >&2; exit 2; }
die() { echo "capture_to_scene.sh: $1" >&2; exit 1; }

root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
bin="$root/build/bin"
every="" max_size=1600 max_frames=150 blur_ratio=0.4 camera_model=SIMPLE_RADIAL matcher=auto max_features=4096
threads="$(nproc)" work="" use_vlm=0
scene_args=()
positionals=()
while [ $# -gt 0 ]; do
  case "$1" in
    -h|--help) usage; exit 0 ;;
    --marker-length|--marker-dict|--marker-id|--object-height|--scale-from-answer)
      [ $# -ge 2 ] || die_usage "$1 needs a value"
      scene_args+=("$1" "$2"); shift ;;
    --vlm) use_vlm=1 ;;
    --every) every="${2:?}"; shift ;;
    --max-size) max_size="${2:?}"; shift ;;
    --max-frames) max_frames="${2:?}"; shift ;;
    --blur-ratio) blur_ratio="${2:?}"; shift ;;
    --camera-model) camera_model="${2:?}"; shift ;;
    --matcher) matcher="${2:?}"; shift ;;
    --max-features) max_features="${2:?}"; shift ;;
    --threads) threads="${2:?}"; shift ;;
    --work) work="${2:?}"; shift ;;
    --bin) bin="${2:?}"; shift ;;
    --*) die_usage "unknown option '$1'" ;;
    *) positionals+=("$1") ;;
  esac
  shift
done
[ ${#positionals[@]} -eq 2 ] || die_usage "needs VIDEO_OR_FOLDER and OUT"
input="${positionals[0]}"
out="${positionals[1]%/}"
work="${work:-$out.work}"
case "$matcher" in auto|exhaustive|sequential) ;; *) die_usage "--matcher must be auto, exhaustive or sequential" ;; esac
[[ "$threads" =~ ^[0-9]+$ ]] && [ "$threads" -ge 1 ] || die_usage "--threads must be a positive integer"
[ -e "$input" ] || die "$input: no such video file or image folder"
[ -x "$bin/pugs_capture" ] || die "$bin/pugs_capture not found (build it, or give --bin)"
[ $use_vlm = 0 ] || [ -x "$bin/pugs_vlm" ] || die "$bin/pugs_vlm not found (build it, or give --bin)"
for ((i = 0; i < ${#scene_args[@]}; i += 2)); do
  if [ "${scene_args[i]}" = --scale-from-answer ]; then
    [ $use_vlm = 0 ] || die_usage "give --scale-from-answer or --vlm, not both"
    [ -f "${scene_args[i + 1]}" ] || die "${scene_args[i + 1]}: no such answer file"
  fi
done
command -v colmap > /dev/null || die "colmap is not installed (scripts/setup.sh installs it)"
if [ -z "$every" ]; then
  if [ -d "$input" ]; then every=1; else every=5; fi
fi

rm -rf "$work"
mkdir -p "$work/logs"
# run STEP CMD...: runs a COLMAP step niced, its output in logs/STEP.log.
run() {
  local step="$1"; shift
  echo "== $step" >&2
  if ! nice "$@" > "$work/logs/$step.log" 2>&1; then
    return 1
  fi
}

"$bin/pugs_capture" frames "$input" "$work/frames" --every "$every" --max-size "$max_size" \
  --max-frames "$max_frames" --blur-ratio "$blur_ratio" || exit 1
frames=$(find "$work/frames" -maxdepth 1 -name '*.png' | wc -l)

run features colmap feature_extractor --database_path "$work/database.db" --image_path "$work/frames" \
  --ImageReader.camera_model "$camera_model" --ImageReader.single_camera 1 \
  --SiftExtraction.use_gpu 0 --SiftExtraction.num_threads "$threads" \
  --SiftExtraction.max_num_features "$max_features" ||
  die "colmap feature_extractor failed (see $work/logs/features.log)"
if [ "$matcher" = auto ]; then
  if [ "$frames" -le 150 ]; then matcher=exhaustive; else matcher=sequential; fi
fi
if [ "$matcher" = exhaustive ]; then
  run matching colmap exhaustive_matcher --database_path "$work/database.db" \
    --SiftMatching.use_gpu 0 --SiftMatching.num_threads "$threads" ||
    die "colmap exhaustive_matcher failed (see $work/logs/matching.log)"
else
  run matching colmap sequential_matcher --database_path "$work/database.db" \
    --SiftMatching.use_gpu 0 --SiftMatching.num_threads "$threads" \
    --SequentialMatching.overlap 15 --SequentialMatching.quadratic_overlap 1 ||
    die "colmap sequential_matcher failed (see $work/logs/matching.log)"
fi
mkdir -p "$work/sparse"
# The mapper fails outright when no initial pair is found; that is a registration failure too.
run mapping colmap mapper --database_path "$work/database.db" --image_path "$work/frames" \
  --output_path "$work/sparse" --Mapper.num_threads "$threads" || true

# The model with the most registered images.
best="" best_count=0
for model in "$work"/sparse/*/; do
  [ -f "$model/images.bin" ] || continue
  count=$(colmap model_analyzer --path "$model" 2>&1 | sed -n 's/.*Images: *\([0-9]*\).*/\1/p' | head -1)
  if [ "${count:-0}" -gt "$best_count" ]; then best="$model" best_count="$count"; fi
done
hint="film more slowly with more overlap (at most ~10 degrees between kept frames), keep the object in the middle, \
add texture around it (a newspaper under it), avoid reflections, or try --matcher exhaustive and a smaller --every"
[ -n "$best" ] || die "COLMAP registered 0 of $frames frames (see $work/logs/mapping.log); try: $hint"
echo "== registered $best_count of $frames frames ($best)" >&2

run undistortion colmap image_undistorter --image_path "$work/frames" --input_path "$best" \
  --output_path "$work/undistorted" --output_type COLMAP ||
  die "colmap image_undistorter failed (see $work/logs/undistortion.log)"

if [ $use_vlm = 1 ]; then
  # The language model sees one frame from the middle of the capture (the object is in every
  # frame); its object_size_m is the scale's last fallback.
  middle=$(find "$work/frames" -maxdepth 1 -name '*.png' | sort | sed -n "$(((frames + 1) / 2))p")
  mkdir -p "$work/vlm"
  echo "== language model ($middle)" >&2
  "$bin/pugs_vlm" "$middle" "$work/vlm/materials.json" --prompt materials_full_v2 > "$work/logs/vlm.log" 2>&1 ||
    die "pugs_vlm failed on $middle (see $work/logs/vlm.log)"
  scene_args+=(--scale-from-answer "$work/vlm/materials.json")
fi

"$bin/pugs_capture" scene "$work/undistorted" "$out" --frames "$work/frames" "${scene_args[@]}" || exit 1
echo "capture_to_scene.sh: scene in $out (capture.json says how it was made); next: scripts/pugs_run.sh $out OUT" >&2
