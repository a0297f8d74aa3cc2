#include "tiles/downsample.h"

#include <algorithm>
#include <cstring>
#include <type_traits>
#include <vector>

namespace soffit {
namespace {

// Accumulator wide enough for four samples times four alphas.
template <typename T>
using Wide = std::conditional_t<std::is_same_v<T, uint8_t>, uint32_t, uint64_t>;

template <typename T, int C, bool kAlpha>
inline void Combine(const T* a0, const T* a1, const T* b0, const T* b1, T* out) {
  if constexpr (std::is_floating_point_v<T>) {
    if constexpr (kAlpha) {
      constexpr int kA = C - 1;
      const double w0 = std::max<double>(a0[kA], 0.0), w1 = std::max<double>(a1[kA], 0.0);
      const double w2 = std::max<double>(b0[kA], 0.0), w3 = std::max<double>(b1[kA], 0.0);
      const double wsum = (w0 + w1) + (w2 + w3);
      for (int c = 0; c < kA; ++c) {
        const double s = (a0[c] * w0 + a1[c] * w1) + (b0[c] * w2 + b1[c] * w3);
        out[c] = wsum > 0 ? static_cast<T>(s / wsum) : T{0};
      }
      out[kA] = ((a0[kA] + a1[kA]) + (b0[kA] + b1[kA])) * 0.25f;
    } else {
      for (int c = 0; c < C; ++c) out[c] = ((a0[c] + a1[c]) + (b0[c] + b1[c])) * 0.25f;
    }
  } else {
    using W = Wide<T>;
    if constexpr (kAlpha) {
      constexpr int kA = C - 1;
      const W w0 = a0[kA], w1 = a1[kA], w2 = b0[kA], w3 = b1[kA];
      const W wsum = w0 + w1 + w2 + w3;
      for (int c = 0; c < kA; ++c) {
        const W s = a0[c] * w0 + a1[c] * w1 + b0[c] * w2 + b1[c] * w3;
        out[c] = wsum != 0 ? static_cast<T>((2 * s + wsum) / (2 * wsum)) : T{0};
      }
      out[kA] = static_cast<T>((wsum + 2) >> 2);
    } else {
      for (int c = 0; c < C; ++c) {
        out[c] = static_cast<T>((W{a0[c]} + a1[c] + b0[c] + b1[c] + 2) >> 2);
      }
    }
  }
}

template <typename T, int C, bool kAlpha>
void Kernel(const DownsampleQuad& q, int ts, std::byte* dst, int row_begin, int row_end) {
  const int64_t stride = int64_t{ts} * C;  // samples per tile row
  const int64_t out_w = (q.src_width + 1) / 2;
  const int64_t out_h = (q.src_height + 1) / 2;
  const int half = ts / 2;
  for (int y = row_begin; y < row_end; ++y) {
    T* out = reinterpret_cast<T*>(dst) + y * stride;
    if (y >= out_h) {
      std::memset(out, 0, static_cast<size_t>(stride) * sizeof(T));
      continue;
    }
    // Both source rows lie in one tile row: 2y is even and ts is even.
    const int64_t sy0 = 2 * int64_t{y};
    const int64_t sy1 = std::min<int64_t>(sy0 + 1, q.src_height - 1);
    const int tile_row = static_cast<int>(sy0 / ts);
    const int64_t ly0 = sy0 - int64_t{tile_row} * ts;
    const int64_t ly1 = sy1 - int64_t{tile_row} * ts;
    for (int tile_col = 0; tile_col < 2; ++tile_col) {
      const int64_t x_begin = int64_t{tile_col} * half;
      const int64_t x_end = std::min<int64_t>(x_begin + half, out_w);
      if (x_begin >= x_end) break;
      const T* tile = reinterpret_cast<const T*>(q.src[tile_row][tile_col]);
      const T* top = tile + ly0 * stride;
      const T* bottom = tile + ly1 * stride;
      const int64_t col_origin = int64_t{tile_col} * ts;
      int64_t x = x_begin;
      if constexpr (std::is_integral_v<T> && !kAlpha) {
        // Where both source columns are inside the level (all but an odd level's last pixel),
        // in loops the compiler vectorises: vertical sums, then each sum plus the one a pixel
        // to its right, rounded (the same (a + b + c + d + 2) >> 2 as Combine), of which every
        // other pixel is an output pixel.
        const int64_t fast_end = std::min<int64_t>(x_end, q.src_width / 2);
        if (x < fast_end) {
          // Four 8-bit samples sum below 2^16: 16-bit lanes, twice as many per vector.
          using W = std::conditional_t<std::is_same_v<T, uint8_t>, uint16_t, uint32_t>;
          static thread_local std::vector<W> sums;
          static thread_local std::vector<T> pairs;
          const int64_t pixels = fast_end - x;
          const int64_t n = 2 * pixels * C;
          if (static_cast<int64_t>(sums.size()) < n) {
            sums.resize(static_cast<size_t>(n));
            pairs.resize(static_cast<size_t>(n));
          }
          const T* t = top + (2 * x - col_origin) * C;
          const T* b = bottom + (2 * x - col_origin) * C;
          W* v = sums.data();
          T* h = pairs.data();
          for (int64_t j = 0; j < n; ++j) v[j] = static_cast<W>(t[j] + b[j]);
          for (int64_t j = 0; j < n - C; ++j) {
            h[j] = static_cast<T>(static_cast<W>(v[j] + v[j + C] + 2) >> 2);
          }
          T* o = out + x * C;
          int64_t p = 0;
          if constexpr (sizeof(T) * C == 3) {
            // RGB: four bytes a pixel, the fourth overwritten by the next pixel.
            for (; p + 1 < pixels; ++p) std::memcpy(o + p * C, h + 2 * p * C, 4);
          }
          for (; p < pixels; ++p) std::memcpy(o + p * C, h + 2 * p * C, sizeof(T) * C);
          x = fast_end;
        }
      }
      for (; x < x_end; ++x) {
        const int64_t sx0 = 2 * x;
        const int64_t sx1 = std::min<int64_t>(sx0 + 1, q.src_width - 1);
        const int64_t l0 = (sx0 - col_origin) * C;
        const int64_t l1 = (sx1 - col_origin) * C;
        Combine<T, C, kAlpha>(top + l0, top + l1, bottom + l0, bottom + l1, out + x * C);
      }
    }
    if (out_w < ts) {
      std::memset(out + out_w * C, 0, static_cast<size_t>((ts - out_w) * C) * sizeof(T));
    }
  }
}

template <typename T>
void ForChannels(const DownsampleQuad& q, const DownsampleFormat& f, std::byte* dst, int r0,
                 int r1) {
  const bool alpha = f.alpha && (f.channels == 2 || f.channels == 4);
  switch (f.channels) {
    case 1:
      return Kernel<T, 1, false>(q, f.tile_size, dst, r0, r1);
    case 2:
      return alpha ? Kernel<T, 2, true>(q, f.tile_size, dst, r0, r1)
                   : Kernel<T, 2, false>(q, f.tile_size, dst, r0, r1);
    case 3:
      return Kernel<T, 3, false>(q, f.tile_size, dst, r0, r1);
    default:
      return alpha ? Kernel<T, 4, true>(q, f.tile_size, dst, r0, r1)
                   : Kernel<T, 4, false>(q, f.tile_size, dst, r0, r1);
  }
}

}  // namespace

void Downsample2x2(const DownsampleQuad& quad, const DownsampleFormat& format, std::byte* dst,
                   int row_begin, int row_end) {
  switch (format.sample) {
    case SampleType::kUint8:
      return ForChannels<uint8_t>(quad, format, dst, row_begin, row_end);
    case SampleType::kUint16:
      return ForChannels<uint16_t>(quad, format, dst, row_begin, row_end);
    case SampleType::kFloat32:
      return ForChannels<float>(quad, format, dst, row_begin, row_end);
  }
}

}  // namespace soffit
