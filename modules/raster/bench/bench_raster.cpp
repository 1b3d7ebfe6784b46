// Benchmarks of the CPU rasterizer. Synthetic benchmarks always run; with --data DIR pointing
// at a NeRF-synthetic scene (transforms_train.json + train/*.png) the training-step
// benchmarks BM_TrainStep/200 and /400 (forward, L1 + 0.2 SSIM, backward, Adam) and the
// forward/backward-only ones run on its views, as does the 800x800 memory measurement.
//
// Names are exactly BM_TrainStep/200 etc.; "real_time" in the JSON is the wall time per step
// (the target), "cpu_time" the main thread's. The counter process_cpu_ms is the CPU time of
// the whole process (all threads) per step, which shows the work independently of how busy
// the machine is.
//
// Views load through pugs::io, the same loader the apps use.
#include <benchmark/benchmark.h>
#include <sys/resource.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <fstream>
#include <memory>
#include <random>
#include <stdexcept>
#include <string>
#include <thread>
#include <vector>

#include "pugs/io/image.h"
#include "pugs/io/scene.h"
#include "pugs/raster/adam.h"
#include "pugs/raster/gaussian_cloud.h"
#include "pugs/raster/image_loss.h"
#include "pugs/raster/rasterizer.h"

namespace {

using namespace pugs::raster;

std::string g_data_dir;

// PUGS_BENCH_THREADS=n limits the rasterizer's arena (default: all cores); PUGS_BENCH_ISA
// (auto, avx512, avx2, scalar) picks its kernels, e.g. to time the AVX2 path on an AVX-512 CPU.
RasterizerOptions BenchRasterizerOptions() {
  RasterizerOptions o;
  if (const char* t = std::getenv("PUGS_BENCH_THREADS")) o.num_threads = std::atoi(t);
  if (const char* isa = std::getenv("PUGS_BENCH_ISA")) o.isa = isa;
  return o;
}

double PeakRssMb() {
  rusage u{};
  getrusage(RUSAGE_SELF, &u);
  return double(u.ru_maxrss) / 1024.0;  // KiB on Linux
}

struct View {
  RasterCamera camera;
  std::vector<float> rgb;  // planar, composited on white
};

// The scene through the io loader (transforms_train.json, Blender form), each view downscaled to
// resolution x resolution and composited on white.
std::vector<View> LoadViews(const std::string& dir, int resolution, int max_views) {
  const pugs::io::Scene scene = pugs::io::LoadScene(dir);
  std::vector<View> views;
  for (const pugs::io::View& view : scene.views) {
    if (int(views.size()) >= max_views) break;
    if (view.camera.width % resolution != 0) throw std::invalid_argument("resolution must divide the image size");
    pugs::io::Camera camera;
    pugs::io::Image image = pugs::io::LoadViewImage(view, view.camera.width / resolution, &camera);
    pugs::io::CompositeOnBackground(image, cv::Vec3f(1, 1, 1));
    View v;
    v.camera = pugs::raster::ToRasterCamera(camera, view.cam_from_world);
    const size_t hw = size_t(camera.width) * camera.height;
    v.rgb.resize(3 * hw);
    for (int y = 0; y < camera.height; ++y)
      for (int x = 0; x < camera.width; ++x) {
        const cv::Vec3f p = image.rgb.at<cv::Vec3f>(y, x);  // RGB
        for (int c = 0; c < 3; ++c) v.rgb[c * hw + size_t(y) * camera.width + x] = p[c];
      }
    views.push_back(std::move(v));
  }
  return views;
}

// n Gaussians uniform in [-1.3, 1.3]^3, isotropic scale from the 3 nearest neighbours (sqrt of
// the mean squared distance, as 3DGS's simple-knn), opacity 0.1, random colours, SH degree 0.
Gaussians MakeRandomGaussians(size_t n, unsigned seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<float> u(0.f, 1.f);
  Gaussians g;
  g.sh_degree = 0;
  g.positions.resize(3 * n);
  g.log_scales.resize(3 * n);
  g.rotations.resize(4 * n);
  g.opacity_logits.assign(n, std::log(0.1f / 0.9f));
  g.sh_dc.resize(3 * n);
  for (size_t i = 0; i < n; ++i) {
    for (int k = 0; k < 3; ++k) g.positions[3 * i + k] = -1.3f + 2.6f * u(rng);
    for (int k = 0; k < 3; ++k) g.sh_dc[3 * i + k] = (u(rng) - 0.5f) / 0.28209479177387814f;
    g.rotations[4 * i] = 1.f;
  }
  // 3-NN with a uniform grid of cell ~ mean spacing.
  const int cells = std::max(1, int(std::cbrt(double(n)) / 2));
  const float cell = 2.6f / cells;
  std::vector<std::vector<uint32_t>> grid(size_t(cells) * cells * cells);
  auto cell_of = [&](float v) { return std::clamp(int((v + 1.3f) / cell), 0, cells - 1); };
  for (size_t i = 0; i < n; ++i) {
    const float* p = &g.positions[3 * i];
    grid[(size_t(cell_of(p[2])) * cells + cell_of(p[1])) * cells + cell_of(p[0])].push_back(uint32_t(i));
  }
  for (size_t i = 0; i < n; ++i) {
    const float* p = &g.positions[3 * i];
    float best[3] = {1e30f, 1e30f, 1e30f};
    const int cx = cell_of(p[0]), cy = cell_of(p[1]), cz = cell_of(p[2]);
    for (int z = std::max(0, cz - 1); z <= std::min(cells - 1, cz + 1); ++z)
      for (int y = std::max(0, cy - 1); y <= std::min(cells - 1, cy + 1); ++y)
        for (int x = std::max(0, cx - 1); x <= std::min(cells - 1, cx + 1); ++x)
          for (uint32_t j : grid[(size_t(z) * cells + y) * cells + x]) {
            if (j == i) continue;
            const float* q = &g.positions[3 * size_t(j)];
            const float d =
                (p[0] - q[0]) * (p[0] - q[0]) + (p[1] - q[1]) * (p[1] - q[1]) + (p[2] - q[2]) * (p[2] - q[2]);
            if (d < best[2]) {
              best[2] = d;
              if (best[2] < best[1]) std::swap(best[1], best[2]);
              if (best[1] < best[0]) std::swap(best[0], best[1]);
            }
          }
    const float mean_sq = (best[0] + best[1] + best[2]) / 3.f;
    const float log_s = 0.5f * std::log(std::max(mean_sq, 1e-7f));
    for (int k = 0; k < 3; ++k) g.log_scales[3 * i + k] = log_s;
  }
  return g;
}

// One 3DGS training step: forward, (1 - 0.2) L1 + 0.2 (1 - SSIM), backward, Adam.
class Trainer {
 public:
  // densifying: the step also gathers the densification statistics (|dL/dmean2d| sums and
  // PGSR's observed flags), as pugs_reconstruct's steps do until densify_until. The issue's
  // step has no densification, so BM_TrainStep leaves them off.
  Trainer(Gaussians gaussians, std::vector<View> views, bool densifying = false)
      : gaussians_(std::move(gaussians)), views_(std::move(views)), raster_(BenchRasterizerOptions()) {
    options_.background[0] = options_.background[1] = options_.background[2] = 1.f;
    options_.abs_mean2d = densifying;
    options_.observed = densifying;
  }
  void Step() {
    const View& v = views_[step_ % views_.size()];
    ++step_;
    raster_.Forward(v.camera, gaussians_, options_, &images_);
    image_grads_.width = images_.width;
    image_grads_.height = images_.height;
    image_grads_.rgb.resize(images_.rgb.size());
    last_loss_ = loss_.Compute(images_.rgb.data(), v.rgb.data(), 3, v.camera.width, v.camera.height,
                               image_grads_.rgb.data());
    raster_.Backward(v.camera, gaussians_, image_grads_, &grads_);
    Update();
  }
  void ForwardOnly() {
    const View& v = views_[step_++ % views_.size()];
    raster_.Forward(v.camera, gaussians_, options_, &images_);
  }
  void PrepareBackward() {
    const View& v = views_[step_ % views_.size()];
    raster_.Forward(v.camera, gaussians_, options_, &images_);
    image_grads_.width = images_.width;
    image_grads_.height = images_.height;
    image_grads_.rgb.resize(images_.rgb.size());
    loss_.Compute(images_.rgb.data(), v.rgb.data(), 3, v.camera.width, v.camera.height,
                  image_grads_.rgb.data());
  }
  void BackwardOnly() {
    const View& v = views_[step_++ % views_.size()];
    raster_.Backward(v.camera, gaussians_, image_grads_, &grads_);
  }
  void Update() {
    // 3DGS learning rates (position lr at its start value, scene extent ~ 4).
    const AdamOptions adam;
    auto step = [&](std::vector<float>& p, const std::vector<float>& g, float lr, AdamMoments& m) {
      AdamStep(adam, lr, g.data(), p.size(), p.data(), &m);
    };
    step(gaussians_.positions, grads_.params.positions, 1.6e-4f * 4.f, m_pos_);
    step(gaussians_.log_scales, grads_.params.log_scales, 5e-3f, m_scale_);
    step(gaussians_.rotations, grads_.params.rotations, 1e-3f, m_rot_);
    step(gaussians_.opacity_logits, grads_.params.opacity_logits, 0.05f, m_op_);
    step(gaussians_.sh_dc, grads_.params.sh_dc, 2.5e-3f, m_dc_);
  }
  const Rasterizer& raster() const { return raster_; }
  float last_loss() const { return last_loss_; }

