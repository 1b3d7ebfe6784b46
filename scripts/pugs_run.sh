#!/usr/bin/env bash
# Runs every pugs stage on one object, in order, and prints its mass.
#
#   scripts/pugs_run.sh SCENE OUT [options]
#
# SCENE is a scene folder (transforms.json or a COLMAP model, images with alpha masks).
# OUT receives one folder per stage (reconstruct/ masks/ features/ vlm/ sources/ clip/ propagate/
# volume/) and logs/<stage>.log. A stage is skipped when its output is newer than its inputs
# (previous outputs, the scene, the stage's program) and its command line is unchanged, so a
# killed or edited run is resumed by running the same command again.
#
# Options:
#   --bin DIR              pugs programs (default: build/bin beside this script)
#   --answer FILE          language-model answer to use instead of asking a model
#                          (default: SCENE/reference_answer.json when no model is configured)
#   --vlm                  ask the configured model (PUGS_VLM_URL / PUGS_VLM_MODEL / key; docs/vlm.md)
#   --prompt P             pugs_vlm's prompt (default: pugs_vlm's); materials_full_v2 also asks
#                          for Young's modulus and friction (the report's grasp section) and size
#   --gripper-width M      the report's grasp section: parallel gripper's stroke, metres (0.085)
#   --gripper-max-force N  ... and its maximum force per jaw (100 N)
#   --clip-image-encoder F --clip-text-encoder F --clip-vocab F --clip-token-embedding F
#   --clip-text-features F
#                          CLIP model files (docs/clip.md); without them pugs_clip falls back to
#                          uniform probabilities over the candidates and says so
#   --clip-max-views N     pugs_clip --max-views-per-point: at most N views per source point
#                          (default all; a ViT-B/16 costs about 0.7 s per view on 2 cores)
#   --part-labels          evaluation only: ground-truth part labels instead of CLIP (samples)
#   --method M             propagation: softmax (reference code, default), argmax (paper), knn, local (softmax over the nearest sources)
#   --no-region-features   skip masks and region features; propagate by nearest source (knn)
#   --iterations N         reconstruction iterations (default: pugs_reconstruct's)
#   --downscale N          train the reconstruction on images downscaled N times (default 1);
#                          the later stages use the images as they are (docs/reconstruct.md);
#                          pugs_reconstruct raises it until no side exceeds 1600 pixels
#   --alpha-loss-form F    reconstruction's 0/1 loss: image (reference code, default) or opacity
#                          (the paper's per-Gaussian form; docs/reconstruct.md measures both)
#   --geometry-from N      reconstruction's depth-normal loss after iteration N (default:
#                          pugs_reconstruct's; 1500 = after densification, docs/reconstruct.md)
#   --cap-up AXIS          up axis for capping open vessels in the enclosed volume: +z (default,
#                          the samples and ABO-500), -y, ... or none
#   --support-plane SIDE   the object stands on a plane through the origin, on this side of it
#                          (+z, ...; none): the enclosed volume closes the bottom no camera
#                          sees. Default auto: +z for a capture whose capture.json puts the
#                          table at z = 0 (scripts/capture_to_scene.sh), else none
#   --metric M             is the scene in metres (pugs_volume --metric): auto (default: a
#                          transforms.json scene yes, a COLMAP model no), yes or no (e.g. the
#                          NeRF-synthetic scenes); the geometric and thickness estimates need it
#   --threads N            worker threads per stage (default: all cores)
#   --force                rerun every stage
#   -h, --help             this text
# Exit status: 0 done, 1 a stage failed (its log is named), 2 bad options.
set -euo pipefail

usage() { sed -n '2,/^# Exit status/p' "$0" | sed 's/^# \{0,1\}//'; }
die_usage() { echo "pugs_run.sh: $1 (see --help)" >&2; exit 2; }

root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
bin="$root/build/bin"
answer="" use_vlm=0 part_labels=0 method=softmax region=1 iterations="" downscale="" alpha_form="" geometry_from="" threads="" force=0 cap_up="+z" support=auto metric=auto
clip_args=() clip_max_views=""
prompt_args=() grasp_args=()
positionals=()
while [ $# -gt 0 ]; do
  case "$1" in
    -h|--help) usage; exit 0 ;;
    --bin) bin="${2:?}"; shift ;;
    --answer) answer="${2:?}"; shift ;;
    --vlm) use_vlm=1 ;;
    --prompt) prompt_args+=(--prompt "${2:?}"); shift ;;
    --gripper-width|--gripper-max-force) grasp_args+=("$1" "${2:?}"); shift ;;
    --clip-image-encoder) clip_args+=(--image-encoder "${2:?}"); shift ;;
    --clip-text-encoder) clip_args+=(--text-encoder "${2:?}"); shift ;;
    --clip-vocab) clip_args+=(--vocab "${2:?}"); shift ;;
    --clip-token-embedding) clip_args+=(--token-embedding "${2:?}"); shift ;;
    --clip-text-features) clip_args+=(--text-features "${2:?}"); shift ;;
    --clip-max-views) clip_max_views="${2:?}"; shift ;;
    --part-labels) part_labels=1 ;;
    --method) method="${2:?}"; shift ;;
    --no-region-features) region=0 ;;
    --iterations) iterations="${2:?}"; shift ;;
    --downscale) downscale="${2:?}"; shift ;;
    --alpha-loss-form) alpha_form="${2:?}"; shift ;;
    --geometry-from) geometry_from="${2:?}"; shift ;;
    --cap-up) cap_up="${2:?}"; shift ;;
    --support-plane) support="${2:?}"; shift ;;
    --metric) metric="${2:?}"; shift ;;
    --threads) threads="${2:?}"; shift ;;
    --force) force=1 ;;
    --*) die_usage "unknown option '$1'" ;;
    *) positionals+=("$1") ;;
  esac
  shift
