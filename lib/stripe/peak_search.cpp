// Per-column argmax of the [1 2 1]/4 row-smoothed image in one pass over the pixels.
//
// Why this shape: the extractor must look at every pixel once, so this pass sets the speed
// limit. The smoothing is two rounding averages (pavgb), the max one pmaxub and the argmax a
// compare + blend. For 8-bit data the argmax is kept as an 8-bit row offset within blocks of
// at most 255 rows, so all vector lanes stay 8 bits wide; the blocks are merged per column
// afterwards. 8-bit data on x86 runs down strips of 2 vectors of columns (32 with SSE2, 64 with
// AVX2, 128 with AVX-512; one cache line per vector and row with AVX-512), keeping the three
// rows of the smoothing and the running max / argmax in registers: one load per row and vector
// instead of the six loads and two stores of a row-major pass (0.22 instead of 0.39
// instructions per pixel with AVX2). The rounding of the averages only matters for ties, and
// the window iteration recentres on the centroid anyway.
#include <algorithm>
#include <cstdint>
#include <cstring>

#include "stripe/stripe_internal.h"

#if defined(__SSE2__)
#include <immintrin.h>
#endif

// Compiled three times like window_centroid.cpp: the baseline ISA into stripe_detail::base,
// with TRACEMET_STRIPE_AVX2 into stripe_detail::avx2 (32 columns per vector instead of 16) and
// with TRACEMET_STRIPE_AVX512 into stripe_detail::avx512 (64 columns, compares into mask
// registers).
#if defined(TRACEMET_STRIPE_AVX2)
#pragma GCC target("avx2")
#define TRACEMET_STRIPE_ISA_NS avx2
#elif defined(TRACEMET_STRIPE_AVX512)
#pragma GCC target("avx512f,avx512bw,avx512vl,avx512dq")
#define TRACEMET_STRIPE_ISA_NS avx512
#else
#define TRACEMET_STRIPE_ISA_NS base
#endif

