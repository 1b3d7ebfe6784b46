// Orchestration of the rasterizer: preprocessing, depth sort, binning into tiles, the tile
// kernels (SIMD for float, scalar otherwise) and the deterministic gradient reduction.
//
// Determinism: every Gaussian-tile pair owns one gradient slot, written by exactly one tile;
// slots are numbered per Gaussian in row-major tile order and summed in that order, so the
// result does not depend on which thread ran which tile.
#include "pugs/raster/rasterizer.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstring>
#include <ctime>
#include <limits>
#include <new>
#include <thread>
#include <utility>

#include "preprocess.h"
#include "pugs/core/parallel.h"
#include "tile_kernels_scalar.h"

namespace pugs::raster {
namespace {

using internal::ChannelLayout;
using internal::kGeoStride;
using internal::kSlotHeader;
using internal::kTileSize;
using internal::TileArgs;

// Bounding boxes of at least this many tiles get the exact ellipse-tile test.
constexpr int kTileTestMinTiles = 9;

// Cache-line aligned storage for the Gaussian records (kGeoStride floats = half a line), which
// the tile kernels read in random order: a record across two lines would cost two misses.
template <typename V>
struct CacheLineAllocator {
  using value_type = V;
  static constexpr std::align_val_t kAlign{64};
  CacheLineAllocator() = default;
  template <typename U>
  CacheLineAllocator(const CacheLineAllocator<U>&) {}
  V* allocate(size_t n) { return static_cast<V*>(::operator new(n * sizeof(V), kAlign)); }
  void deallocate(V* p, size_t) { ::operator delete(p, kAlign); }
  template <typename U>
  bool operator==(const CacheLineAllocator<U>&) const {
    return true;
  }
};
template <typename V>
using CacheLineVector = std::vector<V, CacheLineAllocator<V>>;

template <typename V, typename A>
size_t Bytes(const std::vector<V, A>& v) {
  return v.capacity() * sizeof(V);
}

// Stable LSD radix sort of (key, value) by 32-bit key, 4 passes of 8 bits.
void RadixSort32(std::vector<uint32_t>& keys, std::vector<uint32_t>& values, std::vector<uint32_t>& tmp_keys,
                 std::vector<uint32_t>& tmp_values) {
  const size_t n = keys.size();
  tmp_keys.resize(n);
  tmp_values.resize(n);
  for (int shift = 0; shift < 32; shift += 8) {
    size_t count[257] = {0};
    for (size_t i = 0; i < n; ++i) ++count[((keys[i] >> shift) & 255u) + 1];
    if (count[1] == n) continue;  // all keys share this digit: nothing moves
    for (int b = 0; b < 256; ++b) count[b + 1] += count[b];
    for (size_t i = 0; i < n; ++i) {
      const size_t dst = count[(keys[i] >> shift) & 255u]++;
      tmp_keys[dst] = keys[i];
      tmp_values[dst] = values[i];
    }
    keys.swap(tmp_keys);
    values.swap(tmp_values);
  }
}

// Stage timers: wall clock. Building with PUGS_RASTER_THREAD_CPU_TIMERS measures the calling
// thread's CPU time instead (for profiling single-threaded runs on a busy machine).
#ifdef PUGS_RASTER_THREAD_CPU_TIMERS
struct ThreadClock {
  using time_point = double;
  static double now() {
    timespec ts;
    clock_gettime(CLOCK_THREAD_CPUTIME_ID, &ts);
    return double(ts.tv_sec) * 1e3 + double(ts.tv_nsec) * 1e-6;
  }
};
double MsSince(double t0) { return ThreadClock::now() - t0; }
#define PUGS_STAGE_CLOCK ThreadClock
#else
double MsSince(std::chrono::steady_clock::time_point t0) {
  return std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
}
#define PUGS_STAGE_CLOCK std::chrono::steady_clock
#endif

}  // namespace

namespace internal {
bool CpuHasAvx2() { return __builtin_cpu_supports("avx2") && __builtin_cpu_supports("fma"); }
bool CpuHasAvx512() {
  return CpuHasAvx2() && __builtin_cpu_supports("avx512f") && __builtin_cpu_supports("avx512dq") &&
         __builtin_cpu_supports("avx512bw") && __builtin_cpu_supports("avx512vl");
}
}  // namespace internal

template <typename T>
struct BasicRasterizer<T>::Impl {
  RasterizerOptions options;
  ParallelArena arena;
  int threads = 1;
  const char* isa_name = "scalar";
  void (*forward_kernel)(TileArgs<T>&) = &internal::ForwardTileScalar<T>;
  void (*backward_kernel)(TileArgs<T>&) = &internal::BackwardTileScalar<T>;
  internal::ActivationKernel activation_kernel = nullptr;

  // State of the last Forward, reused by Backward.
  bool have_forward = false;
  internal::CameraT<T> cam{};
  ChannelLayout layout;
  RenderOptions render_options;
  size_t num_gaussians = 0;
  int tiles_x = 0, tiles_y = 0;
  RenderStats stats;

