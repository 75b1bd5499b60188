// Oriented histogram gradients by rotated frames and banded 16-bit integral images. See
// oriented_gradient.h. Thread-safety: reentrant; every buffer is local to the call.
#include "lib/boundary/oriented_gradient.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <numbers>
#include <string>
#include <vector>

#if defined(__x86_64__) && defined(__GNUC__) && !defined(__clang__)
#include <immintrin.h>
#define HS_OG_X86 1
#endif

namespace hs {

namespace {

// Frame value of a pixel that is missing or outside the image; never a bin (num_bins <= 255).
constexpr uint8_t kMissing = 255;
constexpr int kMaxRadius = 180;      // r (2r + 1) must stay below 2^16
constexpr int kMaxOrientations = 32;
constexpr int kMaxRadii = 8;
// Frame rows per band: the band's integral images (rows + 2 R + 1, ~60 KB) and its slices of
// the accumulators stay in the L2 cache, while the 2 R rows of margin recomputed per band stay
// a small share of the work.
constexpr int kBandRows = 64;

using BinSet = std::array<uint64_t, 4>;  // bit s set = bin value s occurs

inline void SetBit(BinSet& set, int s) { set[s >> 6] |= uint64_t{1} << (s & 63); }
inline bool TestBit(const BinSet& set, int s) { return (set[s >> 6] >> (s & 63)) & 1; }
inline void OrInto(BinSet& dst, const BinSet& src) {
  for (int k = 0; k < 4; ++k) dst[k] |= src[k];
}

// Nearest integer, halves away from zero; used for the shear shifts (any rounding keeps each
// shear a bijection of the integer grid; this one is symmetric in the sign).
inline int RoundToInt(double v) {
  return static_cast<int>(v < 0 ? -std::floor(-v + 0.5) : std::floor(v + 0.5));
}

// Frame rows are evaluated in whole blocks of this many pixels (the compact layout pads each
// row's span up to a multiple), so the vector loops never run a scalar remainder.
constexpr int kRowBlock = 32;

// Where one orientation moves each pixel: depends only on the image size, the angle and the
// padding, so a workspace keeps it across calls. Frame rows are lines parallel to the edge;
// the frame is the rotated image's bounding box grown by `pad` on every side (plus kRowBlock
// columns on the right for the padded spans) so that every box lookup stays inside it.
struct FrameGeometry {
  int image_width = -1;
  int image_height = -1;
  double phi = 0.0;
  int pad = -1;