 private:
  Gaussians gaussians_;
  std::vector<View> views_;
  Rasterizer raster_;
  ImageLoss loss_;
  RenderOptions options_;
  RenderImages images_, image_grads_;
  GaussianGradients grads_;
  AdamMoments m_pos_, m_scale_, m_rot_, m_op_, m_dc_;
  size_t step_ = 0;
  float last_loss_ = 0;
};

double ProcessCpuSeconds() {
  rusage u{};
  getrusage(RUSAGE_SELF, &u);
  return double(u.ru_utime.tv_sec + u.ru_stime.tv_sec) +
         1e-6 * double(u.ru_utime.tv_usec + u.ru_stime.tv_usec);
}

// Wall and process CPU time of the timed loop (pauses excluded by the caller).
struct LoopClock {
  std::chrono::steady_clock::time_point wall0 = std::chrono::steady_clock::now();
  double cpu0 = ProcessCpuSeconds();
  double wall = 0, cpu = 0;
  void Pause() {
    wall += std::chrono::duration<double>(std::chrono::steady_clock::now() - wall0).count();
    cpu += ProcessCpuSeconds() - cpu0;
  }
  void Resume() {
    wall0 = std::chrono::steady_clock::now();
    cpu0 = ProcessCpuSeconds();
  }
};

void AddCounters(benchmark::State& state, const Rasterizer& r, bool forward, bool backward,
                 const LoopClock& clock) {
  const RenderStats& s = r.stats();
  double evals = 0;
  if (forward) evals += double(s.num_forward_evaluations);
  if (backward) evals += double(s.num_backward_evaluations);
  const double iterations = double(std::max<int64_t>(1, int64_t(state.iterations())));
  state.counters["evals_per_s"] = clock.wall > 0 ? evals * iterations / clock.wall : 0.0;
  state.counters["process_cpu_ms"] = 1e3 * clock.cpu / iterations;
  state.counters["fwd_evals"] = double(s.num_forward_evaluations);
  state.counters["bwd_evals"] = double(s.num_backward_evaluations);
  state.counters["threads"] = r.num_threads();
  state.counters["visible"] = double(s.num_visible);
  state.counters["pairs"] = double(s.num_pairs);
  state.counters["peak_rss_MB"] = PeakRssMb();
  state.counters["workspace_MB"] = double(r.workspace_bytes()) / (1024.0 * 1024.0);
  state.counters["preprocess_ms"] = s.preprocess_ms;
  state.counters["binning_ms"] = s.binning_ms;
  state.counters["fwd_blend_ms"] = s.forward_blend_ms;
  state.counters["bwd_blend_ms"] = s.backward_blend_ms;
  state.counters["bwd_gauss_ms"] = s.backward_gaussian_ms;
  state.SetLabel(r.isa());
}

constexpr size_t kNumGaussians = 100000;

std::unique_ptr<Trainer> MakeLegoTrainer(int resolution, int max_views, bool densifying = false) {
  std::vector<View> views = LoadViews(g_data_dir, resolution, max_views);
  if (views.empty()) return nullptr;
  return std::make_unique<Trainer>(MakeRandomGaussians(kNumGaussians, 42), std::move(views), densifying);
}

// Training steps on the lego views; densifying: with the densification statistics.
void RunTrainSteps(benchmark::State& state, bool densifying) {
  auto trainer = MakeLegoTrainer(int(state.range(0)), 100, densifying);
  if (!trainer) {
    state.SkipWithError("could not load the views");
    return;
  }
  for (int i = 0; i < 3; ++i) trainer->Step();  // warm the workspace
  LoopClock clock;
  for (auto _ : state) trainer->Step();
  clock.Pause();
  AddCounters(state, trainer->raster(), true, true, clock);
  state.counters["loss"] = trainer->last_loss();
}

void BM_TrainStep(benchmark::State& state) { RunTrainSteps(state, false); }
// BM_TrainStep plus the densification statistics (the cost of a densifying step).
void BM_TrainStepDensifying(benchmark::State& state) { RunTrainSteps(state, true); }

void BM_TrainStepMemory(benchmark::State& state) {
  // Few views so that the peak is the rasterizer's, not the dataset's.
  auto trainer = MakeLegoTrainer(int(state.range(0)), 2);
  if (!trainer) {
    state.SkipWithError("could not load the views");
    return;
  }
  LoopClock clock;
  for (auto _ : state) trainer->Step();
  clock.Pause();
  AddCounters(state, trainer->raster(), true, true, clock);
}

void BM_Forward(benchmark::State& state) {
  auto trainer = MakeLegoTrainer(int(state.range(0)), 100);
  if (!trainer) {
    state.SkipWithError("could not load the views");
    return;
  }
  trainer->ForwardOnly();
  LoopClock clock;
  for (auto _ : state) trainer->ForwardOnly();
  clock.Pause();
  AddCounters(state, trainer->raster(), true, false, clock);
}

void BM_Backward(benchmark::State& state) {
  auto trainer = MakeLegoTrainer(int(state.range(0)), 100);
  if (!trainer) {
    state.SkipWithError("could not load the views");
    return;
  }
  trainer->PrepareBackward();
  trainer->BackwardOnly();
  LoopClock clock;
  clock.Pause();
  for (auto _ : state) {
    state.PauseTiming();
    trainer->PrepareBackward();
    clock.Resume();
    state.ResumeTiming();
    trainer->BackwardOnly();
    clock.Pause();
  }
  AddCounters(state, trainer->raster(), false, true, clock);
}

// Synthetic scene (no data needed): camera at distance 4 looking at the cube's centre.
std::vector<View> SyntheticViews(int resolution) {
  std::vector<View> views(4);
  for (int i = 0; i < 4; ++i) {
    const float a = 0.5f * float(i);
    RasterCamera& c = views[size_t(i)].camera;
    c.width = c.height = resolution;
    c.fx = c.fy = 1.39f * resolution;
    c.cx = c.cy = 0.5f * resolution;
    const float R[9] = {std::cos(a), 0, -std::sin(a), 0, 1, 0, std::sin(a), 0, std::cos(a)};
    std::copy(R, R + 9, c.R);
    c.t[0] = 0;
    c.t[1] = 0;
    c.t[2] = 4.0f;
    views[size_t(i)].rgb.assign(3 * size_t(resolution) * resolution, 0.5f);
  }
  return views;
}

void BM_TrainStepSynthetic(benchmark::State& state) {
  Trainer t(MakeRandomGaussians(kNumGaussians, 42), SyntheticViews(int(state.range(0))));
  for (int i = 0; i < 2; ++i) t.Step();
  LoopClock clock;
  for (auto _ : state) t.Step();
  clock.Pause();
  AddCounters(state, t.raster(), true, true, clock);
}

void BM_ImageLoss(benchmark::State& state) {
  const int r = int(state.range(0));
  std::vector<float> x(3 * size_t(r) * r), y(x.size()), g(x.size());
  std::mt19937 rng(1);
  std::uniform_real_distribution<float> u(0, 1);
  for (size_t i = 0; i < x.size(); ++i) {
    x[i] = u(rng);
    y[i] = u(rng);
  }
  ImageLoss loss;
  for (auto _ : state) benchmark::DoNotOptimize(loss.Compute(x.data(), y.data(), 3, r, r, g.data()));
}

}  // namespace

