// SIMD tile kernels, written once over an ISA traits class `Isa` (see tile_kernels_avx2.cpp /
// tile_kernels_avx512.cpp, which include this file inside their own namespace). SIMD runs across
// the 16 pixels of a tile row; the loops go Gaussian-outer, so per-pixel state lives in a small
// L1-resident scratch and each Gaussian's gradient stays in registers over the whole tile.
// No standard headers here (see tile_kernel_args.h).

// Pixels per tile row and bits of "still alive" pixels per row.
constexpr int kRow = ::pugs::raster::internal::kTileSize;
using ::pugs::raster::internal::kGeoStride;
constexpr float kLog2e = float(::pugs::raster::internal::kLog2e);
using ::pugs::raster::internal::AdamArgs;
using ::pugs::raster::internal::kSlotHeader;
using ::pugs::raster::internal::TileArgs;
// How many Gaussians ahead the kernels prefetch records.
constexpr int kPrefetch = 8;

// Rows [r0, r1] and columns [c0, c1] of the tile whose pixel centres lie in the Gaussian's
// bounding box; false when none.
inline bool RowRange(float mean, float ext, int origin, int size, int& lo_out, int& hi_out) {
  const float lo = mean - ext - 0.5f - float(origin);
  const float hi = mean + ext - 0.5f - float(origin);
  if (hi < 0.f || lo > float(size - 1)) return false;
  int lo_i = 0;
  if (lo > 0.f) {
    lo_i = int(lo);
    if (float(lo_i) < lo) ++lo_i;
  }
  const int hi_i = hi >= float(size - 1) ? size - 1 : int(hi);
  lo_out = lo_i;
  hi_out = hi_i;
  return lo_i <= hi_i;
}