  int width = 0;
  int height = 0;
  int first_row = 0;  // rows [first_row, last_row) hold pixels
  int last_row = 0;
  std::vector<int> span_lo;          // per row: first column of its moved pixels
  std::vector<int> span_len;         // per row: columns up to its last moved pixel, rounded up
                                     // to a multiple of kRowBlock (0 = empty row)
  std::vector<int> row_offset;       // per row (and one past the end): start in compact layout
  std::vector<int32_t> frame_index;  // per image pixel: v * width + u
  std::vector<int32_t> compact_index;  // per image pixel: its position in the compact layout
};

// Moves every pixel of the (w x h) image by the three-shear rotation by `phi` (|phi| <= pi/2):
// x1 = x + [a y], y1 = y + [b x1], x2 = x1 + [a y1] with a = -tan(phi / 2), b = sin(phi),
// [.] = RoundToInt, about the image centre. In (x right, y down) coordinates this is the
// rotation [[cos, -sin], [sin, cos]](phi), which takes the edge direction (cos theta,
// -sin theta) of theta = phi (or phi + pi) to (+-1, 0): along a frame row.
void BuildGeometry(int w, int h, double phi, int pad, FrameGeometry& g) {
  if (g.image_width == w && g.image_height == h && g.phi == phi && g.pad == pad) return;
  g.image_width = w;
  g.image_height = h;
  g.phi = phi;
  g.pad = pad;
  const int cx = w / 2, cy = h / 2;
  const double a = -std::tan(0.5 * phi), b = std::sin(phi);
  const int reach = w + h + 2;  // |x1|, |y1| stay below this
  std::vector<int> shear_a(2 * reach + 1), shear_b(2 * reach + 1);
  for (int t = -reach; t <= reach; ++t) {
    shear_a[t + reach] = RoundToInt(a * t);
    shear_b[t + reach] = RoundToInt(b * t);
  }
  const size_t n = static_cast<size_t>(w) * h;
  std::vector<int32_t> us(n), vs(n);
  int umin = INT32_MAX, umax = INT32_MIN, vmin = INT32_MAX, vmax = INT32_MIN;
  for (int y = 0; y < h; ++y) {
    const int yy = y - cy;
    const int shift1 = shear_a[yy + reach];
    for (int x = 0; x < w; ++x) {
      const int x1 = x - cx + shift1;
      const int y1 = yy + shear_b[x1 + reach];
      const int x2 = x1 + shear_a[y1 + reach];
      const size_t i = static_cast<size_t>(y) * w + x;
      us[i] = x2;
      vs[i] = y1;
      umin = std::min(umin, x2);
      umax = std::max(umax, x2);
      vmin = std::min(vmin, y1);
      vmax = std::max(vmax, y1);
    }
  }
  g.width = umax - umin + 1 + 2 * pad + kRowBlock;
  g.height = vmax - vmin + 1 + 2 * pad;
  g.first_row = pad;
  g.last_row = pad + (vmax - vmin + 1);
  g.span_lo.assign(g.height, INT32_MAX);
  std::vector<int> span_hi(g.height, INT32_MIN);
  for (size_t i = 0; i < n; ++i) {
    const int u = us[i] - umin + pad, v = vs[i] - vmin + pad;
    us[i] = u;
    vs[i] = v;
    g.span_lo[v] = std::min(g.span_lo[v], u);
    span_hi[v] = std::max(span_hi[v], u);
  }
  g.span_len.assign(g.height, 0);
  g.row_offset.assign(g.height + 1, 0);
  int offset = 0;
  for (int v = 0; v < g.height; ++v) {
    g.row_offset[v] = offset;
    if (span_hi[v] >= g.span_lo[v]) {
      const int len = span_hi[v] - g.span_lo[v] + 1;
      g.span_len[v] = (len + kRowBlock - 1) / kRowBlock * kRowBlock;
      offset += g.span_len[v];
    } else {
      g.span_lo[v] = pad;
    }
  }
  g.row_offset[g.height] = offset;
  g.frame_index.resize(n);
  g.compact_index.resize(n);
  for (size_t i = 0; i < n; ++i) {
    g.frame_index[i] = vs[i] * g.width + us[i];
    g.compact_index[i] = g.row_offset[vs[i]] + us[i] - g.span_lo[vs[i]];
  }
}

// The channel's bins moved into the frame (kMissing where no valid pixel) and, per frame row,
// the bin values that occur in it.
void FillFrame(const cv::Mat& bins, const cv::Mat& valid, const FrameGeometry& g,
               std::vector<uint8_t>& frame_bins, std::vector<BinSet>& row_bins) {
  frame_bins.assign(static_cast<size_t>(g.width) * g.height, kMissing);
  const int w = bins.cols;
  for (int y = 0; y < bins.rows; ++y) {
    const uint8_t* brow = bins.ptr<uint8_t>(y);
    const uint8_t* vrow = valid.empty() ? nullptr : valid.ptr<uint8_t>(y);
    const int32_t* idx = g.frame_index.data() + static_cast<size_t>(y) * w;
    if (vrow == nullptr) {
      for (int x = 0; x < w; ++x) frame_bins[idx[x]] = brow[x];
    } else {
      for (int x = 0; x < w; ++x) frame_bins[idx[x]] = vrow[x] != 0 ? brow[x] : kMissing;
    }
  }
  row_bins.assign(g.height, BinSet{});
  for (int v = g.first_row; v < g.last_row; ++v) {
    // A byte per value first: cheaper than a bit operation per pixel.
    uint8_t seen[256] = {};
    const uint8_t* row = frame_bins.data() + static_cast<size_t>(v) * g.width + g.span_lo[v];
    for (int k = 0; k < g.span_len[v]; ++k) seen[row[k]] = 1;
    for (int s = 0; s < 255; ++s) {
      if (seen[s]) SetBit(row_bins[v], s);
    }
  }
}

// The weight a pixel of frame value s adds to one target bin: `table[s]` (0 for kMissing).
// For the SIMD path the same weights as bytes: table[s] = bytes[s - base] when
// 0 <= s - base <= span (mod 256) and s != kMissing, else 0; or, in count mode, 1 for every
// s != kMissing (the valid-pixel count).
struct BinLookup {
  std::array<uint16_t, 256> table{};
  bool count_mode = false;
  bool simd_ok = false;  // the weights fit the byte form (span < 32, weights < 256)
  uint8_t base = 0;
  uint8_t span = 0;
  alignas(16) uint8_t bytes[32] = {};
};

BinLookup CountLookup() {
  BinLookup lk;
  lk.table.fill(1);
  lk.table[kMissing] = 0;
  lk.count_mode = true;
  lk.simd_ok = true;
  return lk;
}

// Rows [0, rows) of the exclusive integral image of the lookup's weights over the window of
// `cols` frame columns starting at `src` (frame row stride `src_stride`): row j, column k holds
// the sum over the window's first j rows and first k columns, modulo 2^16.
void BuildIntegralScalar(const uint8_t* src, int src_stride, int rows, int cols,
                         const BinLookup& lk, uint16_t* ii, int stride) {
  const uint16_t* table = lk.table.data();
  std::memset(ii, 0, sizeof(uint16_t) * stride);
  for (int j = 1; j < rows; ++j) {
    const uint8_t* s = src + static_cast<ptrdiff_t>(j - 1) * src_stride;
    const uint16_t* prev = ii + static_cast<ptrdiff_t>(j - 1) * stride;
    uint16_t* cur = ii + static_cast<ptrdiff_t>(j) * stride;
    cur[0] = 0;
    uint16_t run = 0;
    for (int k = 0; k < cols; ++k) {
      run = static_cast<uint16_t>(run + table[s[k]]);
      cur[k + 1] = static_cast<uint16_t>(prev[k + 1] + run);
    }
  }
}

#if defined(HS_OG_X86)
// The same with AVX2: 16 weights at a time from byte shuffles, their prefix sums by shifted
// adds within each 128-bit lane plus the carries between lanes and chunks. Integer arithmetic,
// so the result is identical to BuildIntegralScalar's.
template <bool kCountMode>
__attribute__((target("avx2"))) void BuildIntegralAvx2(const uint8_t* src, int src_stride,
                                                       int rows, int cols, const BinLookup& lk,
                                                       uint16_t* ii, int stride) {
  const __m128i missing = _mm_set1_epi8(static_cast<char>(kMissing));
  const __m128i one = _mm_set1_epi8(1);
  const __m128i base = _mm_set1_epi8(static_cast<char>(lk.base));
  const __m128i span = _mm_set1_epi8(static_cast<char>(lk.span));
  const __m128i bit4 = _mm_set1_epi8(16);
  const __m128i t_lo = _mm_load_si128(reinterpret_cast<const __m128i*>(lk.bytes));
  const __m128i t_hi = _mm_load_si128(reinterpret_cast<const __m128i*>(lk.bytes + 16));
  // Within each 128-bit lane: replicate 16-bit element 7 (bytes 14, 15); and element 3 of
  // a lane (bytes 6, 7).
  const __m256i lane_last = _mm256_setr_epi8(14, 15, 14, 15, 14, 15, 14, 15, 14, 15, 14, 15, 14,
                                             15, 14, 15, 14, 15, 14, 15, 14, 15, 14, 15, 14, 15,
                                             14, 15, 14, 15, 14, 15);
  const __m256i quad_last = _mm256_setr_epi8(6, 7, 6, 7, 6, 7, 6, 7, 6, 7, 6, 7, 6, 7, 6, 7, 6,
                                             7, 6, 7, 6, 7, 6, 7, 6, 7, 6, 7, 6, 7, 6, 7);
  const uint16_t* table = lk.table.data();
  std::memset(ii, 0, sizeof(uint16_t) * stride);
  for (int j = 1; j < rows; ++j) {
    const uint8_t* s = src + static_cast<ptrdiff_t>(j - 1) * src_stride;
    const uint16_t* prev = ii + static_cast<ptrdiff_t>(j - 1) * stride;
    uint16_t* cur = ii + static_cast<ptrdiff_t>(j) * stride;
    cur[0] = 0;
    __m256i carry = _mm256_setzero_si256();
    int k = 0;
    for (; k + 16 <= cols; k += 16) {
      const __m128i v = _mm_loadu_si128(reinterpret_cast<const __m128i*>(s + k));
      __m128i w;
      if constexpr (kCountMode) {
        w = _mm_andnot_si128(_mm_cmpeq_epi8(v, missing), one);
      } else {
        const __m128i idx = _mm_sub_epi8(v, base);
        const __m128i in_range = _mm_cmpeq_epi8(_mm_min_epu8(idx, span), idx);
        const __m128i upper = _mm_cmpeq_epi8(_mm_and_si128(idx, bit4), bit4);
        w = _mm_blendv_epi8(_mm_shuffle_epi8(t_lo, idx), _mm_shuffle_epi8(t_hi, idx), upper);
        w = _mm_and_si128(w, in_range);
        w = _mm_andnot_si128(_mm_cmpeq_epi8(v, missing), w);
      }
      __m256i x = _mm256_cvtepu8_epi16(w);
      x = _mm256_add_epi16(x, _mm256_slli_si256(x, 2));
      x = _mm256_add_epi16(x, _mm256_slli_si256(x, 4));
      x = _mm256_add_epi16(x, _mm256_slli_si256(x, 8));
      // Lane 0's total onto every element of lane 1.
      const __m256i low_total =
          _mm256_shuffle_epi8(_mm256_permute2x128_si256(x, x, 0x08), lane_last);
      x = _mm256_add_epi16(_mm256_add_epi16(x, low_total), carry);
      carry = _mm256_shuffle_epi8(_mm256_permute4x64_epi64(x, 0xFF), quad_last);
      const __m256i p = _mm256_loadu_si256(reinterpret_cast<const __m256i*>(prev + k + 1));
      _mm256_storeu_si256(reinterpret_cast<__m256i*>(cur + k + 1), _mm256_add_epi16(p, x));
    }
    uint16_t run = k > 0 ? static_cast<uint16_t>(cur[k] - prev[k]) : 0;
    for (; k < cols; ++k) {
      run = static_cast<uint16_t>(run + table[s[k]]);
      cur[k + 1] = static_cast<uint16_t>(prev[k + 1] + run);
    }
  }
}

bool HasAvx2() {
  static const bool has = __builtin_cpu_supports("avx2");
  return has;
}
#endif

void BuildIntegral(const uint8_t* src, int src_stride, int rows, int cols, const BinLookup& lk,
                   uint16_t* ii, int stride) {
#if defined(HS_OG_X86)
  if (lk.simd_ok && HasAvx2()) {
    if (lk.count_mode) {
      BuildIntegralAvx2<true>(src, src_stride, rows, cols, lk, ii, stride);
    } else {
      BuildIntegralAvx2<false>(src, src_stride, rows, cols, lk, ii, stride);
    }
    return;
  }
#endif
  BuildIntegralScalar(src, src_stride, rows, cols, lk, ii, stride);
}

// Clones for AVX-512 and AVX2 machines. fp-contract=off: those instruction sets have fused
// multiply-add, which would round differently from the baseline clone.
#if defined(HS_OG_X86)
#define HS_OG_MULTIVERSION \
  __attribute__((target_clones("arch=x86-64-v4", "avx2", "default"), optimize("fp-contract=off")))
#else
#define HS_OG_MULTIVERSION
#endif

// The box lookups of one frame row for one radius: a box sum is
// II[bottom][k + r + 1] - II[bottom][k - r] - II[top][k + r + 1] + II[top][k - r]; the
// pointers are at column k - r (_l) and k + r + 1 (_r) of the first pixel, rows a (top) and
// b (bottom) for the half above the line, c and d for the half below.
struct BoxRows {
  const uint16_t* a_l;
  const uint16_t* a_r;
  const uint16_t* b_l;
  const uint16_t* b_r;
  const uint16_t* c_l;
  const uint16_t* c_r;
  const uint16_t* d_l;
  const uint16_t* d_r;
};

// For n consecutive pixels, the chi2 terms of one bin, or of two bins at once (the second's
// integral image `second` elements after the first's): with x = U nl, y = L nu (U, L the
// halves' weighted counts of the bin, nu, nl their valid counts) a bin's term is
// (x - y)^2 / (x + y), and two are added over one division, (d1^2 s2 + d2^2 s1) / (s1 s2), as
// the division is what bounds the loop. A sum is an integer product, so flooring it at 1 only
// turns 0 / 0 into 0. Element-wise only, so every clone gives the same bits.
HS_OG_MULTIVERSION
void AccumulateChi2(BoxRows p, const float* __restrict nu, const float* __restrict nl,
                    float* __restrict acc, int n) {
  for (int i = 0; i < n; ++i) {
    const uint16_t up = static_cast<uint16_t>(p.b_r[i] - p.b_l[i] - p.a_r[i] + p.a_l[i]);
    const uint16_t lo = static_cast<uint16_t>(p.d_r[i] - p.d_l[i] - p.c_r[i] + p.c_l[i]);
    const float x = static_cast<float>(up) * nl[i];
    const float y = static_cast<float>(lo) * nu[i];
    const float sum = std::max(x + y, 1.0f);
    const float diff = x - y;
    acc[i] += diff * diff / sum;
  }
}

HS_OG_MULTIVERSION
void AccumulateChi2Pair(BoxRows p, ptrdiff_t second, const float* __restrict nu,
                        const float* __restrict nl, float* __restrict acc, int n) {
  for (int i = 0; i < n; ++i) {
    const uint16_t up1 = static_cast<uint16_t>(p.b_r[i] - p.b_l[i] - p.a_r[i] + p.a_l[i]);
    const uint16_t lo1 = static_cast<uint16_t>(p.d_r[i] - p.d_l[i] - p.c_r[i] + p.c_l[i]);
    const ptrdiff_t j = i + second;
    const uint16_t up2 = static_cast<uint16_t>(p.b_r[j] - p.b_l[j] - p.a_r[j] + p.a_l[j]);
    const uint16_t lo2 = static_cast<uint16_t>(p.d_r[j] - p.d_l[j] - p.c_r[j] + p.c_l[j]);
    const float x1 = static_cast<float>(up1) * nl[i];
    const float y1 = static_cast<float>(lo1) * nu[i];
    const float x2 = static_cast<float>(up2) * nl[i];
    const float y2 = static_cast<float>(lo2) * nu[i];
    const float s1 = std::max(x1 + y1, 1.0f);
    const float s2 = std::max(x2 + y2, 1.0f);
    const float d1 = x1 - y1;
    const float d2 = x2 - y2;
    acc[i] += (d1 * d1 * s2 + d2 * d2 * s1) / (s1 * s2);
  }
}

// The two halves' valid counts at n consecutive pixels, as floats.
HS_OG_MULTIVERSION
void HalfCounts(BoxRows p, float* __restrict nu, float* __restrict nl, int n) {
  for (int i = 0; i < n; ++i) {
    nu[i] = static_cast<float>(static_cast<uint16_t>(p.b_r[i] - p.b_l[i] - p.a_r[i] + p.a_l[i]));
    nl[i] = static_cast<float>(static_cast<uint16_t>(p.d_r[i] - p.d_l[i] - p.c_r[i] + p.c_l[i]));
  }
}

// In place: acc -> min(1, 0.5 acc / (S nu nl)) where both halves hold at least min_count valid
// pixels, else 0.
HS_OG_MULTIVERSION
void FinishChi2(const float* __restrict nu, const float* __restrict nl, float scale,
                float min_count, float* __restrict acc, int n) {
  for (int i = 0; i < n; ++i) {
    const bool ok = (nu[i] >= min_count) & (nl[i] >= min_count);  // no branch: vectorises
    const float denom = std::max(scale * nu[i] * nl[i], 1.0f);
    const float chi2 = std::min(0.5f * acc[i] / denom, 1.0f);
    acc[i] = ok ? chi2 : 0.0f;
  }
}

// Per target bin b, the lookup of the weight a pixel of bin s adds to b: scaled to sum to
// `scale` over b for each s. Without smoothing it is `scale` for s == b and 0 otherwise; with
// smoothing a Gaussian of `sigma` bins cut at 3 sigma, renormalised within [0, num_bins).
std::vector<BinLookup> BinLookups(int num_bins, double sigma, int scale) {
  std::vector<BinLookup> lookups(num_bins);
  const int reach = (sigma <= 0.0 || num_bins == 1) ? 0 : static_cast<int>(std::ceil(3.0 * sigma));
  if (reach == 0) {
    for (int b = 0; b < num_bins; ++b) lookups[b].table[b] = static_cast<uint16_t>(scale);
  } else {
    std::vector<double> w(num_bins);
    std::vector<int> q(num_bins), order;
    for (int s = 0; s < num_bins; ++s) {
      const int lo = std::max(0, s - reach), hi = std::min(num_bins - 1, s + reach);
      double total = 0.0;
      for (int b = lo; b <= hi; ++b) {
        const double d = (b - s) / sigma;
        w[b] = std::exp(-0.5 * d * d);
        total += w[b];
      }
      // Largest-remainder rounding, so that the integer weights sum to exactly `scale`.
      int assigned = 0;
      order.clear();
      for (int b = lo; b <= hi; ++b) {
        w[b] = w[b] / total * scale;
        q[b] = static_cast<int>(std::floor(w[b]));
        assigned += q[b];
        order.push_back(b);
      }
      std::stable_sort(order.begin(), order.end(),
                       [&](int i, int j) { return (w[i] - q[i]) > (w[j] - q[j]); });
      for (size_t k = 0; assigned < scale; ++k, ++assigned) ++q[order[k % order.size()]];
      for (int b = lo; b <= hi; ++b) lookups[b].table[s] = static_cast<uint16_t>(q[b]);
    }
  }
  for (int b = 0; b < num_bins; ++b) {
    BinLookup& lk = lookups[b];
    const int lo = std::max(0, b - reach), hi = std::min(num_bins - 1, b + reach);
    lk.base = static_cast<uint8_t>(lo);
    lk.span = static_cast<uint8_t>(hi - lo);
    lk.simd_ok = hi - lo < 32;
    for (int s = lo; s <= hi && lk.simd_ok; ++s) {
      if (lk.table[s] > 255) lk.simd_ok = false;
      else lk.bytes[s - lo] = static_cast<uint8_t>(lk.table[s]);
    }
  }
  return lookups;
}

Status CheckChannel(const BinnedChannel& channel) {
  if (channel.bins.empty()) return Status::InvalidArgument("channel.bins: empty image");
  if (channel.bins.type() != CV_8UC1) {
    return Status::InvalidArgument("channel.bins: type must be CV_8UC1, got type " +
                                   std::to_string(channel.bins.type()));
  }
  if (channel.num_bins < 1 || channel.num_bins > 255) {
    return Status::InvalidArgument("channel.num_bins: " + std::to_string(channel.num_bins) +
                                   " is not in [1, 255]");
  }
  if (!channel.valid.empty()) {
    if (channel.valid.type() != CV_8UC1) {
      return Status::InvalidArgument("channel.valid: type must be CV_8UC1, got type " +
                                     std::to_string(channel.valid.type()));
    }
    if (channel.valid.size() != channel.bins.size()) {
      return Status::InvalidArgument(
          "channel.valid: size " + std::to_string(channel.valid.cols) + "x" +
          std::to_string(channel.valid.rows) + " differs from channel.bins' " +
          std::to_string(channel.bins.cols) + "x" + std::to_string(channel.bins.rows));
    }
  }
  if (!std::isfinite(channel.smoothing_sigma_bins) || channel.smoothing_sigma_bins < 0.0) {
    return Status::InvalidArgument("channel.smoothing_sigma_bins: must be finite and >= 0");
  }
  double max_value = 0.0;
  cv::Point where;
  cv::minMaxLoc(channel.bins, nullptr, &max_value, nullptr, &where);
  if (max_value >= channel.num_bins) {
    return Status::InvalidArgument(
        "channel.bins: value " + std::to_string(static_cast<int>(max_value)) + " at (" +
        std::to_string(where.x) + ", " + std::to_string(where.y) +
        ") is not below channel.num_bins = " + std::to_string(channel.num_bins));
  }
  return Status::OK();
}

}  // namespace

Status OrientedGradientOptions::Check() const {
  if (num_orientations < 1 || num_orientations > kMaxOrientations) {
    return Status::InvalidArgument("num_orientations: " + std::to_string(num_orientations) +
                                   " is not in [1, 32]");
  }
  if (radii.empty() || static_cast<int>(radii.size()) > kMaxRadii) {
    return Status::InvalidArgument("radii: need 1 to 8 radii, got " +
                                   std::to_string(radii.size()));
  }
  for (size_t s = 0; s < radii.size(); ++s) {
    if (radii[s] < 1 || radii[s] > kMaxRadius) {
      return Status::InvalidArgument("radii[" + std::to_string(s) + "]: " +
                                     std::to_string(radii[s]) + " is not in [1, 180]");
    }
  }
  if (!(min_valid_fraction > 0.0 && min_valid_fraction <= 1.0)) {
    return Status::InvalidArgument("min_valid_fraction: must be in (0, 1]");
  }
  return Status::OK();
}

double OrientationAngle(int orientation, int num_orientations) {
  return orientation * std::numbers::pi / num_orientations;
}

struct OrientedGradientWorkspace::Buffers {
  std::vector<FrameGeometry> geometry;  // per orientation
  std::vector<uint8_t> frame_bins;
  std::vector<BinSet> row_bins;
  std::vector<BinSet> row_reach;
  std::vector<std::vector<float>> result, nu, nl;
  std::vector<uint16_t> integral;  // two integral images, for a pair of bins
  std::vector<int> present_prefix;
  std::vector<int> band_bins;
};

OrientedGradientWorkspace::OrientedGradientWorkspace() : buffers_(std::make_unique<Buffers>()) {}
OrientedGradientWorkspace::~OrientedGradientWorkspace() = default;
OrientedGradientWorkspace::OrientedGradientWorkspace(OrientedGradientWorkspace&&) noexcept =
    default;
OrientedGradientWorkspace& OrientedGradientWorkspace::operator=(
    OrientedGradientWorkspace&&) noexcept = default;

StatusOr<OrientedGradients> ComputeOrientedGradients(const BinnedChannel& channel,
                                                     const OrientedGradientOptions& options) {
  OrientedGradientWorkspace workspace;
  OrientedGradients out;
  HS_RETURN_IF_ERROR(ComputeOrientedGradients(channel, options, workspace, &out));
  return out;
}

Status ComputeOrientedGradients(const BinnedChannel& channel,
                                const OrientedGradientOptions& options,
                                OrientedGradientWorkspace& workspace, OrientedGradients* out) {
  HS_RETURN_IF_ERROR(options.Check().WithContext("options"));
  HS_RETURN_IF_ERROR(CheckChannel(channel));
  if (out == nullptr) return Status::InvalidArgument("out: null");
  if (!workspace.buffers_) {
    workspace.buffers_ = std::make_unique<OrientedGradientWorkspace::Buffers>();
  }
  OrientedGradientWorkspace::Buffers& buf = *workspace.buffers_;

  const int width = channel.bins.cols, height = channel.bins.rows;
  const int num_bins = channel.num_bins;
  const int num_scales = static_cast<int>(options.radii.size());
  const int max_r = *std::max_element(options.radii.begin(), options.radii.end());
  const int pad = max_r + 1;

  // Weights are multiples of 1/S; S * (largest box area) must stay below 2^16, and S <= 128
  // keeps every weight within a byte for the SIMD path.
  const double sigma = options.smooth_histograms ? channel.smoothing_sigma_bins : 0.0;
  int weight_scale = 1;
  if (sigma > 0.0 && num_bins > 1) {
    const int max_area = max_r * (2 * max_r + 1);
    weight_scale = 128;
    while (weight_scale > 1 && weight_scale * max_area > 65535) weight_scale /= 2;
  }
  const std::vector<BinLookup> lookups = BinLookups(num_bins, sigma, weight_scale);
  const BinLookup count_lookup = CountLookup();
  // reach_of[s]: the target bins a pixel of value s adds weight to.
  std::vector<BinSet> reach_of(256, BinSet{});
  for (int b = 0; b < num_bins; ++b) {
    for (int s = 0; s < num_bins; ++s) {
      if (lookups[b].table[s] != 0) SetBit(reach_of[s], b);
    }
  }

  out->radii = options.radii;
  out->num_orientations = options.num_orientations;
  out->responses.resize(num_scales);
  for (auto& scale : out->responses) scale.resize(options.num_orientations);

  buf.geometry.resize(options.num_orientations);
  buf.result.resize(num_scales);
  buf.nu.resize(num_scales);
  buf.nl.resize(num_scales);
  std::vector<int>& present_prefix = buf.present_prefix;
  std::vector<int>& band_bins = buf.band_bins;

  for (int o = 0; o < options.num_orientations; ++o) {
    const double theta = OrientationAngle(o, options.num_orientations);
    const double phi = theta <= 0.5 * std::numbers::pi ? theta : theta - std::numbers::pi;
    FrameGeometry& g = buf.geometry[o];
    BuildGeometry(width, height, phi, pad, g);
    FillFrame(channel.bins, channel.valid, g, buf.frame_bins, buf.row_bins);
    const int compact_size = g.row_offset[g.height];
    for (int s = 0; s < num_scales; ++s) buf.result[s].assign(compact_size, 0.0f);

    // Target bins each frame row reaches (its own values spread by the smoothing).
    buf.row_reach.assign(g.height, BinSet{});
    for (int v = g.first_row; v < g.last_row; ++v) {
      for (int word = 0; word < 4; ++word) {
        uint64_t bits = buf.row_bins[v][word];
        while (bits != 0) {
          const int s = word * 64 + __builtin_ctzll(bits);
          bits &= bits - 1;
          OrInto(buf.row_reach[v], reach_of[s]);
        }
      }
    }

    for (int v0 = g.first_row; v0 < g.last_row; v0 += kBandRows) {
      const int v1 = std::min(v0 + kBandRows, g.last_row);
      int lo = INT32_MAX, hi = INT32_MIN;
      for (int v = v0; v < v1; ++v) {
        if (g.span_len[v] == 0) continue;
        lo = std::min(lo, g.span_lo[v]);
        hi = std::max(hi, g.span_lo[v] + g.span_len[v] - 1);
      }
      if (hi < lo) continue;
      // Integral rows cover frame rows [base, base + ii_rows - 1), columns [c0, c0 + cols).
      const int base = v0 - max_r;
      const int ii_rows = (v1 - v0) + 2 * max_r + 1;
      const int c0 = lo - max_r;
      const int cols = hi + max_r + 1 - c0;
      const int stride = cols + 1;
      const ptrdiff_t ii_size = static_cast<ptrdiff_t>(ii_rows) * stride;
      buf.integral.resize(2 * ii_size);
      uint16_t* const ii = buf.integral.data();
      const uint8_t* src = buf.frame_bins.data() + static_cast<size_t>(base) * g.width + c0;
      const int band_begin = g.row_offset[v0];
      const int band_size = g.row_offset[v1] - band_begin;

      // Row v's boxes for radius r: above the line integral rows v - r and v, below v + 1 and
      // v + r + 1 (frame rows, relative to base); columns k - r and k + r + 1.
      auto box_rows = [&](int v, int r) {
        auto at = [&](int frame_row, int frame_col) {
          return ii + static_cast<ptrdiff_t>(frame_row - base) * stride + (frame_col - c0);
        };
        const int u = g.span_lo[v];
        return BoxRows{at(v - r, u - r),     at(v - r, u + r + 1),     at(v, u - r),
                       at(v, u + r + 1),     at(v + 1, u - r),         at(v + 1, u + r + 1),
                       at(v + r + 1, u - r), at(v + r + 1, u + r + 1)};
      };

      BuildIntegral(src, g.width, ii_rows, cols, count_lookup, ii, stride);
      for (int s = 0; s < num_scales; ++s) {
        const int r = options.radii[s];
        buf.nu[s].resize(band_size);
        buf.nl[s].resize(band_size);
        for (int v = v0; v < v1; ++v) {
          if (g.span_len[v] == 0) continue;
          const int k = g.row_offset[v] - band_begin;
          HalfCounts(box_rows(v, r), buf.nu[s].data() + k, buf.nl[s].data() + k,
                     g.span_len[v]);
        }
      }

      // The bins reaching this band (frame rows base .. base + ii_rows - 2), two at a time.
      BinSet band_reach{};
      for (int v = base; v < base + ii_rows - 1; ++v) OrInto(band_reach, buf.row_reach[v]);
      band_bins.clear();
      for (int b = 0; b < num_bins; ++b) {
        if (TestBit(band_reach, b)) band_bins.push_back(b);
      }
      present_prefix.resize(ii_rows);
      for (size_t first = 0; first < band_bins.size(); first += 2) {
        const bool pair = first + 1 < band_bins.size();
        const int b1 = band_bins[first];
        const int b2 = pair ? band_bins[first + 1] : b1;
        // present_prefix[j]: frame rows in [base, base + j) that b1 or b2 reaches.
        present_prefix[0] = 0;
        for (int j = 1; j < ii_rows; ++j) {
          const BinSet& reach = buf.row_reach[base + j - 1];
          present_prefix[j] =
              present_prefix[j - 1] + ((TestBit(reach, b1) || TestBit(reach, b2)) ? 1 : 0);
        }
        BuildIntegral(src, g.width, ii_rows, cols, lookups[b1], ii, stride);
        if (pair) BuildIntegral(src, g.width, ii_rows, cols, lookups[b2], ii + ii_size, stride);
        for (int s = 0; s < num_scales; ++s) {
          const int r = options.radii[s];
          float* acc = buf.result[s].data() + band_begin;
          for (int v = v0; v < v1; ++v) {
            if (g.span_len[v] == 0) continue;
            // Rows v - r .. v + r all lack both bins: every term of this row is 0.
            if (present_prefix[v + r + 1 - base] == present_prefix[v - r - base]) continue;
            const int k = g.row_offset[v] - band_begin;
            if (pair) {
              AccumulateChi2Pair(box_rows(v, r), ii_size, buf.nu[s].data() + k,
                                 buf.nl[s].data() + k, acc + k, g.span_len[v]);
            } else {
              AccumulateChi2(box_rows(v, r), buf.nu[s].data() + k, buf.nl[s].data() + k,
                             acc + k, g.span_len[v]);
            }
          }
        }
      }

      for (int s = 0; s < num_scales; ++s) {
        const int r = options.radii[s];
        const float min_count = static_cast<float>(
            std::max(1.0, std::ceil(options.min_valid_fraction * r * (2 * r + 1) - 1e-9)));
        FinishChi2(buf.nu[s].data(), buf.nl[s].data(), static_cast<float>(weight_scale),
                   min_count, buf.result[s].data() + band_begin, band_size);
      }
    }

    for (int s = 0; s < num_scales; ++s) {
      cv::Mat& response = out->responses[s][o];
      response.create(height, width, CV_32FC1);
      const float* res = buf.result[s].data();
      for (int y = 0; y < height; ++y) {
        float* row = response.ptr<float>(y);
        const int32_t* idx = g.compact_index.data() + static_cast<size_t>(y) * width;
        for (int x = 0; x < width; ++x) row[x] = res[idx[x]];
      }
    }
  }
  return Status::OK();
}

StatusOr<OrientationMax> MaxOverOrientations(const std::vector<cv::Mat>& per_orientation) {
  if (per_orientation.empty()) {
    return Status::InvalidArgument("per_orientation: empty list");
  }
  if (per_orientation.size() > 255) {
    return Status::InvalidArgument("per_orientation: more than 255 images");
  }
  const cv::Size size = per_orientation[0].size();
  for (size_t o = 0; o < per_orientation.size(); ++o) {
    const cv::Mat& m = per_orientation[o];
    if (m.empty() || m.type() != CV_32FC1) {
      return Status::InvalidArgument("per_orientation[" + std::to_string(o) +
                                     "]: must be a non-empty CV_32FC1 image");
    }
    if (m.size() != size) {
      return Status::InvalidArgument("per_orientation[" + std::to_string(o) +
                                     "]: size differs from per_orientation[0]'s");
    }
  }
  OrientationMax out;
  out.value = per_orientation[0].clone();
  out.orientation = cv::Mat::zeros(size, CV_8UC1);
  for (size_t o = 1; o < per_orientation.size(); ++o) {
    for (int y = 0; y < size.height; ++y) {
      const float* src = per_orientation[o].ptr<float>(y);
      float* best = out.value.ptr<float>(y);
      uint8_t* arg = out.orientation.ptr<uint8_t>(y);
      for (int x = 0; x < size.width; ++x) {
        if (src[x] > best[x]) {
          best[x] = src[x];
          arg[x] = static_cast<uint8_t>(o);
        }
      }
    }
  }
  return out;
}

}  // namespace hs
