// Mask-set reading (masks::ReadMaskSets), the first minute and a half of pugs_region_features
// on an 800x800 scene: every mask is a full-image PNG (docs/formats.md), so reading decodes and
// checks W x H pixels per mask.
//
//   BM_ReadMaskSets/<side>: 2 images x 100 masks of side x side pixels, each a filled ellipse
//   covering about 1 % of the image (the classic provider's typical mask on the lego). Items =
//   masks read; real time is the target (the reader may run on several threads).
//   BM_ReadMaskSets8Bit/<side>: the same masks as 8-bit PNGs (pugs before 2026-12-25, SAM
//   scripts' cv2.imwrite) instead of the 1-bit ones WriteMaskSets writes.
//   BM_WriteMaskSets/<side>: the same sets written by masks::WriteMaskSets (PNG encoding).
// PUGS_BENCH_THREADS=n limits the threads (default: all cores).
#include <benchmark/benchmark.h>

#include <cstdlib>
#include <filesystem>
#include <map>
#include <memory>
#include <random>

#include <unistd.h>

#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "pugs/core/parallel.h"
#include "pugs/masks/mask_set.h"

namespace {

namespace fs = std::filesystem;

// One folder per side, written once per process and removed at exit.
struct MaskFolder {
  fs::path dir;
  ~MaskFolder() {
    std::error_code ec;
    fs::remove_all(dir, ec);
  }
};

const fs::path& MaskSetsOfSide(int side, bool eight_bit = false) {
  static std::map<std::pair<int, bool>, std::unique_ptr<MaskFolder>> folders;
  auto& folder = folders[{side, eight_bit}];
  if (!folder) {
    folder = std::make_unique<MaskFolder>();
    folder->dir = fs::temp_directory_path() / ("pugs_bench_masks_" + std::to_string(side) +
                                               (eight_bit ? "_8bit_" : "_") + std::to_string(::getpid()));
    std::mt19937 rng(7);
    std::uniform_real_distribution<double> where(0.1, 0.9);
    std::vector<pugs::masks::MaskSet> sets(2);
    for (std::size_t s = 0; s < sets.size(); ++s) {
      sets[s].image = "view_" + std::to_string(s) + ".png";
      sets[s].width = sets[s].height = side;
      for (int m = 0; m < 100; ++m) {
        cv::Mat1b pixels(side, side, uchar(0));
        const int r = std::max(1, side / 18);  // pi r^2 / side^2 ~ 1 %
        cv::ellipse(pixels, cv::Point(int(where(rng) * side), int(where(rng) * side)), cv::Size(r, r), 0, 0, 360,
                    cv::Scalar(255), cv::FILLED);
        sets[s].masks.push_back(pugs::masks::MakeMask(pixels));
      }
    }
    pugs::masks::WriteMaskSets(folder->dir, sets, {{"provider", "bench"}, {"options", nlohmann::json::object()}});
    if (eight_bit)
      for (const auto& entry : fs::recursive_directory_iterator(folder->dir))
        if (entry.path().extension() == ".png")
          cv::imwrite(entry.path().string(), cv::imread(entry.path().string(), cv::IMREAD_UNCHANGED));
  }
  return folder->dir;
}

// Times `once()` (which returns the masks it handled) in the benchmark's thread arena.
template <typename F>
void TimeMasks(benchmark::State& state, const F& once) {
  int threads = 0;
  if (const char* t = std::getenv("PUGS_BENCH_THREADS")) threads = std::atoi(t);
  pugs::ParallelArena arena(threads);
  std::size_t masks = 0;
  for (auto _ : state) masks += arena.Execute(once);
  state.SetItemsProcessed(int64_t(masks));
}

// Reads every set of `dir` (one at a time, as the region stage does); returns the masks read.
std::size_t ReadAll(const fs::path& dir) {
  std::size_t masks = 0;
  pugs::masks::ReadMaskSets(dir, [&](pugs::masks::MaskSet&& set) { masks += set.masks.size(); });
  return masks;
}

void BM_ReadMaskSets(benchmark::State& state) {
  const fs::path& dir = MaskSetsOfSide(int(state.range(0)));
  TimeMasks(state, [&] { return ReadAll(dir); });
}
BENCHMARK(BM_ReadMaskSets)->Arg(256)->Arg(800)->Unit(benchmark::kMillisecond)->UseRealTime();

void BM_ReadMaskSets8Bit(benchmark::State& state) {
  const fs::path& dir = MaskSetsOfSide(int(state.range(0)), true);
  TimeMasks(state, [&] { return ReadAll(dir); });
}
BENCHMARK(BM_ReadMaskSets8Bit)->Arg(256)->Arg(800)->Unit(benchmark::kMillisecond)->UseRealTime();

// The same sets written (WriteMaskSets: PNG encoding into a staging folder, then the swap).
void BM_WriteMaskSets(benchmark::State& state) {
  const fs::path& dir = MaskSetsOfSide(int(state.range(0)));
  std::vector<pugs::masks::MaskSet> sets = pugs::masks::ReadMaskSets(dir);
  const fs::path out = dir.string() + "_written";
  TimeMasks(state, [&] {
    pugs::masks::WriteMaskSets(out, sets, {{"provider", "bench"}, {"options", nlohmann::json::object()}});
    return sets[0].masks.size() + sets[1].masks.size();
  });
  std::error_code ec;
  fs::remove_all(out, ec);
}
BENCHMARK(BM_WriteMaskSets)->Arg(256)->Arg(800)->Unit(benchmark::kMillisecond)->UseRealTime();

}  // namespace

BENCHMARK_MAIN();