template <int kC>
void ForwardTileImpl(TileArgs<float>& a) {
  using V = typename Isa::V;
  using M = typename Isa::M;
  constexpr int L = Isa::kWidth;
  constexpr unsigned kChunkMask = (1u << L) - 1u;
  const int C = kC > 0 ? kC : a.num_channels;
  float* trans = a.scratch;           // 256
  float* last = trans + kRow * kRow;  // 256, as floats (exact below 2^24)
  float* acc = last + kRow * kRow;    // C * 256
  float* median = acc + C * kRow * kRow;  // 256, used when a.median is set
  for (int i = 0; i < kRow * kRow; ++i) {
    trans[i] = 1.f;
    last[i] = 0.f;
    median[i] = 0.f;
  }
  for (int i = 0; i < C * kRow * kRow; ++i) acc[i] = 0.f;
  unsigned alive[kRow];
  const unsigned row_bits = a.w >= 32 ? ~0u : ((1u << a.w) - 1u);
  for (int r = 0; r < kRow; ++r) alive[r] = r < a.h ? row_bits : 0u;
  // Lanes whose transmittance is still above kObservedTransmittance (it only falls): once a
  // chunk has none, the observed and median tests cost one scalar AND per evaluation.
  const bool track_bright = a.observed != nullptr || a.median != nullptr;
  unsigned bright[kRow];
  for (int r = 0; r < kRow; ++r) bright[r] = track_bright ? alive[r] : 0u;  // not tracked: never bright
  int alive_count = a.w * a.h;
  V lane_x[kRow / L];
  for (int c = 0; c < kRow / L; ++c) {
    float xs[L];
    for (int l = 0; l < L; ++l) xs[l] = float(a.x0 + c * L + l) + 0.5f;
    lane_x[c] = Isa::Load(xs);
  }
  const V v_max_alpha = Isa::Set1(0.99f), v_min_alpha = Isa::Set1(1.f / 255.f);
  const V v_one = Isa::Set1(1.f), v_min_T = Isa::Set1(1e-4f);
  const V v_observed_T = Isa::Set1(::pugs::raster::internal::kObservedTransmittance);
  uint64_t evaluations = 0;

  for (int k = 0; k < a.count && alive_count > 0; ++k) {
    // The records of a tile's Gaussians are scattered over the whole scene: prefetch ahead.
    if (k + kPrefetch < a.count) {
      const uint32_t ahead = a.ranks[k + kPrefetch];
      __builtin_prefetch(a.geo + uint64_t(ahead) * kGeoStride);
      __builtin_prefetch(a.channels + uint64_t(ahead) * C);
    }
    const uint32_t rank = a.ranks[k];
    const float* g = a.geo + uint64_t(rank) * kGeoStride;
    int r0, r1, px0, px1;
    if (!RowRange(g[1], g[6], a.y0, a.h, r0, r1)) continue;
    if (!RowRange(g[0], g[7], a.x0, a.w, px0, px1)) continue;
    // With AVX-512 a tile row is one vector: a constant one-trip loop.
    const int c0 = kRow == L ? 0 : px0 / L, c1 = kRow == L ? 0 : px1 / L;
    // Base-2 exponent with the opacity folded in (see kGeoStride): opacity G = 2^(quadratic).
    const V mx = Isa::Set1(g[0]), g8 = Isa::Set1(kLog2e * g[2]), g9 = Isa::Set1(kLog2e * g[3]);
    const V g10 = Isa::Set1(kLog2e * g[4]), log2_opacity = Isa::Set1(g[5]);
    const float* col = a.channels + uint64_t(rank) * C;
    const V v_index = Isa::Set1(float(k + 1));
    unsigned observed = 0u;  // lanes where it contributes with transmittance > 0.5 in front
    for (int r = r0; r <= r1; ++r) {
      if (alive[r] == 0u) continue;
      // The Backward kernel computes these with the same operations, so both see one alpha.
      const V dy = Isa::Set1(float(a.y0 + r) + 0.5f - g[1]);
      const V g9dy = Isa::Mul(g9, dy);
      const V row_term = Isa::Fmadd(Isa::Mul(g10, dy), dy, log2_opacity);
      for (int c = c0; c <= c1; ++c) {
        const unsigned bits = (alive[r] >> (c * L)) & kChunkMask;
        if (bits == 0u) continue;
        evaluations += L;
        const V dx = Isa::Sub(lane_x[c], mx);
        const V alpha = Isa::Min(v_max_alpha, Isa::Exp2(Isa::Fmadd(Isa::Fmadd(g8, dx, g9dy), dx, row_term)));
        M m = Isa::And(Isa::FromBits(bits), Isa::Ge(alpha, v_min_alpha));
        // No early exit on an empty mask here: that branch is unpredictable and costs more than
        // the few masked instructions it would skip.
        const int offset = r * kRow + c * L;
        const V t = Isa::Load(trans + offset);
        const V test_t = Isa::Mul(t, Isa::Sub(v_one, alpha));
        const unsigned bright_bits = (bright[r] >> (c * L)) & kChunkMask;
        if (bright_bits != 0u) {
          // alpha <= 0.99, so a bright lane is never one that stops here.
          observed |= Isa::Bits(m) & bright_bits;
          const unsigned crossed = Isa::Bits(Isa::And(m, Isa::Ge(v_observed_T, test_t))) & bright_bits;
          bright[r] &= ~(crossed << (c * L));
          // This Gaussian takes these lanes' transmittance to 0.5 or below: their median depth.
          if (crossed != 0u && a.median != nullptr)
            Isa::MaskStore(median + offset, Isa::FromBits(crossed), Isa::Set1(a.rank_depth[rank]));
        }
        const M done = Isa::And(m, Isa::Lt(test_t, v_min_T));
        const unsigned done_bits = Isa::Bits(done);
        if (done_bits != 0u) {
          alive[r] &= ~(done_bits << (c * L));
          alive_count -= __builtin_popcount(done_bits);
          m = Isa::AndNot(m, done);
          if (Isa::Bits(m) == 0u) continue;
        }
        const V w = Isa::Zero(m, Isa::Mul(alpha, t));
        for (int ch = 0; ch < C; ++ch) {
          float* p = acc + ch * kRow * kRow + offset;
          Isa::Store(p, Isa::Fmadd(w, Isa::Set1(col[ch]), Isa::Load(p)));
        }
        Isa::MaskStore(trans + offset, m, test_t);
        Isa::MaskStore(last + offset, m, v_index);
      }
    }
    if (observed != 0u && a.observed != nullptr) a.observed[a.slots[k]] = 1;
  }

  for (int r = 0; r < a.h; ++r) {
    const int64_t row = int64_t(a.y0 + r) * a.image_width + a.x0;
    for (int x = 0; x < a.w; ++x) {
      const int i = r * kRow + x;
      for (int ch = 0; ch < C; ++ch)
        a.out[ch * a.plane_stride + row + x] = acc[ch * kRow * kRow + i] + trans[i] * a.background[ch];
      a.final_T[row + x] = trans[i];
      a.last[row + x] = uint32_t(last[i]);
      if (a.median != nullptr) a.median[row + x] = median[i];
    }
  }
  a.evaluations = evaluations;
}

