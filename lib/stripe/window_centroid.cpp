// Window-centroid stage (kCentroid, and the initialisation of the other methods).
//
// Per column, starting at the peak row p of the streaming pass:
//   f_k  = Σ_i G_i I_{k+i}                       Gaussian prefilter along v (seed 004 eq 3.26)
//   b    = mean of the raw flank pixels just outside the window
//   m_k  = clamp(h + 1/2 - |k - c_w|, 0, 1)      window of half-width h = k_w · w_eff around c_w
//   S = Σ m_k (f_k - b),  M1 = Σ m_k (f_k - b)(k - c_w),  M2 = Σ m_k (f_k - b)(k - c_w)²
//   c    = c_w + (M1/S) / (1 - κ)                 Newton step onto the fixed point c = c_w
//   w_eff from M2/S - (M1/S)² by inverting the variance of a Gaussian truncated to ±h
// iterated until the Newton step is < 0.03 px and the width has settled (kWidthIterations). At
// the fixed point the window is symmetric about c, so for a symmetric stripe the background and
// the truncation cancel. κ = ∂(c_w + M1/S)/∂c_w is its value for a Gaussian profile, a
// constant (see run_block). The window edges leave a phase-periodic error of ≤ 0.004 px at
// k_w = 3 (edges at 1 % of the peak; ≤ 0.001 px at k_w = 3.5).
//
// Why lanes: a scalar per-column loop over ~10 rows is latency bound (a chain of dependent
// float adds) and gathers one byte per row. Here 16 adjacent columns are processed together in
// one row span that covers all their peaks, with GCC vector types (16 floats = four SSE or two
// AVX2 registers): one contiguous load + convert per row gathers all 16 columns, and every
// filter, sum and update runs on all lanes at once without reassociating any sum (each lane
// keeps its own order), so a lane computes exactly what the 1-lane path computes, and the SSE2
// and AVX2 builds agree bit for bit. Per-lane scalar code is left for the gathers from the
// prefix sums (flank background, flank noise), the truncation table and the rare rejections.
// Columns whose peak is far from the block's median (noise, steep stripes) or whose window
// outgrows the span are redone alone. The span and the first width guess come from the
// previous block (stripes vary slowly along u), so a column's result can differ from the
// 1-lane path by rounding and by the iteration path (a few 0.001 px, see kCentreTolPx).
#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <limits>
#include <type_traits>
#include <vector>

#include "stripe/stripe_internal.h"

#if defined(__SSE2__)
#include <immintrin.h>
#endif

// This file is compiled twice (lib/stripe/CMakeLists.txt): for the build's baseline ISA into
// namespace stripe_detail::base, and with TRACEMET_STRIPE_AVX2 defined into stripe_detail::avx2,
// where the pragma below compiles the functions of this file (not the standard headers above,
// whose inline functions would otherwise be merged across the two objects) for AVX2. The two
// do the same IEEE operations per lane (no FMA contraction), so they give identical results;
// stripe.cpp picks one at run time.
#if defined(TRACEMET_STRIPE_AVX2)
#pragma GCC target("avx2")
#define TRACEMET_STRIPE_ISA_NS avx2
#else
#define TRACEMET_STRIPE_ISA_NS base
#endif