namespace tracemet::stripe_detail::TRACEMET_STRIPE_ISA_NS {

namespace {

inline std::uint8_t avg_u8(std::uint8_t a, std::uint8_t b) {
  return static_cast<std::uint8_t>((static_cast<unsigned>(a) + b + 1u) >> 1);
}
inline std::uint16_t avg_u16(std::uint16_t a, std::uint16_t b) {
  return static_cast<std::uint16_t>((static_cast<unsigned>(a) + b + 1u) >> 1);
}

#if defined(__SSE2__)
// One vector of 8-bit lanes; eq_v gives the lane mask that select_v takes (a vector of 0 / -1
// bytes, or an AVX-512 mask register).
#if defined(TRACEMET_STRIPE_AVX512)
using U8v = __m512i;
constexpr int kU8Lanes = 64;
inline U8v load_u8(const std::uint8_t* p) { return _mm512_loadu_si512(p); }
inline void store_u8(std::uint8_t* p, U8v x) { _mm512_storeu_si512(p, x); }
inline U8v avg_v(U8v a, U8v b) { return _mm512_avg_epu8(a, b); }
inline U8v max_v(U8v a, U8v b) { return _mm512_max_epu8(a, b); }
inline __mmask64 eq_v(U8v a, U8v b) { return _mm512_cmpeq_epi8_mask(a, b); }
inline U8v select_v(__mmask64 mask, U8v a, U8v b) { return _mm512_mask_blend_epi8(mask, b, a); }
inline U8v splat_v(std::uint8_t x) { return _mm512_set1_epi8(static_cast<char>(x)); }
inline U8v add_v(U8v a, U8v b) { return _mm512_add_epi8(a, b); }
#elif defined(TRACEMET_STRIPE_AVX2)
using U8v = __m256i;
constexpr int kU8Lanes = 32;
inline U8v load_u8(const std::uint8_t* p) {
  return _mm256_loadu_si256(reinterpret_cast<const __m256i*>(p));
}
inline void store_u8(std::uint8_t* p, U8v x) {
  _mm256_storeu_si256(reinterpret_cast<__m256i*>(p), x);
}
inline U8v avg_v(U8v a, U8v b) { return _mm256_avg_epu8(a, b); }
inline U8v max_v(U8v a, U8v b) { return _mm256_max_epu8(a, b); }
inline U8v eq_v(U8v a, U8v b) { return _mm256_cmpeq_epi8(a, b); }
inline U8v select_v(U8v mask, U8v a, U8v b) { return _mm256_blendv_epi8(b, a, mask); }
inline U8v splat_v(std::uint8_t x) { return _mm256_set1_epi8(static_cast<char>(x)); }
inline U8v add_v(U8v a, U8v b) { return _mm256_add_epi8(a, b); }
#else
using U8v = __m128i;
constexpr int kU8Lanes = 16;
inline U8v load_u8(const std::uint8_t* p) {
  return _mm_loadu_si128(reinterpret_cast<const __m128i*>(p));
}
inline void store_u8(std::uint8_t* p, U8v x) { _mm_storeu_si128(reinterpret_cast<__m128i*>(p), x); }
inline U8v avg_v(U8v a, U8v b) { return _mm_avg_epu8(a, b); }
inline U8v max_v(U8v a, U8v b) { return _mm_max_epu8(a, b); }
inline U8v eq_v(U8v a, U8v b) { return _mm_cmpeq_epi8(a, b); }
inline U8v select_v(U8v mask, U8v a, U8v b) {
  return _mm_or_si128(_mm_and_si128(mask, a), _mm_andnot_si128(mask, b));
}
inline U8v splat_v(std::uint8_t x) { return _mm_set1_epi8(static_cast<char>(x)); }
inline U8v add_v(U8v a, U8v b) { return _mm_add_epi8(a, b); }
#endif

// Max and argmax (row offset from `start`) of the smoothed rows start..end (inclusive, <= 255
// rows) of the K·kU8Lanes columns from u, into m[u..] and ix[u..]. The first maximum wins:
// a row replaces the argmax only if its value is strictly larger (max(t, m) != m).
template <int K>
inline void strip_u8(const PlaneView& im, int u, int start, int end, std::uint8_t* m,
                     std::uint8_t* ix) {
  U8v a[K], b[K], mx[K], id[K];
  for (int k = 0; k < K; ++k) {
    a[k] = load_u8(im.row<std::uint8_t>(start - 1) + u + k * kU8Lanes);
    b[k] = load_u8(im.row<std::uint8_t>(start) + u + k * kU8Lanes);
    mx[k] = splat_v(0);
    id[k] = splat_v(0);
  }
  // Two rows per step, so that the three rows rotate without register copies.
  const std::size_t step = im.step;
  const std::uint8_t* next = im.row<std::uint8_t>(start + 1) + u;
  U8v rr = splat_v(0);
  const U8v one = splat_v(1), two = splat_v(2);
  int r = start;
  for (; r + 1 <= end; r += 2, next += 2 * step, rr = add_v(rr, two)) {
    const U8v rr1 = add_v(rr, one);
    for (int k = 0; k < K; ++k) {
      const U8v c = load_u8(next + k * kU8Lanes);
      const U8v d = load_u8(next + step + k * kU8Lanes);
      const U8v t0 = avg_v(avg_v(a[k], c), b[k]);
      const U8v m0 = max_v(t0, mx[k]);
      const U8v i0 = select_v(eq_v(m0, mx[k]), id[k], rr);
      const U8v t1 = avg_v(avg_v(b[k], d), c);
      mx[k] = max_v(t1, m0);
      id[k] = select_v(eq_v(mx[k], m0), i0, rr1);
      a[k] = c;
      b[k] = d;
    }
  }
  if (r <= end) {
    for (int k = 0; k < K; ++k) {
      const U8v c = load_u8(next + k * kU8Lanes);
      const U8v t = avg_v(avg_v(a[k], c), b[k]);
      const U8v nm = max_v(t, mx[k]);
      id[k] = select_v(eq_v(nm, mx[k]), id[k], rr);
      mx[k] = nm;
    }
  }
  for (int k = 0; k < K; ++k) {
    store_u8(m + u + k * kU8Lanes, mx[k]);
    store_u8(ix + u + k * kU8Lanes, id[k]);
  }
}
#endif

void peaks_u8(const PlaneView& im, std::vector<std::uint16_t>* peaks) {
  const int w = im.cols;
  std::vector<std::uint8_t> gmax(w, 0), bmax(w), bidx(w);
  peaks->assign(w, 1);
  for (int start = 1; start <= im.rows - 2; start += 255) {
    const int end = std::min(im.rows - 2, start + 254);  // inclusive, <= 255 rows
    std::memset(bmax.data(), 0, w);
    std::memset(bidx.data(), 0, w);
    std::uint8_t* __restrict m = bmax.data();
    std::uint8_t* __restrict ix = bidx.data();
#if defined(__SSE2__)
    if (w >= kU8Lanes) {
      // Strips of two vectors, then one overlapping strip for the rest (its columns are
      // computed twice, with the same result).
      int u = 0;
      for (; u + 2 * kU8Lanes <= w; u += 2 * kU8Lanes) strip_u8<2>(im, u, start, end, m, ix);
      if (u < w) {
        if (w - u <= kU8Lanes) {  // one vector is enough (AVX-512: 24 columns left of 2456)
          strip_u8<1>(im, w - kU8Lanes, start, end, m, ix);
        } else if (w >= 2 * kU8Lanes) {
          strip_u8<2>(im, w - 2 * kU8Lanes, start, end, m, ix);
        } else {
          strip_u8<1>(im, 0, start, end, m, ix);
          strip_u8<1>(im, w - kU8Lanes, start, end, m, ix);
        }
      }
    } else  // narrower than one vector: the row-major loops below
#endif
    {
    int r = start;
    // Two rows per pass over the columns: the running max / argmax are loaded and stored once
    // per two rows (the rows are processed in order, so the first maximum still wins). GCC 12
    // vectorises this body; it does not vectorise a four-row one.
    for (; r + 1 <= end; r += 2) {
      const std::uint8_t* __restrict a = im.row<std::uint8_t>(r - 1);
      const std::uint8_t* __restrict b = im.row<std::uint8_t>(r);
      const std::uint8_t* __restrict c = im.row<std::uint8_t>(r + 1);
      const std::uint8_t* __restrict d = im.row<std::uint8_t>(r + 2);
      const auto r0 = static_cast<std::uint8_t>(r - start), r1 = static_cast<std::uint8_t>(r0 + 1);
      for (int u = 0; u < w; ++u) {
        const std::uint8_t t0 = avg_u8(avg_u8(a[u], c[u]), b[u]);
        const std::uint8_t t1 = avg_u8(avg_u8(b[u], d[u]), c[u]);
        std::uint8_t mm = m[u], ii = ix[u];
        const bool g0 = t0 > mm;
        mm = g0 ? t0 : mm;
        ii = g0 ? r0 : ii;
        const bool g1 = t1 > mm;
        m[u] = g1 ? t1 : mm;
        ix[u] = g1 ? r1 : ii;
      }
    }
    for (; r <= end; ++r) {
      const std::uint8_t* __restrict a = im.row<std::uint8_t>(r - 1);
      const std::uint8_t* __restrict b = im.row<std::uint8_t>(r);
      const std::uint8_t* __restrict c = im.row<std::uint8_t>(r + 1);
      const auto rr = static_cast<std::uint8_t>(r - start);
      for (int u = 0; u < w; ++u) {
        const std::uint8_t t = avg_u8(avg_u8(a[u], c[u]), b[u]);
        const std::uint8_t mm = m[u];
        const bool gt = t > mm;
        m[u] = gt ? t : mm;
        ix[u] = gt ? rr : ix[u];
      }
    }
    }
    std::uint16_t* p = peaks->data();
    for (int u = 0; u < w; ++u) {
      if (start == 1 || bmax[u] > gmax[u]) {
        gmax[u] = std::max(gmax[u], bmax[u]);
        p[u] = static_cast<std::uint16_t>(start + bidx[u]);
      }
    }
  }
}

void peaks_u16(const PlaneView& im, std::vector<std::uint16_t>* peaks) {
  const int w = im.cols;
  std::vector<std::uint16_t> mx(w, 0);
  peaks->assign(w, 1);
  std::uint16_t* __restrict m = mx.data();
  std::uint16_t* __restrict ix = peaks->data();
  for (int r = 1; r <= im.rows - 2; ++r) {
    const std::uint16_t* __restrict a = im.row<std::uint16_t>(r - 1);
    const std::uint16_t* __restrict b = im.row<std::uint16_t>(r);
    const std::uint16_t* __restrict c = im.row<std::uint16_t>(r + 1);
    const auto rr = static_cast<std::uint16_t>(r);
    for (int u = 0; u < w; ++u) {
      const std::uint16_t t = avg_u16(avg_u16(a[u], c[u]), b[u]);
      const std::uint16_t mm = m[u];
      const bool gt = t > mm;
      m[u] = gt ? t : mm;
      ix[u] = gt ? rr : ix[u];
    }
  }
}

void peaks_f32(const PlaneView& im, std::vector<std::uint16_t>* peaks) {
  const int w = im.cols;
  std::vector<float> mx(w, 0.0f);
  peaks->assign(w, 1);
  for (int r = 1; r <= im.rows - 2; ++r) {
    const float* a = im.row<float>(r - 1);
    const float* b = im.row<float>(r);
    const float* c = im.row<float>(r + 1);
    for (int u = 0; u < w; ++u) {
      const float t = 0.25f * a[u] + 0.5f * b[u] + 0.25f * c[u];
      if (r == 1 || t > mx[u]) {
        mx[u] = t;
        (*peaks)[u] = static_cast<std::uint16_t>(r);
      }
    }
  }
}

}  // namespace

void find_peak_rows(const PlaneView& image, std::vector<std::uint16_t>* peaks) {
  switch (image.depth) {
    case CV_8U: peaks_u8(image, peaks); break;
    case CV_16U: peaks_u16(image, peaks); break;
    default: peaks_f32(image, peaks); break;
  }
}

}  // namespace tracemet::stripe_detail::TRACEMET_STRIPE_ISA_NS

#if !defined(TRACEMET_STRIPE_AVX2) && !defined(TRACEMET_STRIPE_AVX512)
namespace tracemet::stripe_detail {

void find_peak_rows_reference(const PlaneView& image, std::vector<std::uint16_t>* peaks) {
  peaks->assign(image.cols, 1);
  for (int u = 0; u < image.cols; ++u) {
    double best = -1.0;
    for (int r = 1; r <= image.rows - 2; ++r) {
      double t;
      if (image.depth == CV_32F) {
        t = 0.25 * image.at(r - 1, u) + 0.5 * image.at(r, u) + 0.25 * image.at(r + 1, u);
      } else {
        // Same integer rounding as the vector kernels.
        const auto a = static_cast<unsigned>(image.at(r - 1, u));
        const auto b = static_cast<unsigned>(image.at(r, u));
        const auto c = static_cast<unsigned>(image.at(r + 1, u));
        t = static_cast<double>((((a + c + 1u) >> 1) + b + 1u) >> 1);
      }
      if (t > best) {
        best = t;
        (*peaks)[u] = static_cast<std::uint16_t>(r);
      }
    }
  }
}

}  // namespace tracemet::stripe_detail
#endif