done
[ ${#positionals[@]} -eq 2 ] || die_usage "needs SCENE and OUT"
scene="${positionals[0]%/}"
out="${positionals[1]%/}"
case "$method" in softmax|argmax|knn|local) ;; *) die_usage "--method must be softmax, argmax, knn or local" ;; esac
[ $region = 1 ] || method=knn
[ -z "$iterations" ] || [[ "$iterations" =~ ^[0-9]+$ ]] || die_usage "--iterations must be a number"
[ -z "$downscale" ] || [[ "$downscale" =~ ^[1-9][0-9]*$ ]] || die_usage "--downscale must be a whole number >= 1"
[ -z "$geometry_from" ] || [[ "$geometry_from" =~ ^[0-9]+$ ]] || die_usage "--geometry-from must be a number"
case "$alpha_form" in ""|image|opacity) ;; *) die_usage "--alpha-loss-form must be image or opacity" ;; esac
case "$metric" in auto|yes|no) ;; *) die_usage "--metric must be auto, yes or no" ;; esac
case "$support" in auto|none|[+-][xyz]|[xyz]) ;; *) die_usage "--support-plane must be auto, none or an axis such as +z" ;; esac
[ -z "$threads" ] || [[ "$threads" =~ ^[0-9]+$ ]] || die_usage "--threads must be a number"
[ -z "$clip_max_views" ] || [[ "$clip_max_views" =~ ^[0-9]+$ ]] || die_usage "--clip-max-views must be a number"
[ -d "$scene" ] || { echo "pugs_run.sh: $scene: no such scene folder" >&2; exit 1; }
if [ $use_vlm = 0 ] && [ -z "$answer" ]; then
  if [ -f "$scene/reference_answer.json" ]; then
    answer="$scene/reference_answer.json"
  else
    die_usage "$scene has no reference_answer.json: give --answer FILE or --vlm"
  fi
fi
[ -z "$answer" ] || [ -f "$answer" ] || { echo "pugs_run.sh: $answer: no such answer file" >&2; exit 1; }
for app in pugs_reconstruct pugs_masks pugs_region_features pugs_vlm pugs_sources pugs_clip pugs_propagate pugs_volume; do
  [ -x "$bin/$app" ] || { echo "pugs_run.sh: $bin/$app not found: build first (scripts/build.sh)" >&2; exit 1; }
done

mkdir -p "$out/logs"
common=()
[ -z "$threads" ] || common+=(--threads "$threads")
stage_count=$((region ? 8 : 6))
stage_index=0

# run_stage NAME OUTPUT INPUTS... -- COMMAND...
# Skips the stage when OUTPUT is newer than every input and the command is unchanged.
run_stage() {
  local name="$1" output="$2"
  shift 2
  local inputs=()
  while [ "$1" != "--" ]; do inputs+=("$1"); shift; done
  shift
  stage_index=$((stage_index + 1))
  local log="$out/logs/$name.log" cmdfile="$out/logs/$name.cmd"
  local command_text
  command_text="$(printf '%q ' "$@")"
  if [ $force = 0 ] && [ -e "$output" ] && [ -f "$cmdfile" ] && [ "$(cat "$cmdfile")" = "$command_text" ]; then
    local stale=""
    for input in "${inputs[@]}"; do
      if [ -n "$(find "$input" -newer "$output" -print -quit 2> /dev/null)" ]; then stale="$input"; break; fi
    done
    if [ -z "$stale" ]; then
      echo "[$stage_index/$stage_count] $name: up to date ($output)"
      return 0
    fi
  fi
  echo "[$stage_index/$stage_count] $name: $command_text"
  rm -f "$cmdfile"
  local start=$SECONDS
  if ! "$@" > "$log" 2>&1; then
    tail -n 15 "$log" >&2
    echo "pugs_run.sh: stage '$name' failed; full log: $log" >&2
    exit 1
  fi
  printf '%s' "$command_text" > "$cmdfile"
  echo "[$stage_index/$stage_count] $name: done in $((SECONDS - start)) s"
  # The stage's warnings matter (e.g. no CLIP model): repeat them here, not only in the log.
  grep '^warning: ' "$log" | sed "s/^/  [$name] /" || true
}