namespace tracemet::stripe_detail::TRACEMET_STRIPE_ISA_NS {

namespace {

constexpr int kLanes = 16;
constexpr int kMaxPeakSpread = 6;       // lanes within ±6 rows of the block's median peak
// Convergence of the window centre: the last Newton step. What it leaves is the error of that
// step, (κ_true - κ)/(1 - κ) · step, ~0.001 px for a 0.03 px step on a Gaussian stripe.
constexpr float kCentreTolPx = 0.03f;
constexpr float kWidthRelTol = 0.05f;   // convergence of the window width
// The window width follows the estimate until it changes by < 5 % or for at most three
// updates (a factor 3 each reaches any accepted width from the first guess), then it is frozen:
// at low SNR the background of the few flank pixels changes with the window size and the width
// with it, so an unfrozen window can cycle forever; a window a few % off k·w_eff does not bias
// the centre, and the reported width is re-estimated in the final window.
constexpr int kWidthIterations = 3;

// ---- lane types: V holds N floats: a struct of native vectors (Fv: 4 floats with SSE2, 8
// with AVX2) for N = 16, a float for N = 1. GCC lowers arithmetic on one 64-byte vector type
// well but scalarises its ?: and int->float conversions where the target has no 64-byte
// registers (16 maxss instead of 4 maxps), hence the struct with inline operators.
#if defined(TRACEMET_STRIPE_AVX2)
typedef float Fv __attribute__((vector_size(32)));
typedef int Iv __attribute__((vector_size(32)));
constexpr int kVecLanes = 8;
#else
typedef float Fv __attribute__((vector_size(16)));
typedef int Iv __attribute__((vector_size(16)));
constexpr int kVecLanes = 4;
#endif
constexpr int kQ = kLanes / kVecLanes;  // native vectors per 16 lanes

// alignas: outside an AVX context GCC gives a 32-byte vector type 16-byte alignment, so the
// std::allocator instantiated from the (non-AVX) standard headers would hand out storage that
// the AVX2 code's aligned loads fault on; an explicit alignment is honoured everywhere.
struct alignas(64) F16 {
  Fv q[kQ];
};
inline F16 operator+(const F16& a, const F16& b) {
  F16 r;
  for (int i = 0; i < kQ; ++i) r.q[i] = a.q[i] + b.q[i];
  return r;
}
inline F16 operator-(const F16& a, const F16& b) {
  F16 r;
  for (int i = 0; i < kQ; ++i) r.q[i] = a.q[i] - b.q[i];
  return r;
}
inline F16 operator*(const F16& a, const F16& b) {
  F16 r;
  for (int i = 0; i < kQ; ++i) r.q[i] = a.q[i] * b.q[i];
  return r;
}
inline F16& operator+=(F16& a, const F16& b) { return a = a + b; }

template <int N>
struct Lanes;
template <>
struct Lanes<1> {
  using V = float;
};
template <>
struct Lanes<kLanes> {
  using V = F16;
};

template <typename V>
inline V splat(float x);
template <>
inline float splat<float>(float x) {
  return x;
}
template <>
inline F16 splat<F16>(float x) {
  F16 r;
  for (int i = 0; i < kQ; ++i) r.q[i] = Fv{} + x;
  return r;
}

// Lane arrays: the per-lane code works on float[N] copies (one vector store / load each way)
// instead of extracting lanes one by one.
template <typename V>
inline void to_lanes(const V& v, float* out) {
  std::memcpy(out, &v, sizeof(V));
}
template <typename V>
inline V from_lanes(const float* in) {
  V v;
  std::memcpy(&v, in, sizeof(V));
  return v;
}
template <typename V>
inline float lane(const V& v, int l) {
  float x;
  std::memcpy(&x, reinterpret_cast<const char*>(&v) + sizeof(float) * l, sizeof(float));
  return x;
}

// Slices: the hot loops run over one native vector (or the single float) at a time across all
// rows, so that their ~10 live values fit the 16 vector registers (a loop over whole 16-lane
// values would spill every operation to the stack).
template <int N>
using Slice = std::conditional_t<N == 1, float, Fv>;
template <int N>
constexpr int kSlices = N == 1 ? 1 : kQ;
inline float& sl(float& v, int) { return v; }
inline const float& sl(const float& v, int) { return v; }
inline Fv& sl(F16& v, int q) { return v.q[q]; }
inline const Fv& sl(const F16& v, int q) { return v.q[q]; }
// GCC does not turn the ?: forms into minps / maxps / andps (NaN and signed-zero rules).
#if defined(TRACEMET_STRIPE_AVX2)
inline Fv smin(Fv a, Fv b) { return reinterpret_cast<Fv>(_mm256_min_ps(a, b)); }
inline Fv smax(Fv a, Fv b) { return reinterpret_cast<Fv>(_mm256_max_ps(a, b)); }
inline Fv sabs(Fv x) {
  return reinterpret_cast<Fv>(_mm256_andnot_ps(_mm256_set1_ps(-0.0f), x));
}
#elif defined(__SSE2__)
inline Fv smin(Fv a, Fv b) { return reinterpret_cast<Fv>(_mm_min_ps(a, b)); }
inline Fv smax(Fv a, Fv b) { return reinterpret_cast<Fv>(_mm_max_ps(a, b)); }
inline Fv sabs(Fv x) { return reinterpret_cast<Fv>(_mm_andnot_ps(_mm_set1_ps(-0.0f), x)); }
#else
inline Fv smin(Fv a, Fv b) { return a < b ? a : b; }
inline Fv smax(Fv a, Fv b) { return a < b ? b : a; }
inline Fv sabs(Fv x) { return x < Fv{} ? -x : x; }
#endif
inline float smin(float a, float b) { return a < b ? a : b; }
inline float smax(float a, float b) { return a < b ? b : a; }
inline float sabs(float x) { return std::fabs(x); }
template <typename S>
inline S sbc(float x) {  // broadcast
  return S{} + x;
}
// Lane masks of a slice: an int vector (-1 / 0) from Fv comparisons, a bool for one lane.
template <int N>
using Mask = std::conditional_t<N == 1, bool, Iv>;
template <int N>
inline Mask<N> mask_all() {
  if constexpr (N == 1) {
    return true;
  } else {
    return Iv{} == Iv{};
  }
}
inline bool mand(bool a, bool b) { return a && b; }
inline bool mor(bool a, bool b) { return a || b; }
inline bool mnot(bool a) { return !a; }
inline int mbits(bool m) { return m ? 1 : 0; }
inline float msel(bool m, float a, float b) { return m ? a : b; }
inline Iv mand(Iv a, Iv b) { return a & b; }
inline Iv mor(Iv a, Iv b) { return a | b; }
inline Iv mnot(Iv a) { return ~a; }
inline int mbits(Iv m) {  // bit i = lane i
#if defined(TRACEMET_STRIPE_AVX2)
  return _mm256_movemask_ps(reinterpret_cast<__m256>(m));
#elif defined(__SSE2__)
  return _mm_movemask_ps(reinterpret_cast<__m128>(m));
#else
  int bits = 0;
  for (int i = 0; i < kVecLanes; ++i) bits |= (m[i] != 0) << i;
  return bits;
#endif
}
inline Fv msel(Iv m, Fv a, Fv b) { return m ? a : b; }
// floor / ceil without libm calls (SSE2 has no roundps); exact for |x| < 2^31.
inline float sfloor(float x) {
  const float t = static_cast<float>(static_cast<int>(x));
  return t > x ? t - 1.0f : t;
}
inline Fv sfloor(Fv x) {
  const Fv t = __builtin_convertvector(__builtin_convertvector(x, Iv), Fv);
  return msel(t > x, t - 1.0f, t);
}
template <typename S>
inline S sceil(S x) {
  return -sfloor(-x);
}

// Symmetric FIR on one slice: out[j] = Σ_{i=-R..R} g[|i|] src[j+i] for j = a..b, with the taps
// already broadcast; R is a template parameter for the usual radii so that the taps unroll.
constexpr int kMaxRadius = 16;  // 2.5σ of the largest prefilter (σ = 5 px)
template <int R, typename S, typename V, typename Out>
inline void fir_rows(const S* g, const V* src, int q, int a, int b, int r, Out&& out) {
  const int rr = R >= 0 ? R : r;
  for (int j = a; j <= b; ++j) {
    const V* p = src + j;
    S acc = g[0] * sl(p[0], q);
    for (int i = 1; i <= rr; ++i) acc += g[i] * (sl(p[-i], q) + sl(p[i], q));
    out(j, acc);
  }
}
template <typename S, typename V, typename Out>
inline void fir(const S* g, const V* src, int q, int a, int b, int r, Out&& out) {
  switch (r) {
    case 0: return fir_rows<0>(g, src, q, a, b, r, out);
    case 1: return fir_rows<1>(g, src, q, a, b, r, out);
    case 2: return fir_rows<2>(g, src, q, a, b, r, out);
    case 3: return fir_rows<3>(g, src, q, a, b, r, out);
    case 4: return fir_rows<4>(g, src, q, a, b, r, out);
    default: return fir_rows<-1>(g, src, q, a, b, r, out);
  }
}

// Pixels u0..u0+N-1 of `row` as floats.
inline float load_row1(const std::uint8_t* row, int u0) { return row[u0]; }
inline float load_row1(const std::uint16_t* row, int u0) { return row[u0]; }
inline float load_row1(const float* row, int u0) { return row[u0]; }
inline F16 load_row16(const float* row, int u0) {
  F16 r;
  std::memcpy(&r, row + u0, sizeof(r));
  return r;
}
#if defined(TRACEMET_STRIPE_AVX2)
inline F16 load_row16(const std::uint8_t* row, int u0) {
  const __m128i x = _mm_loadu_si128(reinterpret_cast<const __m128i*>(row + u0));
  return {{reinterpret_cast<Fv>(_mm256_cvtepi32_ps(_mm256_cvtepu8_epi32(x))),
           reinterpret_cast<Fv>(_mm256_cvtepi32_ps(_mm256_cvtepu8_epi32(_mm_srli_si128(x, 8))))}};
}
inline F16 load_row16(const std::uint16_t* row, int u0) {
  const __m128i a = _mm_loadu_si128(reinterpret_cast<const __m128i*>(row + u0));
  const __m128i b = _mm_loadu_si128(reinterpret_cast<const __m128i*>(row + u0 + 8));
  return {{reinterpret_cast<Fv>(_mm256_cvtepi32_ps(_mm256_cvtepu16_epi32(a))),
           reinterpret_cast<Fv>(_mm256_cvtepi32_ps(_mm256_cvtepu16_epi32(b)))}};
}
#elif defined(__SSE2__)
inline F16 load_row16(const std::uint8_t* row, int u0) {
  const __m128i x = _mm_loadu_si128(reinterpret_cast<const __m128i*>(row + u0));
  const __m128i z = _mm_setzero_si128();
  const __m128i lo = _mm_unpacklo_epi8(x, z), hi = _mm_unpackhi_epi8(x, z);
  return {{reinterpret_cast<Fv>(_mm_cvtepi32_ps(_mm_unpacklo_epi16(lo, z))),
           reinterpret_cast<Fv>(_mm_cvtepi32_ps(_mm_unpackhi_epi16(lo, z))),
           reinterpret_cast<Fv>(_mm_cvtepi32_ps(_mm_unpacklo_epi16(hi, z))),
           reinterpret_cast<Fv>(_mm_cvtepi32_ps(_mm_unpackhi_epi16(hi, z)))}};
}
inline F16 load_row16(const std::uint16_t* row, int u0) {
  const __m128i a = _mm_loadu_si128(reinterpret_cast<const __m128i*>(row + u0));
  const __m128i b = _mm_loadu_si128(reinterpret_cast<const __m128i*>(row + u0 + 8));
  const __m128i z = _mm_setzero_si128();
  return {{reinterpret_cast<Fv>(_mm_cvtepi32_ps(_mm_unpacklo_epi16(a, z))),
           reinterpret_cast<Fv>(_mm_cvtepi32_ps(_mm_unpackhi_epi16(a, z))),
           reinterpret_cast<Fv>(_mm_cvtepi32_ps(_mm_unpacklo_epi16(b, z))),
           reinterpret_cast<Fv>(_mm_cvtepi32_ps(_mm_unpackhi_epi16(b, z)))}};
}
#else
template <typename T>
inline F16 load_row16(const T* row, int u0) {
  F16 r;
  for (int l = 0; l < kLanes; ++l)
    r.q[l / kVecLanes][l % kVecLanes] = static_cast<float>(row[u0 + l]);
  return r;
}
#endif
template <typename T, int N>
inline typename Lanes<N>::V load_row(const T* row, int u0) {
  if constexpr (N == 1) {
    return load_row1(row, u0);
  } else {
    return load_row16(row, u0);
  }
}

inline int floor_int(float x) {
  const int i = static_cast<int>(x);
  return i - (x < static_cast<float>(i));
}
inline int ceil_int(float x) {
  const int i = static_cast<int>(x);
  return i + (x > static_cast<float>(i));
}

// Tables, built once: the inverse of the truncated-Gaussian second moment and erf.
// Given s = h / rms (rms = sqrt of the second moment inside ±h) t_from_s returns t = h / σ.
// With τ(t) = 1 - 2tφ(t)/erf(t/√2) the variance ratio of the truncated Gaussian,
// s(t) = t / sqrt(τ(t)) rises from √3 (t → 0, a flat profile) to t (t → ∞).
class Tables {
 public:
  static const Tables& instance() {
    static const Tables tables;
    return tables;
  }
  [[nodiscard]] float t_from_s(float s) const {
    if (!(s > kSMin)) return kTMin;
    if (s >= kSMax) return s;  // τ = 1 within 1e-20 beyond t = 12
    const float x = (s - kSMin) * kSInvStep;
    const int i = std::min(static_cast<int>(x), kN - 2);
    const float f = x - static_cast<float>(i);
    return t_[i] + f * (t_[i + 1] - t_[i]);
  }
  [[nodiscard]] float erf(float x) const {  // x >= 0; |error| < 2e-6
    if (!(x < kErfMax)) return 1.0f;
    const float y = x * kErfInvStep;
    const int i = static_cast<int>(y);
    const float f = y - static_cast<float>(i);
    return erf_[i] + f * (erf_[i + 1] - erf_[i]);
  }