// kAbs: also sum |dL/dmean2d| per pixel (AbsGS); the other position and conic gradients are
// folded per row (see below), but absolute values must be taken pixel by pixel.
template <int kC, bool kAbs>
void BackwardTileImpl(TileArgs<float>& a) {
  using V = typename Isa::V;
  using M = typename Isa::M;
  constexpr int L = Isa::kWidth;
  constexpr int kChunks = kRow / L;
  constexpr int kPix = kRow * kRow;
  const int C = kC > 0 ? kC : a.num_channels;
  const int stride = kSlotHeader + C;
  float* trans = a.scratch;  // transmittance behind the current Gaussian
  float* last = trans + kPix;
  float* extra = last + kPix;        // (dL/dalpha_acc - bg . dL/dpix) * T_final
  float* behind = extra + kPix;      // sum_c dL/dpix_c * (colour blended behind)_c
  float* dpix = behind + kPix;       // C * 256
  float* acc_mem = dpix + C * kPix;  // runtime-C channel accumulators, C * L
  unsigned rows_alive[kRow];
  int max_last = 0;
  for (int r = 0; r < kRow; ++r) {
    rows_alive[r] = 0u;
    for (int x = 0; x < kRow; ++x) {
      const int i = r * kRow + x;
      for (int ch = 0; ch < C; ++ch) dpix[ch * kPix + i] = 0.f;
      behind[i] = 0.f;
      trans[i] = 1.f;
      last[i] = 0.f;
      extra[i] = 0.f;
      if (r >= a.h || x >= a.w) continue;
      const int64_t pix = int64_t(a.y0 + r) * a.image_width + a.x0 + x;
      float e = a.grad_alpha ? a.grad_alpha[pix] : 0.f;
      for (int ch = 0; ch < C; ++ch) {
        const float d = a.grad_out[ch * a.plane_stride + pix];
        dpix[ch * kPix + i] = d;
        e -= a.background[ch] * d;
      }
      trans[i] = a.final_T[pix];
      extra[i] = e * trans[i];
      const uint32_t l = a.last[pix];
      last[i] = float(l);
      if (int(l) > max_last) max_last = int(l);
      if (l > 0u) rows_alive[r] = 1u;
    }
  }
  for (int k = max_last; k < a.count; ++k) {
    float* slot = a.slot_grads + uint64_t(a.slots[k]) * stride;
    for (int j = 0; j < stride; ++j) slot[j] = 0.f;
  }
  V lane_x[kChunks];
  for (int c = 0; c < kChunks; ++c) {
    float xs[L];
    for (int l = 0; l < L; ++l) xs[l] = float(a.x0 + c * L + l) + 0.5f;
    lane_x[c] = Isa::Load(xs);
  }
  const V v_max_alpha = Isa::Set1(0.99f), v_min_alpha = Isa::Set1(1.f / 255.f);
  const V v_one = Isa::Set1(1.f), v_zero = Isa::Set1(0.f);
  uint64_t evaluations = 0;

  for (int k = max_last - 1; k >= 0; --k) {
    if (k >= kPrefetch) {
      const uint32_t ahead = a.ranks[k - kPrefetch];
      __builtin_prefetch(a.geo + uint64_t(ahead) * kGeoStride);
      __builtin_prefetch(a.channels + uint64_t(ahead) * C);
    }
    const uint32_t rank = a.ranks[k];
    const float* g = a.geo + uint64_t(rank) * kGeoStride;
    float* slot = a.slot_grads + uint64_t(a.slots[k]) * stride;
    // With d_power = dL/dpower per pixel and power = g2 dx^2 + g3 dx dy + g4 dy^2:
    //   dL/dg2 = sum d_power dx^2, dL/dg3 = sum d_power dx dy, dL/dg4 = sum d_power dy^2,
    //   dL/dmean = -(2 g2 S1 + g3 Y0, g3 S1 + 2 g4 Y0) with S1 = sum d_power dx, Y0 = sum d_power dy,
    //   dL/d(ln opacity) = sum opacity G dL/d(opacity G) = sum d_power.
    // dy is constant along a row, so per pixel only sum d_power, sum d_power dx (per row) and
    // sum d_power dx^2 are accumulated; the dy-weighted sums are formed once per row.
    V acc_dx2 = v_zero, acc_ax = v_zero, acc_ay = v_zero;
    V tot_s0 = v_zero, tot_s1 = v_zero, tot_dy_s0 = v_zero, tot_dy_s1 = v_zero, tot_dy2_s0 = v_zero;
    V acc_ch[kC > 0 ? kC : 1];
    if constexpr (kC > 0) {
      for (int ch = 0; ch < kC; ++ch) acc_ch[ch] = v_zero;
    } else {
      for (int j = 0; j < C * L; ++j) acc_mem[j] = 0.f;
    }
    bool touched = false;
    int r0, r1, px0, px1;
    if (RowRange(g[1], g[6], a.y0, a.h, r0, r1) && RowRange(g[0], g[7], a.x0, a.w, px0, px1)) {
      // With AVX-512 a tile row is one vector: a constant one-trip loop.
      const int c0 = kRow == L ? 0 : px0 / L, c1 = kRow == L ? 0 : px1 / L;
      const V mx = Isa::Set1(g[0]), g8 = Isa::Set1(kLog2e * g[2]), g9 = Isa::Set1(kLog2e * g[3]);
      const V g10 = Isa::Set1(kLog2e * g[4]), log2_opacity = Isa::Set1(g[5]);
      const V two_g2 = Isa::Set1(2.f * g[2]), g3 = Isa::Set1(g[3]);
      const float* col = a.channels + uint64_t(rank) * C;
      const V v_k = Isa::Set1(float(k));
      for (int r = r0; r <= r1; ++r) {
        if (rows_alive[r] == 0u) continue;
        // As in the Forward kernel (the same operations: the same alpha).
        const float dy_pixel = float(a.y0 + r) + 0.5f - g[1];
        const V dy = Isa::Set1(dy_pixel);
        const V g9dy = Isa::Mul(g9, dy);
        const V row_term = Isa::Fmadd(Isa::Mul(g10, dy), dy, log2_opacity);
        const V g3dy = Isa::Mul(g3, dy), two_g4dy = Isa::Set1(2.f * g[4] * dy_pixel);
        V row_s0 = v_zero, row_s1 = v_zero;
        for (int c = c0; c <= c1; ++c) {
          const int offset = r * kRow + c * L;
          const M m0 = Isa::Lt(v_k, Isa::Load(last + offset));
          if (Isa::Bits(m0) == 0u) continue;
          evaluations += L;
          const V dx = Isa::Sub(lane_x[c], mx);
          const V oG = Isa::Exp2(Isa::Fmadd(Isa::Fmadd(g8, dx, g9dy), dx, row_term));
          const V alpha = Isa::Min(v_max_alpha, oG);
          const M m = Isa::And(m0, Isa::Ge(alpha, v_min_alpha));
          // As in the forward kernel, no branch on an empty mask (unpredictable).
          touched = true;
          const V one_minus = Isa::Sub(v_one, alpha);
          const V inv_one_minus = Isa::Div(v_one, one_minus);
          const V t_old = Isa::Load(trans + offset);
          const V t = Isa::Mul(t_old, inv_one_minus);
          const V w = Isa::Zero(m, Isa::Mul(alpha, t));
          // dL/dalpha = T sum_c (colour_c - S_c) dpix_c with S the colour blended behind. Only
          // its projection Q = sum_c dpix_c S_c is needed, and it obeys the same recursion
          // Q <- alpha P + (1 - alpha) Q with P = sum_c dpix_c colour_c: one state per pixel
          // instead of one per channel.
          V P = v_zero;
          for (int ch = 0; ch < C; ++ch) {
            const V d = Isa::Load(dpix + ch * kPix + offset);
            P = Isa::Fmadd(d, Isa::Set1(col[ch]), P);
            if constexpr (kC > 0) {
              acc_ch[ch] = Isa::Fmadd(w, d, acc_ch[ch]);
            } else {
              Isa::Store(acc_mem + ch * L, Isa::Fmadd(w, d, Isa::Load(acc_mem + ch * L)));
            }
          }
          const V q = Isa::Load(behind + offset);
          const V dalpha = Isa::Fmadd(Isa::Sub(P, q), t, Isa::Mul(Isa::Load(extra + offset), inv_one_minus));
          Isa::MaskStore(behind + offset, m, Isa::Fmadd(alpha, P, Isa::Mul(one_minus, q)));
          Isa::MaskStore(trans + offset, m, t);
          // dalpha/dpower = opacity G = alpha where the 0.99 clamp is not active.
          const V d_power = Isa::Zero(Isa::And(m, Isa::Lt(oG, v_max_alpha)), Isa::Mul(oG, dalpha));
          const V dpdx = Isa::Mul(d_power, dx);
          row_s0 = Isa::Add(row_s0, d_power);
          row_s1 = Isa::Add(row_s1, dpdx);
          acc_dx2 = Isa::Fmadd(dpdx, dx, acc_dx2);
          if constexpr (kAbs) {
            // dL/dmean = -d_power (2 g2 dx + g3 dy, g3 dx + 2 g4 dy)
            acc_ax = Isa::Add(acc_ax, Isa::Abs(Isa::Mul(d_power, Isa::Fmadd(two_g2, dx, g3dy))));
            acc_ay = Isa::Add(acc_ay, Isa::Abs(Isa::Mul(d_power, Isa::Fmadd(g3, dx, two_g4dy))));
          }
        }
        tot_s0 = Isa::Add(tot_s0, row_s0);
        tot_s1 = Isa::Add(tot_s1, row_s1);
        tot_dy_s0 = Isa::Fmadd(dy, row_s0, tot_dy_s0);
        tot_dy_s1 = Isa::Fmadd(dy, row_s1, tot_dy_s1);
        tot_dy2_s0 = Isa::Fmadd(Isa::Mul(dy, dy), row_s0, tot_dy2_s0);
      }
    }
    if (!touched) {
      for (int j = 0; j < stride; ++j) slot[j] = 0.f;
      continue;
    }
    const float s1 = Isa::Sum(tot_s1), y0 = Isa::Sum(tot_dy_s0);
    slot[0] = -(2.f * g[2] * s1 + g[3] * y0);
    slot[1] = -(g[3] * s1 + 2.f * g[4] * y0);
    slot[2] = Isa::Sum(acc_dx2);
    slot[3] = Isa::Sum(tot_dy_s1);
    slot[4] = Isa::Sum(tot_dy2_s0);
    slot[5] = Isa::Sum(tot_s0);  // dL/d(ln opacity) = sum opacity G dL/d(opacity G)
    slot[6] = kAbs ? Isa::Sum(acc_ax) : 0.f;
    slot[7] = kAbs ? Isa::Sum(acc_ay) : 0.f;
    if constexpr (kC > 0) {
      for (int ch = 0; ch < kC; ++ch) slot[kSlotHeader + ch] = Isa::Sum(acc_ch[ch]);
    } else {
      for (int ch = 0; ch < C; ++ch) slot[kSlotHeader + ch] = Isa::Sum(Isa::Load(acc_mem + ch * L));
    }
  }
  a.evaluations = evaluations;
}

