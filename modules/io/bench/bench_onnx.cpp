// One forward of the user's ONNX image encoder through OpenCV DNN (io::ReadOnnxModel, the
// importer pugs_clip uses): the cost of pugs_clip is one such forward per (point, view) pair.
//
//   bench_onnx --model M.onnx [--input-size 224] [--batches 1,16] [--isa opencv,avx512]
//              [--precision fp32,bf16] [benchmark flags]
//   BM_OnnxForward/<batch>: a [batch, 3, S, S] input of fixed pseudo-random values; items =
//   patches, so items_per_second is patches per second. Batches 1 and 16 (pugs_clip's default)
//   unless --batches says otherwise (a SAM encoder: --input-size 1024 --batches 1). With
//   --isa, BM_OnnxForward_<isa>/<batch> for each instruction set of pugs' layers named
//   (io::SetOnnxKernelIsa: auto, avx512, avx2, opencv); without it, the default one. With
//   --precision, each of those once per precision of the products by constant weights
//   (io::SetOnnxMatmulPrecision: fp32, bf16), named BM_OnnxForward[_<isa>]_<precision>.
// A ViT-B-shaped model with random weights comes from modules/io/bench/make_vit_onnx.py.
// Threads: OpenCV's (cv::setNumThreads; PUGS_BENCH_THREADS=n sets them, default all cores).
#include <benchmark/benchmark.h>

#include <opencv2/core.hpp>

#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <map>
#include <stdexcept>
#include <string>
#include <vector>

#include "pugs/io/onnx_model.h"

namespace {

std::string g_model;
int g_input_size = 224;

// One variant of pugs' layers: an instruction set and a precision ("": the default).
struct Variant {
  std::string kernel, precision;
};

void BM_OnnxForward(benchmark::State& state, const Variant& variant) {
  static std::map<std::string, cv::dnn::Net> nets;  // one per variant, imported with it
  const std::string key = variant.kernel + "/" + variant.precision;
  if (!nets.count(key)) {
    if (!variant.kernel.empty()) pugs::io::SetOnnxKernelIsa(variant.kernel);
    if (!variant.precision.empty()) pugs::io::SetOnnxMatmulPrecision(variant.precision);
    nets[key] = pugs::io::ReadOnnxModel(g_model, "benchmark");
  }
  cv::dnn::Net& net = nets[key];
  const int batch = static_cast<int>(state.range(0));
  const int shape[] = {batch, 3, g_input_size, g_input_size};
  cv::Mat input(4, shape, CV_32F);
  cv::RNG rng(3);
  rng.fill(input, cv::RNG::UNIFORM, -1.0, 1.0);
  net.setInput(input);
  net.forward();  // the first forward allocates; not timed
  for (auto _ : state) {
    net.setInput(input);
    cv::Mat out = net.forward();
    benchmark::DoNotOptimize(out.data);
  }
  state.SetItemsProcessed(int64_t(state.iterations()) * batch);
}

}  // namespace

int main(int argc, char** argv) {
  std::vector<char*> args;
  std::vector<long> batches = {1, 16};
  std::vector<std::string> kernels, precisions;
  const auto split = [](const std::string& list, std::vector<std::string>& into) {
    for (std::size_t start = 0; start <= list.size();) {
      const std::size_t comma = std::min(list.find(',', start), list.size());
      into.push_back(list.substr(start, comma - start));
      start = comma + 1;
    }
  };
  for (int i = 0; i < argc; ++i) {
    if (std::strcmp(argv[i], "--model") == 0 && i + 1 < argc) {
      g_model = argv[++i];
    } else if (std::strcmp(argv[i], "--input-size") == 0 && i + 1 < argc) {
      g_input_size = std::atoi(argv[++i]);
    } else if (std::strcmp(argv[i], "--isa") == 0 && i + 1 < argc) {
      split(argv[++i], kernels);
    } else if (std::strcmp(argv[i], "--precision") == 0 && i + 1 < argc) {
      split(argv[++i], precisions);
    } else if (std::strcmp(argv[i], "--batches") == 0 && i + 1 < argc) {
      batches.clear();
      for (const char* p = argv[++i]; *p;) {
        char* end = nullptr;
        const long b = std::strtol(p, &end, 10);
        if (end == p || b < 1) {
          batches.assign(1, 0);  // refused below
          break;
        }
        batches.push_back(b);
        p = *end == ',' ? end + 1 : end;
      }
    } else {
      args.push_back(argv[i]);
    }
  }
  if (g_model.empty() || g_input_size < 16 || batches.empty() || batches[0] < 1) {
    std::fprintf(stderr,
                 "usage: bench_onnx --model M.onnx [--input-size 224] [--batches 1,16] [--isa opencv,avx512] "
                 "[--precision fp32,bf16] [benchmark flags]\n");
    return 2;
  }
  if (kernels.empty()) kernels.emplace_back();  // the default kernel, under the plain name
  if (precisions.empty()) precisions.emplace_back();
  std::vector<Variant> variants;
  for (const std::string& kernel : kernels)
    for (const std::string& precision : precisions) {
      try {  // checked before anything runs
        if (!kernel.empty()) pugs::io::SetOnnxKernelIsa(kernel);
        if (!precision.empty()) pugs::io::SetOnnxMatmulPrecision(precision);
        if (precision == "bf16" && pugs::io::OnnxMatmulPrecision() != "bf16")
          throw std::runtime_error("precision bf16 needs pugs' AVX-512 layers, not --isa " + kernel);
      } catch (const std::exception& e) {
        std::fprintf(stderr, "bench_onnx: %s\n", e.what());
        return 2;
      }
      variants.push_back({kernel, precision});
    }
  if (const char* t = std::getenv("PUGS_BENCH_THREADS")) cv::setNumThreads(std::atoi(t));
  int n = int(args.size());
  benchmark::Initialize(&n, args.data());
  for (const Variant& variant : variants) {
    std::string name = "BM_OnnxForward";
    for (const std::string& part : {variant.kernel, variant.precision})
      if (!part.empty()) name += "_" + part;
    auto* registered = benchmark::RegisterBenchmark(name.c_str(), BM_OnnxForward, variant);
    for (const long b : batches) registered->Arg(b);
    registered->Unit(benchmark::kMillisecond)->UseRealTime()->MinTime(5.0);
  }
  benchmark::RunSpecifiedBenchmarks();
  benchmark::Shutdown();
  return 0;
}