 private:
  static constexpr int kN = 2048;
  static constexpr float kSMin = 1.7330f;  // s(kTMin) ≈ √3
  static constexpr float kSMax = 12.0f;
  static constexpr float kTMin = 0.1f;
  static constexpr float kSInvStep = (kN - 1) / (kSMax - kSMin);
  static constexpr float kErfMax = 6.0f;
  static constexpr float kErfInvStep = (kN - 1) / kErfMax;

  static double s_of_t(double t) {
    const double phi = std::exp(-0.5 * t * t) / std::sqrt(2.0 * M_PI);
    const double tau = 1.0 - 2.0 * t * phi / std::erf(t / std::sqrt(2.0));
    return t / std::sqrt(tau);
  }
  Tables() : t_(kN), erf_(kN + 1) {
    for (int i = 0; i < kN; ++i) {
      const double s = kSMin + i / static_cast<double>(kSInvStep);
      double lo = kTMin, hi = kSMax;  // s_of_t is increasing
      for (int it = 0; it < 60; ++it) {
        const double mid = 0.5 * (lo + hi);
        (s_of_t(mid) < s ? lo : hi) = mid;
      }
      t_[i] = static_cast<float>(0.5 * (lo + hi));
    }
    for (int i = 0; i <= kN; ++i) erf_[i] = static_cast<float>(std::erf(i / kErfInvStep));
  }
  std::vector<float> t_, erf_;
};

// Per-call scratch (allocated once per frame, never per column).
template <typename V>
struct Workspace {
  std::vector<V> raw, filt, wy, prefix, dprefix;
  void reserve(int rows, int pad) {
    const std::size_t n = static_cast<std::size_t>(rows + 2 * pad + 1);
    if (raw.size() < n) {
      raw.resize(n);
      filt.resize(n);
      wy.resize(n);
      prefix.resize(n);
      dprefix.resize(n);
    }
  }
};

enum LaneState : std::uint8_t { kConverged, kRejected };

// Window centroid for the N columns u0..u0+N-1 in the row span [base, base + J) (relative
// row j = image row base + j). `start` holds each lane's first centre (relative row) and
// `skip` lanes that must not be processed (they are left for the 1-lane pass). Writes out[l].
template <typename T, int N>
void run_block(const PlaneView& im, int u0, int base, int J, const int* start, const bool* skip,
               float we_init, const Context& ctx, Workspace<typename Lanes<N>::V>& ws,
               ColumnEstimate* out) {
  using V = typename Lanes<N>::V;
  const int rp = ctx.prefilter_radius;
  ws.reserve(J, rp);
  V* raw = ws.raw.data();
  V* filt = ws.filt.data();
  V* wy = ws.wy.data() + rp;  // wy[-rp .. J + rp)
  V* prefix = ws.prefix.data();
  const float* G = ctx.prefilter.data();
  const int flank = ctx.flank;
  const int margin = std::max(rp, flank);
  const float kw = ctx.half_widths;
  const float sat = static_cast<float>(ctx.saturation_dn);
  const float we_max = ctx.w_eff_reject;
  const Tables& tables = Tables::instance();
  // Slope κ of the fixed-point map c_w -> c_w + M1/S. For a Gaussian of 1σ w_eff in a window of
  // ±k_w w_eff, κ = 2 h f(h) / S = 2 k_w φ(k_w) / erf(k_w/√2) (0.027 at k_w = 3): a constant,
  // because h = k_w · w_eff by construction. It only sets the Newton step (not the fixed
  // point) and the 1/(1 - κ) of the noise propagation.
  const float inv_den = ctx.inv_one_minus_kappa;
  const float inv_2flank = 1.0f / static_cast<float>(2 * flank);
  const bool shot_noise = ctx.options.noise.dn_per_electron > 0.0;

  // Gather: one contiguous load per row for all lanes (rows outside the image read as 0; the
  // border check keeps every window and flank inside the image). prefix[j] = Σ_{i<j} (raw_i -
  // raw_0) gives each lane's flank sums with four reads (the offset keeps float sums exact to
  // < 0.01 DN for 16-bit data).
  for (int j = 0; j < J; ++j) {
    const int r = base + j;
    raw[j] = (r >= 0 && r < im.rows) ? load_row<T, N>(im.row<T>(r), u0) : V{};
  }
  using S = Slice<N>;
  S gb[kMaxRadius + 1];  // prefilter taps g[0..rp] (symmetric), broadcast once
  for (int i = 0; i <= rp; ++i) gb[i] = sbc<S>(G[rp + i]);
  // dprefix[j] = Σ_{i<j} |raw_{i+1} - raw_i| gives the flank noise estimate the same way.
  V* dprefix = ws.dprefix.data();
  const V ref = raw[0];
  prefix[0] = V{};
  dprefix[0] = V{};
  for (int q = 0; q < kSlices<N>; ++q) {
    const S r0 = sl(ref, q);
    S acc{}, dacc{};
    for (int j = 0; j + 1 < J; ++j) {
      acc += sl(raw[j], q) - r0;
      sl(prefix[j + 1], q) = acc;
      dacc += sabs(sl(raw[j + 1], q) - sl(raw[j], q));
      sl(dprefix[j + 1], q) = dacc;
    }
    sl(prefix[J], q) = acc + (sl(raw[J - 1], q) - r0);
    sl(dprefix[J], q) = dacc;
  }

  int f_lo = J, f_hi = -1;  // rows of filt computed so far (inclusive)
  auto filter_rows = [&](int a, int b) {  // filt[a..b]
    for (int q = 0; q < kSlices<N>; ++q) {
      fir(gb, raw, q, a, b, rp, [&](int j, const S& v) { sl(filt[j], q) = v; });
    }
  };
  auto ensure_filtered = [&](int a, int b) {
    if (f_hi < f_lo) {
      filter_rows(a, b);
      f_lo = a;
      f_hi = b;
      return;
    }
    if (a < f_lo) filter_rows(a, f_lo - 1);
    if (b > f_hi) filter_rows(f_hi + 1, b);
    f_lo = std::min(f_lo, a);
    f_hi = std::max(f_hi, b);
  };

  // Lane state, all in vectors: centre (relative to base), width, active / converged masks and
  // the last evaluated window (centre, half-width, background, flux, the width estimated in
  // it, first and last row). Per-lane scalar code is left for the gathers from the prefix sums
  // and the truncation table, and for the rare rejections.
  using M = Mask<N>;
  constexpr int Q = kSlices<N>;
  V c{}, we{}, lc{}, lh{}, lb{}, ls{}, lw{}, llo{}, lhi{};
  M act[Q], conv[Q];
  {
    float c0[N], w0[N];
    for (int l = 0; l < N; ++l) {
      // Only what a rejected lane reports; a converged lane's fields are all written below.
      out[l].rejection = StripeRejection::kFit;
      out[l].needs_span = skip[l];
      out[l].flank_valid = false;
      c0[l] = static_cast<float>(start[l]);
      w0[l] = we_init;
    }
    c = from_lanes<V>(c0);
    we = from_lanes<V>(w0);
    for (int q = 0; q < Q; ++q) {
      act[q] = mask_all<N>();
      conv[q] = mnot(mask_all<N>());
    }
    for (int l = 0; l < N; ++l) {
      if (!skip[l]) continue;
      if constexpr (N == 1) {
        act[0] = false;
      } else {
        act[l / kVecLanes][l % kVecLanes] = 0;
      }
    }
  }
  // Rejections found by the vector code (bit l = lane l): rare, handled per lane.
  auto reject = [&](int bits, StripeRejection why) {
    for (int l = 0; bits != 0; ++l, bits >>= 1) {
      if (!(bits & 1)) continue;
      if (why == StripeRejection::kNone)  // the span, not the lane, was too short
        out[l].needs_span = true;
      else
        out[l].rejection = why;
    }
  };
  const float a_min = static_cast<float>(std::max(margin, margin - base));
  const float b_max = static_cast<float>(std::min(J - 1 - margin, im.rows - 1 - margin - base));
  const float border_lo = static_cast<float>(margin - base);
  const float border_hi = static_cast<float>(im.rows - 1 - margin - base);

  const int max_it = ctx.options.max_window_iterations;
  float bv[N] = {};  // background of each lane's current window rows [prev_a, prev_b]
  int prev_a[N], prev_b[N];
  for (int l = 0; l < N; ++l) prev_a[l] = prev_b[l] = -1;
  for (int it = 0; it < max_it; ++it) {
    // Window rows [a, b] and the border / span checks, vectorised.
    V va{}, vbr{}, vh{};
    int border_bits = 0, span_bits = 0;
    for (int q = 0; q < Q; ++q) {
      const S h = sbc<S>(kw) * sl(we, q), cq = sl(c, q);
      const S a = sceil(cq - h - 0.5f), b = sfloor(cq + h + 0.5f);
      const M out_of_range = mor(a < sbc<S>(a_min), b > sbc<S>(b_max));
      const M border = mand(act[q], mor(a < sbc<S>(border_lo), b > sbc<S>(border_hi)));
      const M span = mand(mand(act[q], out_of_range), mnot(border));
      act[q] = mand(act[q], mnot(out_of_range));
      border_bits |= mbits(border) << (kVecLanes * q);
      span_bits |= mbits(span) << (kVecLanes * q);
      sl(va, q) = a;
      sl(vbr, q) = b;
      sl(vh, q) = msel(act[q], h, sbc<S>(-1.0f));  // h = -1: empty window
    }
    if (border_bits) reject(border_bits, StripeRejection::kBorder);
    if (span_bits) reject(span_bits, StripeRejection::kNone);

    // Per lane: background from the prefix sums, and the union / common interior of the rows.
    float A[N], B[N], H[N];
    to_lanes(va, A);
    to_lanes(vbr, B);
    to_lanes(vh, H);
    int ulo = J, uhi = -1, ilo = 0, ihi = J;
    for (int l = 0; l < N; ++l) {
      if (H[l] < 0.0f) continue;
      const int a = static_cast<int>(A[l]), b = static_cast<int>(B[l]);
      if (a != prev_a[l] || b != prev_b[l]) {  // same rows, same flanks: keep the background
        const float sb = lane(prefix[a], l) - lane(prefix[a - flank], l) +
                         lane(prefix[b + flank + 1], l) - lane(prefix[b + 1], l);
        bv[l] = sb * inv_2flank + lane(ref, l);
        prev_a[l] = a;
        prev_b[l] = b;
      }
      ulo = std::min(ulo, a);
      uhi = std::max(uhi, b);
      ilo = std::max(ilo, a + 1);
      ihi = std::min(ihi, b - 1);
    }
    if (uhi < ulo) break;
    ensure_filtered(ulo, uhi);
    ilo = std::max(ilo, ulo);
    ihi = std::min(ihi, uhi);
    if (ihi < ilo) {  // no common interior: all rows weighted
      ilo = uhi + 1;
      ihi = uhi;
    }

    const V vb = from_lanes<V>(bv);
    V s0{}, s1{}, s2{};
    for (int q = 0; q < Q; ++q) {
      const S cq = sl(c, q), hq = sl(vh, q) + 0.5f, bq = sl(vb, q);
      S a0{}, a1{}, a2{};
      S y = sbc<S>(static_cast<float>(ulo)) - cq;  // row - centre, stepped by one per row
      const S one_row = sbc<S>(1.0f);
      auto weighted = [&](int j) {
        const S m = smin(smax(hq - sabs(y), S{}), one_row);
        const S g = (sl(filt[j], q) - bq) * m;
        a0 += g;
        a1 += g * y;
        a2 += g * y * y;
        y += one_row;
      };
      for (int j = ulo; j < ilo; ++j) weighted(j);
      for (int j = ilo; j <= ihi; ++j) {  // m = 1 in every lane
        const S g = sl(filt[j], q) - bq;
        a0 += g;
        a1 += g * y;
        a2 += g * y * y;
        y += one_row;
      }
      for (int j = ihi + 1; j <= uhi; ++j) weighted(j);
      sl(s0, q) = a0;
      sl(s1, q) = a1;
      sl(s2, q) = a2;
    }

    // Width from the truncation table (per lane), everything else vectorised.
    float R[N], tt[N];
    for (int q = 0; q < Q; ++q) {
      const S inv_s = sbc<S>(1.0f) / smax(sl(s0, q), sbc<S>(1e-30f));
      const S dc = sl(s1, q) * inv_s;
      const S h = sl(vh, q);
      sl(s1, q) = dc;  // reused: the centroid offset
      const S m2 = smax(sl(s2, q) * inv_s - dc * dc, sbc<S>(1e-30f));
      sl(s2, q) = h * h / m2;  // reused: (h / rms)²
    }
    to_lanes(s2, R);
    for (int l = 0; l < N; ++l) tt[l] = H[l] > 0.0f ? tables.t_from_s(std::sqrt(R[l])) : 1.0f;
    const V vt = from_lanes<V>(tt);
    const bool frozen = it >= kWidthIterations;
    int fit_bits = 0, width_bits = 0, any_active = 0;
    for (int q = 0; q < Q; ++q) {
      const S h = sl(vh, q), S0 = sl(s0, q), w = sl(we, q);
      const M bad = mand(act[q], mnot(S0 > S{}));  // no positive flux (or NaN)
      fit_bits |= mbits(bad) << (kVecLanes * q);
      const M a = mand(act[q], mnot(bad));
      const S step = smin(smax(sl(s1, q) * inv_den, -h), h);
      const S west = h / sl(vt, q);
      // The window follows the estimate damped to a factor 3 per iteration; the width settles
      // (< 5 % change) or is frozen after kWidthIterations updates.
      S wn = smin(smax(west, w * (1.0f / 3.0f)), w * 3.0f);
      M settled = sabs(wn - w) < w * kWidthRelTol;
      if (frozen) {
        wn = w;
        settled = mask_all<N>();
      }
      sl(lc, q) = msel(a, sl(c, q), sl(lc, q));
      sl(lh, q) = msel(a, h, sl(lh, q));
      sl(lb, q) = msel(a, sl(vb, q), sl(lb, q));
      sl(ls, q) = msel(a, S0, sl(ls, q));
      sl(lw, q) = msel(a, west, sl(lw, q));
      sl(llo, q) = msel(a, sl(va, q), sl(llo, q));
      sl(lhi, q) = msel(a, sl(vbr, q), sl(lhi, q));
      sl(c, q) = msel(a, sl(c, q) + step, sl(c, q));
      sl(we, q) = msel(a, wn, w);
      const M too_wide = mand(a, wn > sbc<S>(we_max));
      width_bits |= mbits(too_wide) << (kVecLanes * q);
      const M done = mand(mand(mand(a, mnot(too_wide)), sabs(step) < sbc<S>(kCentreTolPx)),
                          settled);
      conv[q] = mor(conv[q], done);
      act[q] = mand(mand(a, mnot(too_wide)), mnot(done));
      any_active |= mbits(act[q]);
    }
    if (fit_bits) reject(fit_bits, StripeRejection::kFit);
    if (width_bits) reject(width_bits, StripeRejection::kWidth);
    if (!any_active) break;
  }

  // Lanes still active did not converge within max_window_iterations: left at kFit.
  int conv_bits = 0;
  for (int q = 0; q < Q; ++q) conv_bits |= mbits(conv[q]) << (kVecLanes * q);
  LaneState state[N];
  for (int l = 0; l < N; ++l) state[l] = (conv_bits >> l) & 1 ? kConverged : kRejected;
  float lcf[N], lhf[N], lbf[N], lsf[N], lwf[N], llof[N], lhif[N], cf[N];
  to_lanes(lc, lcf);
  to_lanes(lh, lhf);
  to_lanes(lb, lbf);
  to_lanes(ls, lsf);
  to_lanes(lw, lwf);
  to_lanes(llo, llof);
  to_lanes(lhi, lhif);
  to_lanes(c, cf);
  int llo_i[N], lhi_i[N];
  for (int l = 0; l < N; ++l) {
    llo_i[l] = static_cast<int>(llof[l]);
    lhi_i[l] = static_cast<int>(lhif[l]);
  }

  // Noise propagation through window and prefilter for the converged lanes:
  //   a_j = Σ_k G_{k-j} m_k (k - c_w) / (S (1 - κ)),  var = Σ_j a_j² σ_j².
  int ulo = J, uhi = -1;
  float hv[N], inv[N];
  for (int l = 0; l < N; ++l) {
    hv[l] = -1.0f;
    inv[l] = 0.0f;
    if (state[l] != kConverged) continue;
    hv[l] = lhf[l];
    inv[l] = inv_den / lsf[l];
    ulo = std::min(ulo, llo_i[l]);
    uhi = std::max(uhi, lhi_i[l]);
  }
  if (uhi < ulo) return;
  const V vh = from_lanes<V>(hv), vinv = from_lanes<V>(inv), vc = lc, vb = lb;
  V rmax{};  // largest raw value inside each window (saturation)
  V sm2{};   // Σ m_k² (noise of the flux)
  V a2{}, a2s{};
  for (int q = 0; q < kSlices<N>; ++q) {
    const S hq = sl(vh, q) + 0.5f, iq = sl(vinv, q), cq = sl(vc, q), bq = sl(vb, q);
    // a_j below reads wy on [ulo - 2rp, uhi + 2rp]; zero outside the windows (inside the
    // padded buffer because ulo >= margin >= rp and uhi < J - margin).
    for (int j = ulo - 2 * rp; j < ulo; ++j) sl(wy[j], q) = S{};
    for (int j = uhi + 1; j <= uhi + 2 * rp; ++j) sl(wy[j], q) = S{};
    S rm{}, m2s{};
    S y = sbc<S>(static_cast<float>(ulo)) - cq;
    for (int j = ulo; j <= uhi; ++j, y += sbc<S>(1.0f)) {
      const S m = smin(smax(hq - sabs(y), S{}), sbc<S>(1.0f));
      sl(wy[j], q) = m * y * iq;
      rm = smax(rm, smin(m * 1e30f, sbc<S>(1.0f)) * sl(raw[j], q));  // raw where m > 0
      m2s += m * m;
    }
    S aa2{}, aa2s{};
    // G symmetric: a_j = Σ_k G_{k-j} wy_k is the same FIR.
    if (shot_noise) {
      fir(gb, wy, q, ulo - rp, uhi + rp, rp, [&](int j, const S& a) {
        const S aa = a * a;
        aa2 += aa;
        aa2s += aa * smax(sl(raw[j], q) - bq, S{});
      });
    } else {
      fir(gb, wy, q, ulo - rp, uhi + rp, rp, [&](int, const S& a) { aa2 += a * a; });
    }
    sl(rmax, q) = rm;
    sl(sm2, q) = m2s;
    sl(a2, q) = aa2;
    sl(a2s, q) = aa2s;
  }
  float ra2[N], ra2s[N], rm2[N], rmx[N];
  to_lanes(a2, ra2);
  to_lanes(a2s, ra2s);
  to_lanes(sm2, rm2);
  to_lanes(rmax, rmx);

  const double wmin = ctx.options.min_width_px, wmax = ctx.options.max_width_px;
  for (int l = 0; l < N; ++l) {
    if (state[l] != kConverged) continue;
    ColumnEstimate& e = out[l];
    // The width estimated in the last window: the truncation table makes it exact for a
    // Gaussian even where the (frozen) window is not exactly k_w widths.
    const float wl = lwf[l], hl = lhf[l];
    e.v = static_cast<double>(base) + static_cast<double>(cf[l]);
    e.w_eff = wl;
    const float w2 = wl * wl - ctx.added_var;
    e.width_px = w2 > 0.0f ? std::sqrt(w2) : 0.0f;
    e.half_window = hl;
    e.lo = base + llo_i[l];
    e.hi = base + lhi_i[l];
    e.background_dn = lbf[l];
    e.flux_dn = lsf[l];
    e.flux_fraction = tables.erf(hl / (wl * static_cast<float>(M_SQRT2)));
    e.sum_m2 = rm2[l];
    e.sum_a2 = ra2[l];
    e.sum_a2s = ra2s[l];
    e.saturated = rmx[l] >= sat;
    // Σ |Δ| over the pairs inside each flank: rows lo-flank..lo-1 and hi+1..hi+flank.
    const int a = llo_i[l], b = lhi_i[l];
    const float sd = lane(dprefix[a - 1], l) - lane(dprefix[a - flank], l) +
                     lane(dprefix[b + flank], l) - lane(dprefix[b + 1], l);
    e.flank_valid = true;
    e.flank_abs_diff = sd / static_cast<float>(2 * (flank - 1));
    e.rejection = (e.width_px < wmin || e.width_px > wmax) ? StripeRejection::kWidth
                                                           : StripeRejection::kNone;
  }
}

template <typename T>
void run_all(const PlaneView& im, const std::vector<std::uint16_t>& peaks, const Context& ctx,
             std::vector<ColumnEstimate>* out) {
  out->resize(im.cols);  // every column is (re)initialised by run_block
  Workspace<typename Lanes<kLanes>::V> ws16;
  Workspace<float> ws1;
  const int margin = std::max(ctx.prefilter_radius, ctx.flank);
  const float kw = ctx.half_widths;
  // Rows each side of a peak: the window (with 15 % room for width growth), one row of centre
  // drift and the flanks / filter support.
  auto span_for = [&](float h) { return static_cast<int>(std::ceil(1.15f * h)) + 1 + margin; };
  const float we_default =
      std::sqrt(ctx.initial_width_px * ctx.initial_width_px + ctx.added_var);
  const int span_min = span_for(kw * we_default);
  // Large enough for any window that is not rejected for its width.
  const int span_max = static_cast<int>(std::ceil(2.0f * kw * ctx.w_eff_reject)) + 2 + margin;

  int span = span_min;
  float we_init = we_default;
  std::vector<int> redo;
  int u0 = 0;
  for (; u0 + kLanes <= im.cols; u0 += kLanes) {
    const std::uint16_t* p = peaks.data() + u0;
    // Reference row: median of five lanes spread over the block (robust to two outliers).
    int m5[5] = {p[0], p[4], p[8], p[12], p[15]};
    std::sort(m5, m5 + 5);
    const int med = m5[2];
    bool skip[kLanes];
    int pmin = med, pmax = med;
    for (int l = 0; l < kLanes; ++l) {
      skip[l] = std::abs(static_cast<int>(p[l]) - med) > kMaxPeakSpread;
      if (!skip[l]) {
        pmin = std::min(pmin, static_cast<int>(p[l]));
        pmax = std::max(pmax, static_cast<int>(p[l]));
      }
    }
    const int base = pmin - span;
    int start[kLanes];
    for (int l = 0; l < kLanes; ++l) start[l] = static_cast<int>(p[l]) - base;
    ColumnEstimate* e = out->data() + u0;
    run_block<T, kLanes>(im, u0, base, pmax - pmin + 2 * span + 1, start, skip, we_init, ctx,
                         ws16, e);
    // The next block starts from this block's mean width and spans its largest window.
    float hmax = 0.0f, wsum = 0.0f;
    int n = 0;
    for (int l = 0; l < kLanes; ++l) {
      if (e[l].needs_span) redo.push_back(u0 + l);
      if (e[l].rejection == StripeRejection::kNone) {
        hmax = std::max(hmax, e[l].half_window);
        wsum += e[l].w_eff;
        ++n;
      }
    }
    if (n > 0) we_init = wsum / static_cast<float>(n);
    span = std::min(std::max(span_min, span_for(std::max(hmax, kw * we_init))), span_max);
  }
  for (int u = u0; u < im.cols; ++u) redo.push_back(u);
  for (int u : redo) {
    // Alone: first with the frame's usual span, then with the largest one. A window that
    // still does not fit has drifted far from its peak, which only happens on noise.
    const bool skip = false;
    for (int sp : {span, span_max}) {
      const int start = sp;
      run_block<T, 1>(im, u, static_cast<int>(peaks[u]) - sp, 2 * sp + 1, &start, &skip,
                      we_default, ctx, ws1, out->data() + u);
      if (!(*out)[u].needs_span) break;
    }
    if ((*out)[u].needs_span) {
      (*out)[u].needs_span = false;
      (*out)[u].rejection = StripeRejection::kFit;
    }
  }
}

}  // namespace

void window_centroid(const PlaneView& image, const std::vector<std::uint16_t>& peaks,
                     const Context& ctx, std::vector<ColumnEstimate>* out) {
  switch (image.depth) {
    case CV_8U: run_all<std::uint8_t>(image, peaks, ctx, out); break;
    case CV_16U: run_all<std::uint16_t>(image, peaks, ctx, out); break;
    default: run_all<float>(image, peaks, ctx, out); break;
  }
}

}  // namespace tracemet::stripe_detail::TRACEMET_STRIPE_ISA_NS