inline void ForwardDispatch(TileArgs<float>& a) {
  switch (a.num_channels) {
    case 3:
      ForwardTileImpl<3>(a);
      break;
    case 4:
      ForwardTileImpl<4>(a);
      break;
    default:
      ForwardTileImpl<0>(a);
      break;
  }
}

template <bool kAbs>
inline void BackwardDispatchAbs(TileArgs<float>& a) {
  switch (a.num_channels) {
    case 3:
      BackwardTileImpl<3, kAbs>(a);
      break;
    case 4:
      BackwardTileImpl<4, kAbs>(a);
      break;
    default:
      BackwardTileImpl<0, kAbs>(a);
      break;
  }
}

inline void BackwardDispatch(TileArgs<float>& a) {
  if (a.abs_mean2d)
    BackwardDispatchAbs<true>(a);
  else
    BackwardDispatchAbs<false>(a);
}

inline void ActivationsImpl(const float* log_scales, const float* logits, int64_t n, float* scales,
                            float* opacity, float* log_255_opacity) {
  using V = typename Isa::V;
  constexpr int L = Isa::kWidth;
  const V one = Isa::Set1(1.f), log255 = Isa::Set1(5.541263545158426f);
  int64_t i = 0;
  for (; i + L <= n; i += L) {
    const V l = Isa::Load(logits + i);
    const V e = Isa::ExpFull(Isa::Sub(Isa::Set1(0.f), l));
    const V o = Isa::Div(one, Isa::Add(one, e));
    Isa::Store(opacity + i, o);
    // log(255 o) = log 255 - log(1 + exp(-l))
    Isa::Store(log_255_opacity + i, Isa::Sub(log255, Isa::Log(Isa::Add(one, e))));
  }
  for (; i < n; ++i) {
    float l[L] = {}, o[L], t[L];
    l[0] = logits[i];
    const V e = Isa::ExpFull(Isa::Sub(Isa::Set1(0.f), Isa::Load(l)));
    Isa::Store(o, Isa::Div(one, Isa::Add(one, e)));
    Isa::Store(t, Isa::Sub(log255, Isa::Log(Isa::Add(one, e))));
    opacity[i] = o[0];
    log_255_opacity[i] = t[0];
  }
  int64_t j = 0;
  for (; j + L <= 3 * n; j += L) Isa::Store(scales + j, Isa::ExpFull(Isa::Load(log_scales + j)));
  for (; j < 3 * n; ++j) {
    float v[L] = {}, r[L];
    v[0] = log_scales[j];
    Isa::Store(r, Isa::ExpFull(Isa::Load(v)));
    scales[j] = r[0];
  }
}