  // Per Gaussian (original index).
  CacheLineVector<T> geo_by_index;
  std::vector<T> channels_by_index;
  std::vector<int32_t> rect_by_index;  // tile rectangle [tx0, tx1] x [ty0, ty1]
  std::vector<uint32_t> depth_key;     // float bits of z, or ~0u for culled Gaussians
  std::vector<uint8_t> invalid;
  std::vector<int> radius_by_index;
  std::vector<uint64_t> tile_mask;                // which tiles of a big footprint the ellipse reaches
  std::vector<internal::Projected<T>> projected;  // forward intermediates reused by Backward
  std::vector<T> act_scales, act_opacity, act_tau;
  // Per rank (visible Gaussians in depth order).
  std::vector<uint32_t> rank_gid, sort_keys, tmp_keys, tmp_values;
  CacheLineVector<T> geo;
  std::vector<T> channels;
  std::vector<T> rank_depth;          // camera z per rank, only for RenderOptions::median_depth
  std::vector<uint32_t> slot_offset;  // first slot of each Gaussian (by index); size N + 1
  // Per tile.
  std::vector<uint32_t> tile_start, block_hist;
  std::vector<uint64_t> tile_evaluations;
  std::vector<uint32_t> list_rank, list_slot;
  std::vector<uint8_t> observed_by_slot;  // per Gaussian-tile pair, set by the forward kernels
  bool track_observed = false;           // the last forward had RenderOptions::observed
  // Per pixel.
  std::vector<T> out_planes, final_T, grad_planes, background, median_plane;
  std::vector<uint32_t> last;
  // Backward.
  std::vector<T> slot_grads;
  std::vector<std::vector<T>> thread_scratch;

  explicit Impl(const RasterizerOptions& o)
      : options(o), arena(o.num_threads) {
    threads = arena.max_concurrency();
    if constexpr (std::is_same_v<T, float>) {
      const bool want512 = o.isa == "auto" || o.isa == "avx512";
      const bool want2 = want512 || o.isa == "avx2";
      if (want512 && internal::CpuHasAvx512()) {
        isa_name = "avx512";
        forward_kernel = &internal::ForwardTileAvx512;
        backward_kernel = &internal::BackwardTileAvx512;
        activation_kernel = &internal::ActivationsAvx512;
      } else if (want2 && internal::CpuHasAvx2()) {
        isa_name = "avx2";
        forward_kernel = &internal::ForwardTileAvx2;
        backward_kernel = &internal::BackwardTileAvx2;
        activation_kernel = &internal::ActivationsAvx2;
      }
    }
    thread_scratch.resize(size_t(threads) + 1);
  }

  T* Scratch(size_t floats) {
    int index = ParallelThreadIndex();
    if (index < 0 || index >= int(thread_scratch.size())) index = int(thread_scratch.size()) - 1;
    std::vector<T>& s = thread_scratch[size_t(index)];
    if (s.size() < floats) s.resize(floats);
    return s.data();
  }

  size_t ScratchFloats() const { return size_t(3 * layout.count + 16) * kTileSize * kTileSize + 64; }

  bool TileTouched(const T* g, T tau, int tx, int ty) const {
    const T x0 = T(tx * kTileSize) + T(0.5), y0 = T(ty * kTileSize) + T(0.5);
    const T x1 = T(std::min((tx + 1) * kTileSize, cam.width)) - T(0.5);
    const T y1 = T(std::min((ty + 1) * kTileSize, cam.height)) - T(0.5);
    return internal::EllipseTouchesRect(g, tau, x0, x1, y0, y1);
  }

  TileArgs<T> MakeTileArgs(int tile) {
    TileArgs<T> a{};
    const int tx = tile % tiles_x, ty = tile / tiles_x;
    a.geo = geo.data();
    a.channels = channels.data();
    a.num_channels = layout.count;
    a.ranks = list_rank.data() + tile_start[tile];
    a.slots = list_slot.data() + tile_start[tile];
    a.count = int(tile_start[tile + 1] - tile_start[tile]);
    a.x0 = tx * kTileSize;
    a.y0 = ty * kTileSize;
    a.w = std::min(kTileSize, cam.width - a.x0);
    a.h = std::min(kTileSize, cam.height - a.y0);
    a.image_width = cam.width;
    a.plane_stride = int64_t(cam.width) * cam.height;
    a.background = background.data();
    a.out = out_planes.data();
    a.final_T = final_T.data();
    a.last = last.data();
    a.observed = track_observed ? observed_by_slot.data() : nullptr;
    a.rank_depth = render_options.median_depth ? rank_depth.data() : nullptr;
    a.median = render_options.median_depth ? median_plane.data() : nullptr;
    return a;
  }

