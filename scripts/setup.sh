#!/usr/bin/env bash
# Installs every Debian 12 package pugs needs to build, test and run.
# Idempotent: packages already present are skipped; `apt-get update` runs at most once.
#   scripts/setup.sh            build + test dependencies
#   scripts/setup.sh --batch    also Snakemake (batch workflow, large: ~700 MB)
#   scripts/setup.sh --blender  also Blender + Xvfb (only to regenerate sample data)
#   scripts/setup.sh --models   also python3-onnx (scripts/prepare_onnx_model.py, its test, and
#                               regenerating the tiny test ONNX models)
#   scripts/setup.sh --torch    also python3-torch (only to regenerate the torch.onnx test
#                               exports: modules/clip/tests/data/make_torch_exports.py,
#                               modules/masks/tests/tools/make_torch_sam.py)
set -euo pipefail

packages=(
  build-essential cmake ninja-build pkg-config git ca-certificates
  libpcl-dev libflann-dev libeigen3-dev
  libopencv-dev libopencv-contrib-dev
  colmap
  libcgal-dev libopenvdb-dev libtbb-dev
  nlohmann-json3-dev libcli11-dev libcurl4-openssl-dev
  libgtest-dev libgmock-dev libbenchmark-dev
  python3 chromium
  clang libclang-rt-14-dev libomp-dev  # clang: fuzzers and the ASan+UBSan build (libomp: its OpenMP)
)
for arg in "$@"; do
  case "$arg" in
    --batch) packages+=(snakemake) ;;
    --blender) packages+=(blender xvfb python3-numpy) ;;
    --models) packages+=(python3-onnx python3-numpy) ;;
    --torch) packages+=(python3-torch python3-onnx python3-numpy) ;;
    -h|--help) sed -n '2,11p' "$0"; exit 0 ;;
    *) echo "setup.sh: unknown option '$arg'" >&2; exit 2 ;;
  esac
done

missing=()
for p in "${packages[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done
if [ ${#missing[@]} -eq 0 ]; then
  echo "setup.sh: all ${#packages[@]} packages already installed"
  exit 0
fi

SUDO=""
if [ "$(id -u)" -ne 0 ]; then SUDO="sudo"; fi
echo "setup.sh: installing ${#missing[@]} packages: ${missing[*]}"
export DEBIAN_FRONTEND=noninteractive
$SUDO apt-get update -q
$SUDO apt-get install -y -q --no-install-recommends "${missing[@]}"
echo "setup.sh: done"