// m = b1 m + (1 - b1) g, v = b2 v + (1 - b2) g^2, p -= step m / (sqrt(v) / sqrt(1 - b2^t) + eps).
inline void AdamVector(const AdamArgs& a, const float* g, float* p, float* m, float* v) {
  using V = typename Isa::V;
  const V gi = Isa::Load(g);
  const V mi = Isa::Fmadd(Isa::Set1(a.beta1), Isa::Load(m), Isa::Mul(Isa::Set1(1.f - a.beta1), gi));
  const V vi =
      Isa::Fmadd(Isa::Set1(a.beta2), Isa::Load(v), Isa::Mul(Isa::Set1(1.f - a.beta2), Isa::Mul(gi, gi)));
  const V denom = Isa::Fmadd(Isa::Sqrt(vi), Isa::Set1(a.inv_sqrt_bias2), Isa::Set1(a.eps));
  Isa::Store(m, mi);
  Isa::Store(v, vi);
  Isa::Store(p, Isa::Sub(Isa::Load(p), Isa::Div(Isa::Mul(Isa::Set1(a.step_size), mi), denom)));
}

inline void AdamImpl(const AdamArgs& a) {
  constexpr int L = Isa::kWidth;
  int64_t i = 0;
  for (; i + L <= a.n; i += L) AdamVector(a, a.grads + i, a.params + i, a.m + i, a.v + i);
  if (i == a.n) return;
  // The tail through the same vector code, padded (v with ones, so the square root stays
  // away from 0; the padding's results are unused).
  float g[L], p[L], m[L], v[L];
  const int rest = int(a.n - i);
  for (int k = 0; k < L; ++k) {
    const bool in = k < rest;
    g[k] = in ? a.grads[i + k] : 0.f;
    p[k] = in ? a.params[i + k] : 0.f;
    m[k] = in ? a.m[i + k] : 0.f;
    v[k] = in ? a.v[i + k] : 1.f;
  }
  AdamVector(a, g, p, m, v);
  for (int k = 0; k < rest; ++k) {
    a.params[i + k] = p[k];
    a.m[i + k] = m[k];
    a.v[i + k] = v[k];
  }
}

