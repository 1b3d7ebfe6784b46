#!/usr/bin/env bash
# Builds and runs the rasterizer benchmarks (and, with --masks, the mask-set I/O ones; with
# --onnx-model, an ONNX image encoder's forward), writing Google Benchmark JSON.
#
#   scripts/bench.sh [--data DIR] [--out FILE.json] [--threads N] [--masks] [--onnx-model M.onnx
#                    [--onnx-input-size S] [--onnx-batches 1,16] [--onnx-isa opencv,auto]
#                    [--onnx-precision fp32,bf16]]
#                    [-- extra benchmark flags]
#
# --data DIR: a NeRF-synthetic scene (transforms_train.json + train/*.png), e.g.
#   ../shared/data/nerf_synthetic_lego; adds BM_TrainStep/200 and /400 (one full training step:
#   forward, L1 + 0.2 SSIM, backward, Adam, 100k random Gaussians), forward-only and
#   backward-only benchmarks and the 800x800 peak-memory run (in its own process, so that its
#   peak RSS is not inflated by the other runs). Without --data those are skipped.
# --masks: also the mask-set reading and writing benchmarks (bench_masks: BM_ReadMaskSets and
#   BM_WriteMaskSets at 256 and 800 px, on sets the benchmark writes to a temporary folder), in
#   the same JSON.
# --onnx-model M.onnx: also bench_onnx, one forward of that image encoder ([N,3,224,224]) at
#   batch 1 and 16 through OpenCV DNN as pugs_clip runs it (items = patches). A ViT-B-shaped
#   model with random weights: python3 modules/io/bench/make_vit_onnx.py M.onnx --patch 16.
#   --onnx-input-size S and --onnx-batches LIST change the input side and the batches (a SAM
#   image encoder: --onnx-input-size 1024 --onnx-batches 1). --onnx-isa LIST runs it once per
#   instruction set of pugs' layers named (auto, avx512, avx2, opencv: pugs/io/onnx_model.h),
#   as BM_OnnxForward_<isa>, to compare them with OpenCV's own layers. --onnx-precision LIST
#   runs each of those once per precision of the products by constant weights (fp32, bf16:
#   pugs/io/onnx_model.h), as BM_OnnxForward[_<isa>]_<precision>.
# The build goes to build-bench/ (Release, only the core, io, raster and masks modules).
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
data=""
out="${root}/build-bench/bench_raster.json"
threads=""
masks=0
onnx_model=""
onnx_size=224
onnx_batches="1,16"
onnx_isa=()
onnx_precision=()
extra=()
while [[ $# -gt 0 ]]; do
  case "$1" in
    --data) data="$2"; shift 2 ;;
    --out) out="$2"; shift 2 ;;
    --threads) threads="$2"; shift 2 ;;
    --masks) masks=1; shift ;;
    --onnx-model) onnx_model="$2"; shift 2 ;;
    --onnx-input-size) onnx_size="$2"; shift 2 ;;
    --onnx-batches) onnx_batches="$2"; shift 2 ;;
    --onnx-isa) onnx_isa=(--isa "$2"); shift 2 ;;
    --onnx-precision) onnx_precision=(--precision "$2"); shift 2 ;;
    --) shift; extra=("$@"); break ;;
    -h|--help) sed -n '2,27p' "$0"; exit 0 ;;
    *) echo "bench.sh: unknown argument $1" >&2; exit 2 ;;
  esac
done

if [[ -n "${onnx_model}" && ! -f "${onnx_model}" ]]; then
  echo "bench.sh: ${onnx_model}: no such ONNX model" >&2; exit 2
fi
build="${root}/build-bench"
mkdir -p "${build}"
cmake -S "${root}" -B "${build}" -G Ninja -DCMAKE_BUILD_TYPE=Release \
  -DPUGS_MODULES='core;io;raster;masks' -DPUGS_BUILD_APPS=OFF -DPUGS_BUILD_TESTS=OFF \
  -DPUGS_BUILD_BENCHMARKS=ON > "${build}/configure.log" 2>&1 || {
  cat "${build}/configure.log" >&2; exit 1; }
targets=(bench_raster)
[[ "${masks}" == 1 ]] && targets+=(bench_masks)
[[ -n "${onnx_model}" ]] && targets+=(bench_onnx)
cmake --build "${build}" --target "${targets[@]}" -j"$(nproc)"
bench="${build}/bench/bench_raster"

[[ -n "${threads}" ]] && export PUGS_BENCH_THREADS="${threads}"
mkdir -p "$(dirname "${out}")"
tmp="$(mktemp -d)"
trap 'rm -rf "${tmp}"' EXIT
data_args=()
if [[ -n "${data}" ]]; then
  if [[ ! -f "${data}/transforms_train.json" ]]; then
    echo "bench.sh: ${data}/transforms_train.json not found" >&2; exit 2
  fi
  data_args=(--data "${data}")
  # Memory first, alone in its process (a --benchmark_filter among the extra flags applies to
  # the main run only).
  memory_extra=()
  for a in "${extra[@]}"; do [[ "${a}" == --benchmark_filter=* ]] || memory_extra+=("${a}"); done
  "${bench}" "${data_args[@]}" --benchmark_filter='BM_TrainStepMemory' \
    --benchmark_out="${tmp}/memory.json" --benchmark_out_format=json "${memory_extra[@]}"
fi
"${bench}" "${data_args[@]}" --benchmark_filter='-BM_TrainStepMemory' \
  --benchmark_out="${tmp}/main.json" --benchmark_out_format=json "${extra[@]}"

if [[ "${masks}" == 1 ]]; then
  "${build}/bench/bench_masks" --benchmark_out="${tmp}/masks.json" --benchmark_out_format=json "${extra[@]}"
fi
if [[ -n "${onnx_model}" ]]; then
  "${build}/bench/bench_onnx" --model "${onnx_model}" --input-size "${onnx_size}" --batches "${onnx_batches}" \
    "${onnx_isa[@]}" "${onnx_precision[@]}" \
    --benchmark_out="${tmp}/onnx.json" \
    --benchmark_out_format=json "${extra[@]}"
fi
# One JSON: the main run's context, every run's benchmarks.
python3 - "${out}" "${tmp}/main.json" "${tmp}/memory.json" "${tmp}/masks.json" "${tmp}/onnx.json" <<'PY'
import json, os, sys
main = json.load(open(sys.argv[2]))
for extra in sys.argv[3:]:
    if os.path.exists(extra):
        main["benchmarks"].extend(json.load(open(extra))["benchmarks"])
json.dump(main, open(sys.argv[1], "w"), indent=2)
PY
echo "bench.sh: results in ${out}"