int main(int argc, char** argv) {
  // Our own flag, removed before Google Benchmark sees the arguments.
  std::vector<char*> args;
  for (int i = 0; i < argc; ++i) {
    if (std::strcmp(argv[i], "--data") == 0 && i + 1 < argc) {
      g_data_dir = argv[++i];
    } else if (std::strncmp(argv[i], "--data=", 7) == 0) {
      g_data_dir = argv[i] + 7;
    } else {
      args.push_back(argv[i]);
    }
  }
  int n = int(args.size());
  benchmark::Initialize(&n, args.data());
  auto ms = benchmark::kMillisecond;
  benchmark::RegisterBenchmark("BM_TrainStepSynthetic", BM_TrainStepSynthetic)->Arg(200)->Unit(ms);
  benchmark::RegisterBenchmark("BM_ImageLoss", BM_ImageLoss)->Arg(200)->Arg(400)->Unit(ms);
  const bool have_data = !g_data_dir.empty() && std::ifstream(g_data_dir + "/transforms_train.json").good();
  if (have_data) {
    benchmark::RegisterBenchmark("BM_TrainStep", BM_TrainStep)->Arg(200)->Arg(400)->Unit(ms);
    benchmark::RegisterBenchmark("BM_TrainStepDensifying", BM_TrainStepDensifying)->Arg(200)->Unit(ms);
    benchmark::RegisterBenchmark("BM_Forward", BM_Forward)->Arg(200)->Arg(400)->Unit(ms);
    benchmark::RegisterBenchmark("BM_Backward", BM_Backward)->Arg(200)->Arg(400)->Unit(ms);
    benchmark::RegisterBenchmark("BM_TrainStepMemory", BM_TrainStepMemory)
        ->Arg(800)
        ->Unit(ms)

        ->Iterations(5);
  } else {
    std::fprintf(stderr,
                 "bench_raster: no --data DIR with transforms_train.json given; skipping "
                 "BM_TrainStep, BM_TrainStepDensifying, BM_Forward, BM_Backward and BM_TrainStepMemory\n");
  }
  benchmark::RunSpecifiedBenchmarks();
  benchmark::Shutdown();
  return 0;
}