// Rows [y0, y1) of the horizontal pass of a "same" convolution with zero padding:
// out[x] = sum_j k[j] in[x + j - K/2].
inline void BlurRowsHImpl(const float* in, float* out, int W, int y0, int y1, const float* k, int K) {
  using V = typename Isa::V;
  constexpr int L = Isa::kWidth;
  const int r = K / 2;
  for (int y = y0; y < y1; ++y) {
    const float* src = in + int64_t(y) * W;
    float* dst = out + int64_t(y) * W;
    auto scalar = [&](int x) {
      float a = 0.f;
      for (int j = 0; j < K; ++j) {
        const int xs = x + j - r;
        if (xs >= 0 && xs < W) a += k[j] * src[xs];
      }
      dst[x] = a;
    };
    int x = 0;
    for (; x < r && x < W; ++x) scalar(x);
    for (; x + L + r <= W; x += L) {
      V acc = Isa::Mul(Isa::Set1(k[0]), Isa::Load(src + x - r));
      for (int j = 1; j < K; ++j) acc = Isa::Fmadd(Isa::Set1(k[j]), Isa::Load(src + x - r + j), acc);
      Isa::Store(dst + x, acc);
    }
    for (; x < W; ++x) scalar(x);
  }
}

// Rows [y0, y1) of the vertical pass: out[y] = sum_j k[j] in[y + j - K/2] (rows outside = 0).
inline void BlurRowsVImpl(const float* in, float* out, int W, int H, int y0, int y1, const float* k, int K) {
  using V = typename Isa::V;
  constexpr int L = Isa::kWidth;
  const int r = K / 2;
  for (int y = y0; y < y1; ++y) {
    const int j0 = r - y > 0 ? r - y : 0;
    const int j1 = H - y + r < K ? H - y + r : K;
    float* dst = out + int64_t(y) * W;
    int x = 0;
    for (; x + L <= W; x += L) {
      V acc = Isa::Set1(0.f);
      for (int j = j0; j < j1; ++j)
        acc = Isa::Fmadd(Isa::Set1(k[j]), Isa::Load(in + int64_t(y + j - r) * W + x), acc);
      Isa::Store(dst + x, acc);
    }
    for (; x < W; ++x) {
      float a = 0.f;
      for (int j = j0; j < j1; ++j) a += k[j] * in[int64_t(y + j - r) * W + x];
      dst[x] = a;
    }
  }
}