recon_args=()
[ -z "$iterations" ] || recon_args+=(--iterations "$iterations")
[ -z "$downscale" ] || recon_args+=(--downscale "$downscale")
[ -z "$geometry_from" ] || recon_args+=(--geometry-from "$geometry_from")
[ -z "$alpha_form" ] || recon_args+=(--alpha-loss-form "$alpha_form")
run_stage reconstruct "$out/reconstruct/gaussians.pcd" "$scene" "$bin/pugs_reconstruct" -- \
  "$bin/pugs_reconstruct" "$scene" "$out/reconstruct" "${recon_args[@]}" "${common[@]}"
gaussians="$out/reconstruct/gaussians.pcd"

if [ $region = 1 ]; then
  run_stage masks "$out/masks/masks.json" "$scene" "$bin/pugs_masks" -- \
    "$bin/pugs_masks" "$scene" "$out/masks" "${common[@]}"
  run_stage features "$out/features/gaussians.pcd" "$gaussians" "$out/masks/masks.json" "$bin/pugs_region_features" -- \
    "$bin/pugs_region_features" "$gaussians" "$scene" "$out/masks" "$out/features" "${common[@]}"
  gaussians="$out/features/gaussians.pcd"
fi

vlm_args=()
if [ -n "$answer" ]; then vlm_args+=(--response "$answer"); fi
mkdir -p "$out/vlm"
run_stage vlm "$out/vlm/materials.json" "$scene" ${answer:+"$answer"} "$bin/pugs_vlm" -- \
  "$bin/pugs_vlm" "$scene" "$out/vlm/materials.json" "${vlm_args[@]}" "${prompt_args[@]}"
materials="$out/vlm/materials.json"

run_stage sources "$out/sources/sources.pcd" "$gaussians" "$bin/pugs_sources" -- \
  "$bin/pugs_sources" "$gaussians" "$scene" "$out/sources" "${common[@]}"

[ $part_labels = 0 ] || clip_args+=(--part-labels)
[ -z "$clip_max_views" ] || clip_args+=(--max-views-per-point "$clip_max_views")
run_stage clip "$out/clip/sources.pcd" "$out/sources/sources.pcd" "$materials" "$bin/pugs_clip" -- \
  "$bin/pugs_clip" "$out/sources/sources.pcd" "$scene" "$materials" "$out/clip" "${clip_args[@]}" "${common[@]}"

run_stage propagate "$out/propagate/gaussians.pcd" "$gaussians" "$out/clip/sources.pcd" "$materials" "$bin/pugs_propagate" -- \
  "$bin/pugs_propagate" "$gaussians" "$out/clip/sources.pcd" "$materials" "$out/propagate" --method "$method" --scene "$scene" "${common[@]}"

volume_args=()
[ "$cap_up" = none ] || volume_args+=(--cap-up "$cap_up")
if [ "$support" = auto ]; then
  # scripts/capture_to_scene.sh writes the table plane it fitted (the output frame's z = 0).
  support=none
  if [ -f "$scene/capture.json" ] && python3 -c 'import json, sys
plane = json.load(open(sys.argv[1])).get("table", {}).get("plane_out", "")
sys.exit(0 if plane == "z = 0, normal +z" else 1)' "$scene/capture.json" 2>/dev/null; then
    support=+z
  fi
fi
[ "$support" = none ] || volume_args+=(--support-plane "$support")
[ "$metric" = auto ] || volume_args+=(--metric "$metric")
run_stage volume "$out/volume/report.json" "$out/propagate/gaussians.pcd" "$materials" "$bin/pugs_volume" -- \
  "$bin/pugs_volume" "$out/propagate/gaussians.pcd" "$out/volume" --materials "$materials" --scene "$scene" \
  --material-maps "$out/propagate" "${volume_args[@]}" "${grasp_args[@]}" "${common[@]}"

python3 - "$out/volume/report.json" <<'PY'
import json, sys
path = sys.argv[1]
report = json.load(open(path))
page = path[:-len('report.json')] + "report.html"
if report.get("mass_kg") is None:  # no densities, or no pure volume and no metric scale
    print(f"pugs_run.sh: {report.get('id', '?')}: no mass in kg (the volume stage's warnings above say why); "
          f"report: {page}")
else:
    low, high = report["mass_kg"]
    print(f"pugs_run.sh: {report.get('id', '?')}: mass {low:.3f} - {high:.3f} kg "
          f"(midpoint {0.5 * (low + high):.3f} kg); report: {page}")
scale = report.get("scale", {})
if scale.get("source") in ("aruco", "known_dimension", "language_model"):
    print(f"pugs_run.sh: metric scale from {scale['source']}")
grasp = report.get("grasp")
if grasp and grasp.get("available"):
    print(f"pugs_run.sh: grasp: {grasp['stiffness_class']}, opening {1000 * grasp['opening_m']:.0f} mm, "
          f"{grasp['force_min_n']:.1f}-{grasp['force_max_n']:.0f} N per jaw" + ("" if grasp["safe"] else f" (unsafe: {grasp['note']})"))
PY
