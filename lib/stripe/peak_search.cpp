// Per-column argmax of the [1 2 1]/4 row-smoothed image in one row-major streaming pass.
//
// Why this shape: the extractor must look at every pixel once, so this pass sets the speed
// limit. It runs over rows (contiguous memory) and keeps a running max and argmax per column,
// which the compiler vectorises (16 columns per SSE2 register for 8-bit data): the smoothing is
// two rounding averages (pavgb), the max one pmaxub and the argmax a compare + blend. For 8-bit
// data the argmax is kept as an 8-bit row offset within blocks of at most 255 rows, so all
// vector lanes stay 8 bits wide; the blocks are merged per column afterwards. The rounding of
// the averages only matters for ties, and the window iteration recentres on the centroid anyway.
#include <algorithm>
#include <cstdint>
#include <cstring>

#include "stripe/stripe_internal.h"

// Compiled twice like window_centroid.cpp: the baseline ISA into stripe_detail::base, and with
// TRACEMET_STRIPE_AVX2 into stripe_detail::avx2 (32 columns per vector instead of 16).
#if defined(TRACEMET_STRIPE_AVX2)
#pragma GCC target("avx2")
#define TRACEMET_STRIPE_ISA_NS avx2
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

#if !defined(TRACEMET_STRIPE_AVX2)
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