  // blend = false stops after the binning (PixelWeights): no images, no Backward state.
  RasterStatus Forward(const RasterCamera& camera, const BasicGaussians<T>& g, const RenderOptions& ro,
                       BasicRenderImages<T>* images, bool blend = true);
  RasterStatus PixelWeights(const RasterCamera& camera, const BasicGaussians<T>& g,
                            const std::vector<int64_t>& pixels, BasicPixelWeights<T>* out);
  RasterStatus Backward(const RasterCamera& camera, const BasicGaussians<T>& g,
                        const BasicRenderImages<T>& grads, BasicGaussianGradients<T>* out);
};

template <typename T>
RasterStatus BasicRasterizer<T>::Impl::Forward(const RasterCamera& camera, const BasicGaussians<T>& g,
                                               const RenderOptions& ro, BasicRenderImages<T>* images,
                                               bool blend) {
  have_forward = false;
  if (images == nullptr) return RasterStatus::Error("Forward: images is null");
  if (!options.Check())
    return RasterStatus::Error("Forward: invalid RasterizerOptions (num_threads < 0 or unknown isa)");
  if (!camera.Check())
    return RasterStatus::Error(
        "Forward: invalid camera (need width, height >= 0, fx, fy > 0, 0 < near < far, all "
        "finite)");
  if (!g.Check()) return RasterStatus::Error("Forward: Gaussian arrays have inconsistent sizes");
  if (!ro.Check()) return RasterStatus::Error("Forward: non-finite background colour");
  if (ro.features && g.feature_dim > 0 && g.features.size() != g.size() * size_t(g.feature_dim))
    return RasterStatus::Error("Forward: features requested but Gaussians have none");
  if (g.size() >= size_t(std::numeric_limits<uint32_t>::max()))
    return RasterStatus::Error("Forward: too many Gaussians");

  cam = internal::MakeCamera<T>(camera);
  layout = internal::MakeChannelLayout(ro, g.feature_dim);
  render_options = ro;
  num_gaussians = g.size();
  stats = RenderStats{};
  const int W = camera.width, H = camera.height;
  const size_t N = g.size();
  const size_t HW = size_t(W) * size_t(H);
  const int C = layout.count;
  tiles_x = (W + kTileSize - 1) / kTileSize;
  tiles_y = (H + kTileSize - 1) / kTileSize;
  const int num_tiles = tiles_x * tiles_y;

  background.assign(size_t(C), T(0));
  if (layout.rgb >= 0)
    for (int c = 0; c < 3; ++c) background[size_t(layout.rgb + c)] = T(ro.background[c]);

  auto t0 = PUGS_STAGE_CLOCK::now();
  // 1. Project every Gaussian (parallel, each writes only its own entries).
  geo_by_index.resize(N * kGeoStride);
  channels_by_index.resize(N * size_t(C));
  rect_by_index.resize(N * 4);
  depth_key.resize(N);
  invalid.resize(N);
  radius_by_index.resize(N);
  projected.resize(N);
  internal::Activations<T> act;
  if constexpr (std::is_same_v<T, float>) {
    if (activation_kernel != nullptr && HW > 0 && N > 0) {
      act_scales.resize(3 * N);
      act_opacity.resize(N);
      act_tau.resize(N);
      arena.Execute([&] {
        constexpr size_t kChunk = 4096;  // element-wise: the split cannot change results
        ParallelFor(size_t(0), (N + kChunk - 1) / kChunk, [&](size_t c) {
          const size_t b = c * kChunk, n = std::min(kChunk, N - b);
          activation_kernel(&g.log_scales[3 * b], &g.opacity_logits[b], int64_t(n), &act_scales[3 * b],
                            &act_opacity[b], &act_tau[b]);
        });
      });
      act.scales = act_scales.data();
      act.opacity = act_opacity.data();
      act.log_255_opacity = act_tau.data();
    }
  }
  if (HW > 0) {
    arena.Execute([&] {
      ParallelForRange(size_t(0), N, size_t(1024), [&](size_t begin, size_t end) {
        for (size_t i = begin; i != end; ++i) {
          internal::Projected<T>& p = projected[i];
          depth_key[i] = ~0u;
          radius_by_index[i] = 0;
          invalid[i] = !internal::GaussianIsValid(g, i);
          if (invalid[i]) continue;
          // data() + offset: with no channel (an alpha- or median-only render) the vector is empty.
          if (!internal::ProjectGaussian(cam, g, i, layout, p, &geo_by_index[i * kGeoStride],
                                         channels_by_index.data() + i * size_t(C), act))
            continue;
          int32_t* r = &rect_by_index[4 * i];
          r[0] = p.rect[0] / kTileSize;
          r[1] = p.rect[1] / kTileSize;
          r[2] = p.rect[2] / kTileSize;
          r[3] = p.rect[3] / kTileSize;
          const float zf = float(p.pc[2]);
          uint32_t bits;
          std::memcpy(&bits, &zf, 4);
          depth_key[i] = bits;  // z > 0, so the float bits sort like the values
          radius_by_index[i] = p.radius;
        }
      });
    });
  }
  for (size_t i = 0; i < N; ++i) stats.num_invalid += invalid[i];

  stats.preprocess_ms = MsSince(t0);
  t0 = PUGS_STAGE_CLOCK::now();
  // Binning. Work is split in fixed-size blocks (not per thread), so the lists are identical
  // to a serial pass whatever the thread count.
  constexpr size_t kBlock = 8192;
  // Tiles of Gaussian i's footprint that its ellipse really reaches, in row-major order. The
  // exact ellipse-tile test only pays off for big footprints (on small splats it costs more in
  // binning than it saves in blending); its outcome is cached as a bit mask (boxes of up to 64
  // tiles) by the counting pass, so the later passes only read bits.
  auto test_tiles_of = [&](size_t i) {
    const int32_t* rc = &rect_by_index[4 * i];
    return (rc[1] - rc[0] + 1) * (rc[3] - rc[2] + 1) >= kTileTestMinTiles;
  };
  auto for_each_tile = [&](size_t i, auto&& visit) {
    const int32_t* rc = &rect_by_index[4 * i];
    const int nx = rc[1] - rc[0] + 1, ny = rc[3] - rc[2] + 1;
    if (!test_tiles_of(i)) {
      for (int ty = rc[2]; ty <= rc[3]; ++ty)
        for (int tx = rc[0]; tx <= rc[1]; ++tx) visit(ty * tiles_x + tx);
    } else if (nx * ny <= 64) {
      const uint64_t mask = tile_mask[i];
      for (int k = 0; k < nx * ny; ++k)
        if (mask >> k & 1u) visit((rc[2] + k / nx) * tiles_x + rc[0] + k % nx);
    } else {
      const T* gi = &geo_by_index[i * kGeoStride];
      const T tau = projected[i].tau;
      for (int ty = rc[2]; ty <= rc[3]; ++ty)
        for (int tx = rc[0]; tx <= rc[1]; ++tx)
          if (TileTouched(gi, tau, tx, ty)) visit(ty * tiles_x + tx);
    }
  };
  auto count_tiles = [&](size_t i) -> uint32_t {
    const int32_t* rc = &rect_by_index[4 * i];
    const int nx = rc[1] - rc[0] + 1, ny = rc[3] - rc[2] + 1;
    if (!test_tiles_of(i)) return uint32_t(nx * ny);
    if (nx * ny <= 64) {
      const T* gi = &geo_by_index[i * kGeoStride];
      const T tau = projected[i].tau;
      uint64_t mask = 0;
      for (int k = 0; k < nx * ny; ++k)
        if (TileTouched(gi, tau, rc[0] + k % nx, rc[2] + k / nx)) mask |= uint64_t(1) << k;
      tile_mask[i] = mask;
      return uint32_t(__builtin_popcountll(mask));
    }
    uint32_t n = 0;
    for_each_tile(i, [&](int) { ++n; });
    return n;
  };

  // 2. Pairs per Gaussian; slots are numbered by Gaussian index (so Backward walks memory in
  // order) and, within a Gaussian, in row-major tile order.
  slot_offset.resize(N + 1);
  tile_mask.resize(N);
  if (HW > 0) {
    arena.Execute([&] {
      ParallelFor(size_t(0), (N + kBlock - 1) / kBlock, [&](size_t blk) {
        for (size_t i = blk * kBlock; i < std::min(N, (blk + 1) * kBlock); ++i) {
          uint32_t n = 0;
          if (depth_key[i] != ~0u) n = count_tiles(i);
          if (n == 0 && depth_key[i] != ~0u) {  // the box only grazed tiles the ellipse misses
            depth_key[i] = ~0u;
            radius_by_index[i] = 0;
          }
          slot_offset[i] = n;
        }
      });
    });
  } else {
    std::fill(slot_offset.begin(), slot_offset.end(), 0u);
  }
  uint64_t pairs = 0;
  for (size_t i = 0; i < N; ++i) {
    const uint32_t n = slot_offset[i];
    slot_offset[i] = uint32_t(pairs);
    pairs += n;
  }
  if (pairs >= std::numeric_limits<uint32_t>::max())
    return RasterStatus::Error("Forward: more than 2^32 Gaussian-tile pairs");
  slot_offset[N] = uint32_t(pairs);
  stats.num_pairs = pairs;

  // 3. Depth order of the visible Gaussians (stable: ties keep index order).
  rank_gid.clear();
  sort_keys.clear();
  if (HW > 0)
    for (size_t i = 0; i < N; ++i)
      if (depth_key[i] != ~0u) {
        rank_gid.push_back(uint32_t(i));
        sort_keys.push_back(depth_key[i]);
      }
  RadixSort32(sort_keys, rank_gid, tmp_keys, tmp_values);
  const size_t ranks = rank_gid.size();
  stats.num_visible = ranks;

  // 4. Counting sort of the pairs by tile, in depth order: per block of ranks a tile
  // histogram, then exclusive offsets per (block, tile), then each block scatters.
  const size_t blocks = (ranks + kBlock - 1) / kBlock;
  block_hist.assign(blocks * size_t(num_tiles), 0u);
  geo.resize(ranks * kGeoStride);
  channels.resize(ranks * size_t(C));
  rank_depth.resize(ro.median_depth ? ranks : 0);
  list_rank.resize(pairs);
  list_slot.resize(pairs);
  arena.Execute([&] {
    ParallelFor(size_t(0), blocks, [&](size_t blk) {
      uint32_t* hist = &block_hist[blk * size_t(num_tiles)];
      const size_t end = std::min(ranks, (blk + 1) * kBlock);
      for (size_t r = blk * kBlock; r < end; ++r) {
        // Depth order visits the per-index arrays at random: prefetch ahead.
        if (r + 16 < end) {
          const size_t ahead = rank_gid[r + 16];
          __builtin_prefetch(&geo_by_index[ahead * kGeoStride]);
          __builtin_prefetch(&rect_by_index[4 * ahead]);
          if (C > 0) __builtin_prefetch(&channels_by_index[ahead * size_t(C)]);
        }
        const uint32_t gid = rank_gid[r];
        std::memcpy(&geo[r * kGeoStride], &geo_by_index[size_t(gid) * kGeoStride], sizeof(T) * kGeoStride);
        if (C > 0) std::memcpy(&channels[r * size_t(C)], &channels_by_index[size_t(gid) * C], sizeof(T) * C);
        if (ro.median_depth) rank_depth[r] = projected[gid].pc[2];
        for_each_tile(gid, [&](int tile) { ++hist[tile]; });
      }
    });
  });
  tile_start.assign(size_t(num_tiles) + 1, 0);
  uint32_t running = 0;
  for (int t = 0; t < num_tiles; ++t) {
    tile_start[size_t(t)] = running;
    for (size_t blk = 0; blk < blocks; ++blk) {
      uint32_t& h = block_hist[blk * size_t(num_tiles) + size_t(t)];
      const uint32_t count = h;
      h = running;  // becomes this block's cursor in tile t
      running += count;
    }
  }
  tile_start[size_t(num_tiles)] = running;
  arena.Execute([&] {
    ParallelFor(size_t(0), blocks, [&](size_t blk) {
      uint32_t* cursor = &block_hist[blk * size_t(num_tiles)];
      const size_t end = std::min(ranks, (blk + 1) * kBlock);
      for (size_t r = blk * kBlock; r < end; ++r) {
        const uint32_t gid = rank_gid[r];
        uint32_t slot = slot_offset[gid];
        for_each_tile(gid, [&](int tile) {
          const uint32_t dst = cursor[tile]++;
          list_rank[dst] = uint32_t(r);
          list_slot[dst] = slot++;
        });
      }
    });
  });

  stats.binning_ms = MsSince(t0);
  if (!blend) return RasterStatus::Ok();
  t0 = PUGS_STAGE_CLOCK::now();
  // 5. Blend tiles in parallel; each tile writes only its own pixels.
  out_planes.resize(size_t(C) * HW);
  final_T.resize(HW);
  last.resize(HW);
  median_plane.assign(ro.median_depth ? HW : 0, T(0));
  tile_evaluations.assign(size_t(num_tiles), 0);
  track_observed = ro.observed;
  observed_by_slot.assign(track_observed ? pairs : 0, 0);
  const size_t scratch_floats = ScratchFloats();
  if (num_tiles > 0) {
    arena.Execute([&] {
      ParallelForRange(0, num_tiles, 1, [&](int begin, int end) {
        for (int t = begin; t != end; ++t) {
          TileArgs<T> a = MakeTileArgs(t);
          a.scratch = Scratch(scratch_floats);
          // The SIMD kernels keep list indices in float lanes, exact below 2^24.
          if (a.count < (1 << 24))
            forward_kernel(a);
          else
            internal::ForwardTileScalar<T>(a);
          tile_evaluations[size_t(t)] = a.evaluations;
        }
      });
    });
  }
  for (uint64_t e : tile_evaluations) stats.num_forward_evaluations += e;
  stats.forward_blend_ms = MsSince(t0);

  // 6. Hand out the requested images.
  images->width = W;
  images->height = H;
  images->feature_dim = layout.feature_dim;
  auto copy_planes = [&](bool wanted, int offset, int count, std::vector<T>& dst) {
    if (!wanted || offset < 0) {
      dst.clear();
      return;
    }
    dst.resize(size_t(count) * HW);
    std::copy_n(out_planes.begin() + std::ptrdiff_t(size_t(offset) * HW), size_t(count) * HW, dst.begin());
  };
  copy_planes(ro.rgb, layout.rgb, 3, images->rgb);
  copy_planes(ro.depth, layout.depth, 1, images->depth);
  copy_planes(ro.normal, layout.normal, 3, images->normal);
  copy_planes(ro.plane_distance, layout.plane, 1, images->plane_distance);
  copy_planes(ro.features && layout.features >= 0, layout.features, layout.feature_dim, images->features);
  if (ro.median_depth)
    images->median_depth = median_plane;
  else
    images->median_depth.clear();
  if (ro.alpha) {
    images->alpha.resize(HW);
    for (size_t p = 0; p < HW; ++p) images->alpha[p] = T(1) - final_T[p];
  } else {
    images->alpha.clear();
  }
  if (ro.plane_depth) {
    images->plane_depth.resize(HW);
    const T* n = out_planes.data() + size_t(layout.normal) * HW;  // HW may be 0: no operator[]
    const T* d = out_planes.data() + size_t(layout.plane) * HW;
    for (int y = 0; y < H; ++y)
      for (int x = 0; x < W; ++x) {
        const size_t p = size_t(y) * W + x;
        // Ray through the pixel centre (PGSR assumes cx = W/2 and integer pixel coordinates).
        const T rx = (T(x) + T(0.5) - cam.cx) / cam.fx, ry = (T(y) + T(0.5) - cam.cy) / cam.fy;
        const T q = -(n[p] * rx + n[HW + p] * ry + n[2 * HW + p] + T(1e-8));
        images->plane_depth[p] = d[p] / q;
      }
  } else {
    images->plane_depth.clear();
  }
  have_forward = true;
  return RasterStatus::Ok();
}

template <typename T>
RasterStatus BasicRasterizer<T>::Impl::Backward(const RasterCamera& camera, const BasicGaussians<T>& g,
                                                const BasicRenderImages<T>& grads,
                                                BasicGaussianGradients<T>* out) {
  if (out == nullptr) return RasterStatus::Error("Backward: gradients is null");
  if (!have_forward) return RasterStatus::Error("Backward: no successful Forward before");
  if (g.size() != num_gaussians || camera.width != cam.width || camera.height != cam.height)
    return RasterStatus::Error("Backward: camera or Gaussians differ from the last Forward");
  const int W = cam.width, H = cam.height;
  const size_t HW = size_t(W) * size_t(H);
  const size_t N = g.size();
  const int C = layout.count;
  auto check_size = [&](const std::vector<T>& v, size_t planes, bool rendered) {
    return v.empty() || (rendered && v.size() == planes * HW);
  };
  const RenderOptions& ro = render_options;
  if (!check_size(grads.rgb, 3, ro.rgb) || !check_size(grads.alpha, 1, ro.alpha) ||
      !check_size(grads.depth, 1, ro.depth) || !check_size(grads.normal, 3, ro.normal) ||
      !check_size(grads.plane_distance, 1, ro.plane_distance) ||
      !check_size(grads.plane_depth, 1, ro.plane_depth) ||
      !check_size(grads.features, size_t(layout.feature_dim), layout.features >= 0))
    return RasterStatus::Error(
        "Backward: an image gradient has the wrong size or is for an image not rendered");
  if (!grads.median_depth.empty())
    return RasterStatus::Error("Backward: the median depth has no gradient (leave its vector empty)");

  // Output arrays, zero for Gaussians that were not visible.
  BasicGaussians<T>& pg = out->params;
  pg.sh_degree = g.sh_degree;
  pg.feature_dim = g.feature_dim;
  // With something rendered, every entry is written by the per-Gaussian pass below (no
  // separate clearing pass); otherwise everything is zero.
  const bool rendered = HW > 0 && !rank_gid.empty();
  auto prepare = [&](std::vector<T>& v, size_t n) {
    if (rendered)
      v.resize(n);
    else
      v.assign(n, T(0));
  };
  prepare(pg.positions, 3 * N);
  prepare(pg.log_scales, 3 * N);
  prepare(pg.rotations, 4 * N);
  prepare(pg.opacity_logits, N);
  prepare(pg.sh_dc, 3 * N);
  prepare(pg.sh_rest, g.sh_rest.empty() ? 0 : kShRestSize * N);
  prepare(pg.features, g.features.empty() ? 0 : size_t(g.feature_dim) * N);
  prepare(out->mean2d, 2 * N);
  if (render_options.abs_mean2d)
    prepare(out->mean2d_abs, 2 * N);
  else
    out->mean2d_abs.clear();
  out->radii.resize(N);
  for (size_t i = 0; i < N; ++i) out->radii[i] = radius_by_index[i];
  out->observed.assign(track_observed ? N : 0, 0);
  if (HW == 0 || rank_gid.empty()) return RasterStatus::Ok();

  // Per-pixel dL/d(channel) planes; the plane depth is chained into normal and distance.
  grad_planes.assign(size_t(C) * HW, T(0));
  auto add_planes = [&](const std::vector<T>& src, int offset, int count) {
    if (src.empty() || offset < 0) return;
    T* dst = &grad_planes[size_t(offset) * HW];
    for (size_t k = 0; k < size_t(count) * HW; ++k) dst[k] += src[k];
  };
  add_planes(grads.rgb, layout.rgb, 3);
  add_planes(grads.depth, layout.depth, 1);
  add_planes(grads.normal, layout.normal, 3);
  add_planes(grads.plane_distance, layout.plane, 1);
  add_planes(grads.features, layout.features, layout.feature_dim);
  if (!grads.plane_depth.empty()) {
    const T* n = out_planes.data() + size_t(layout.normal) * HW;
    const T* d = out_planes.data() + size_t(layout.plane) * HW;
    T* dn = &grad_planes[size_t(layout.normal) * HW];
    T* dd = &grad_planes[size_t(layout.plane) * HW];
    for (int y = 0; y < H; ++y)
      for (int x = 0; x < W; ++x) {
        const size_t p = size_t(y) * W + x;
        const T rx = (T(x) + T(0.5) - cam.cx) / cam.fx, ry = (T(y) + T(0.5) - cam.cy) / cam.fy;
        const T q = -(n[p] * rx + n[HW + p] * ry + n[2 * HW + p] + T(1e-8));
        const T gz = grads.plane_depth[p];
        dd[p] += gz / q;
        const T s = gz * d[p] / (q * q);  // dZ/dN = D r / q^2
        dn[p] += s * rx;
        dn[HW + p] += s * ry;
        dn[2 * HW + p] += s;
      }
  }
  const T* grad_alpha = grads.alpha.empty() ? nullptr : grads.alpha.data();

  // Per-pair gradients, one slot each, written by the owning tile only.
  const int stride = kSlotHeader + C;
  slot_grads.resize(size_t(slot_offset.back()) * size_t(stride));
  const int num_tiles = tiles_x * tiles_y;
  const size_t scratch_floats = ScratchFloats();
  auto t0 = PUGS_STAGE_CLOCK::now();
  tile_evaluations.assign(size_t(num_tiles), 0);
  arena.Execute([&] {
    ParallelForRange(0, num_tiles, 1, [&](int begin, int end) {
      for (int t = begin; t != end; ++t) {
        TileArgs<T> a = MakeTileArgs(t);
        a.scratch = Scratch(scratch_floats);
        a.grad_out = grad_planes.data();
        a.grad_alpha = grad_alpha;
        a.slot_grads = slot_grads.data();
        a.abs_mean2d = render_options.abs_mean2d;
        if (a.count < (1 << 24))
          backward_kernel(a);
        else
          internal::BackwardTileScalar<T>(a);
        tile_evaluations[size_t(t)] = a.evaluations;
      }
    });
  });
  stats.num_backward_evaluations = 0;
  for (uint64_t e : tile_evaluations) stats.num_backward_evaluations += e;
  stats.backward_blend_ms = MsSince(t0);
  t0 = PUGS_STAGE_CLOCK::now();

  // Per Gaussian: sum its slots in slot order, then back through the projection.
  arena.Execute([&] {
    ParallelForRange(size_t(0), N, size_t(512), [&](size_t begin, size_t end) {
      T* sum = Scratch(size_t(stride));
      for (size_t gid = begin; gid != end; ++gid) {
        auto clear = [gid](std::vector<T>& v, size_t width) {
          if (!v.empty()) std::fill_n(v.begin() + std::ptrdiff_t(gid * width), width, T(0));
        };
        if (slot_offset[gid] == slot_offset[gid + 1]) {  // not visible
          clear(pg.positions, 3);
          clear(pg.log_scales, 3);
          clear(pg.rotations, 4);
          clear(pg.opacity_logits, 1);
          clear(pg.sh_dc, 3);
          clear(pg.sh_rest, kShRestSize);
          clear(pg.features, size_t(g.feature_dim));
          clear(out->mean2d, 2);
          clear(out->mean2d_abs, 2);
          continue;
        }
        // Parts BackwardGaussian does not write for this render.
        if (layout.rgb < 0) clear(pg.sh_dc, 3);
        if (layout.rgb < 0 || g.sh_degree == 0) clear(pg.sh_rest, kShRestSize);
        if (layout.features < 0) clear(pg.features, size_t(g.feature_dim));
        std::fill_n(sum, stride, T(0));
        uint8_t observed = 0;
        for (uint32_t s = slot_offset[gid]; s < slot_offset[gid + 1]; ++s) {
          const T* src = &slot_grads[size_t(s) * stride];
          for (int k = 0; k < stride; ++k) sum[k] += src[k];
          if (track_observed) observed |= observed_by_slot[s];
        }
        if (track_observed) out->observed[gid] = observed;
        internal::BackwardGaussian(cam, g, gid, layout, projected[gid], sum, pg);
        out->mean2d[2 * gid] = sum[0];
        out->mean2d[2 * gid + 1] = sum[1];
        if (!out->mean2d_abs.empty()) {
          out->mean2d_abs[2 * gid] = sum[6];
          out->mean2d_abs[2 * gid + 1] = sum[7];
        }
      }
    });
  });
  stats.backward_gaussian_ms = MsSince(t0);
  return RasterStatus::Ok();
}

template <typename T>
RasterStatus BasicRasterizer<T>::Impl::PixelWeights(const RasterCamera& camera, const BasicGaussians<T>& g,
                                                    const std::vector<int64_t>& pixels,
                                                    BasicPixelWeights<T>* out) {
  if (out == nullptr) return RasterStatus::Error("PixelWeights: weights is null");
  const int64_t HW = int64_t(camera.width) * camera.height;
  for (int64_t p : pixels)
    if (p < 0 || p >= HW) return RasterStatus::Error("PixelWeights: pixel index outside the image");
  RenderOptions ro;
  ro.rgb = false;
  BasicRenderImages<T> unused;
  RasterStatus status = Forward(camera, g, ro, &unused, false);
  if (!status.ok()) return status;
  // One list per pixel in parallel, then concatenated in pixel order: independent of threads.
  const size_t P = pixels.size();
  std::vector<std::vector<std::pair<uint32_t, T>>> lists(P);
  out->transmittance.assign(P, T(1));
  if (HW > 0) {
    arena.Execute([&] {
      ParallelFor(size_t(0), P, [&](size_t j) {
        const int x = int(pixels[j] % camera.width), y = int(pixels[j] / camera.width);
        const int tile = (y / kTileSize) * tiles_x + x / kTileSize;
        const T X = T(x) + T(0.5), Y = T(y) + T(0.5);
        T trans = 1;
        for (uint32_t k = tile_start[size_t(tile)]; k < tile_start[size_t(tile) + 1]; ++k) {
          const uint32_t rank = list_rank[k];
          const T alpha = internal::PixelAlpha(&geo[size_t(rank) * kGeoStride], X, Y);
          if (alpha < T(1) / T(255)) continue;
          const T test_T = trans * (1 - alpha);
          if (test_T < T(1e-4)) break;
          lists[j].emplace_back(rank_gid[rank], alpha * trans);
          trans = test_T;
        }
        out->transmittance[j] = trans;
      });
    });
  }
  out->begin.assign(P + 1, 0);
  for (size_t j = 0; j < P; ++j) out->begin[j + 1] = out->begin[j] + uint32_t(lists[j].size());
  out->gaussian.resize(out->begin[P]);
  out->weight.resize(out->begin[P]);
  for (size_t j = 0; j < P; ++j)
    for (size_t i = 0; i < lists[j].size(); ++i) {
      out->gaussian[out->begin[j] + i] = lists[j][i].first;
      out->weight[out->begin[j] + i] = lists[j][i].second;
    }
  return RasterStatus::Ok();
}

template <typename T>
BasicRasterizer<T>::BasicRasterizer(const RasterizerOptions& options)
    : impl_(std::make_unique<Impl>(options)) {}

template <typename T>
BasicRasterizer<T>::~BasicRasterizer() = default;

template <typename T>
RasterStatus BasicRasterizer<T>::Forward(const RasterCamera& camera, const BasicGaussians<T>& gaussians,
                                         const RenderOptions& options, BasicRenderImages<T>* images) {
  return impl_->Forward(camera, gaussians, options, images);
}

template <typename T>
RasterStatus BasicRasterizer<T>::Backward(const RasterCamera& camera, const BasicGaussians<T>& gaussians,
                                          const BasicRenderImages<T>& image_gradients,
                                          BasicGaussianGradients<T>* gradients) {
  return impl_->Backward(camera, gaussians, image_gradients, gradients);
}

template <typename T>
RasterStatus BasicRasterizer<T>::PixelWeights(const RasterCamera& camera, const BasicGaussians<T>& gaussians,
                                              const std::vector<int64_t>& pixels,
                                              BasicPixelWeights<T>* weights) {
  return impl_->PixelWeights(camera, gaussians, pixels, weights);
}

template <typename T>
const RenderStats& BasicRasterizer<T>::stats() const {
  return impl_->stats;
}

template <typename T>
const char* BasicRasterizer<T>::isa() const {
  return impl_->isa_name;
}

template <typename T>
int BasicRasterizer<T>::num_threads() const {
  return impl_->threads;
}

template <typename T>
size_t BasicRasterizer<T>::workspace_bytes() const {
  const Impl& m = *impl_;
  size_t b = Bytes(m.projected) + Bytes(m.act_scales) + Bytes(m.act_opacity) + Bytes(m.act_tau) +
             Bytes(m.geo_by_index) + Bytes(m.channels_by_index) + Bytes(m.rect_by_index) +
             Bytes(m.depth_key) + Bytes(m.invalid) + Bytes(m.radius_by_index) + Bytes(m.rank_gid) +
             Bytes(m.sort_keys) + Bytes(m.tmp_keys) + Bytes(m.tmp_values) + Bytes(m.geo) + Bytes(m.channels) +
             Bytes(m.rank_depth) + Bytes(m.slot_offset) + Bytes(m.tile_start) + Bytes(m.block_hist) +
             Bytes(m.tile_mask) + Bytes(m.tile_evaluations) + Bytes(m.list_rank) + Bytes(m.list_slot) +
             Bytes(m.out_planes) + Bytes(m.final_T) + Bytes(m.grad_planes) + Bytes(m.last) +
             Bytes(m.slot_grads) + Bytes(m.observed_by_slot) + Bytes(m.median_plane);
  for (const auto& s : m.thread_scratch) b += Bytes(s);
  return b;
}

template class BasicRasterizer<float>;
template class BasicRasterizer<double>;

}  // namespace pugs::raster
