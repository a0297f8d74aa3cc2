#include "tools/layer_distance_field.h"

#include <algorithm>
#include <bit>
#include <cmath>
#include <limits>

namespace soffit {
namespace {

// Felzenszwalb & Huttenlocher's 1D squared distance transform of `f` (n samples, stride 1)
// into `out`; `v`, `z` are scratch of n and n + 1.
void SquaredDistance1D(const float* f, int n, float* out, int* v, float* z) {
  constexpr float kInf = std::numeric_limits<float>::infinity();
  int k = 0;
  v[0] = 0;
  z[0] = -kInf;
  z[1] = kInf;
  for (int q = 1; q < n; ++q) {
    if (f[q] == kInf) continue;
    while (true) {
      const int p = v[k];
      if (f[p] == kInf) {  // only possible for the first parabola
        v[k] = q;
        z[k] = -kInf;
        z[k + 1] = kInf;
        break;
      }
      const float s = ((f[q] + float(q) * q) - (f[p] + float(p) * p)) / (2.0f * (q - p));
      if (s <= z[k]) {
        if (k == 0) {
          v[0] = q;
          z[0] = -kInf;
          z[1] = kInf;
          break;
        }
        --k;
        continue;
      }
      ++k;
      v[k] = q;
      z[k] = s;
      z[k + 1] = kInf;
      break;
    }
  }
  if (f[v[0]] == kInf) {
    for (int q = 0; q < n; ++q) out[q] = kInf;
    return;
  }
  k = 0;
  for (int q = 0; q < n; ++q) {
    while (z[k + 1] < q) ++k;
    const float d = float(q - v[k]);
    out[q] = d * d + f[v[k]];
  }
}

}  // namespace

Result<DistanceField> ComputeDistanceField(const ImageReader& reader,
                                           const std::filesystem::path& file,
                                           const LayerPlacement& place, int scale) {
  DistanceField df;
  df.scale = scale;
  const int64_t w = place.width, h = place.height;
  df.cells_x = static_cast<int>((w + scale - 1) / scale) + 2;
  df.cells_y = static_cast<int>((h + scale - 1) / scale) + 2;
  std::vector<float> covered(static_cast<size_t>(df.cells_x) * df.cells_y, 0.0f);
  // Bands of 256 rows (a multiple of every scale): few calls into the ImageCache, which
  // decodes untiled files in bands of that height anyway.
  const int64_t band_rows = std::max(256, scale);
  std::vector<uint8_t> band(static_cast<size_t>(w * band_rows));
  const int a = place.alpha_channel;
  const int shift = std::countr_zero(static_cast<unsigned>(scale));  // scale is a power of 2
  for (int64_t y = 0; y < h; y += band_rows) {
    const int64_t rows = std::min<int64_t>(band_rows, h - y);
    SOFFIT_RETURN_IF_ERROR(
        reader.Read(file, 0, y, w, rows, a, a + 1, SampleType::kUint8, band.data()));
    for (int64_t r = 0; r < rows; ++r) {
      float* cells = &covered[static_cast<size_t>((y + r) / scale + 1) * df.cells_x + 1];
      const uint8_t* px = &band[static_cast<size_t>(r * w)];
      for (int64_t x = 0; x < w; ++x) cells[x >> shift] += px[x] > 127 ? 1.0f : 0.0f;
    }
  }
  constexpr float kInf = std::numeric_limits<float>::infinity();
  const float half_cell = 0.5f * scale * scale;
  std::vector<float> f(covered.size());
  for (size_t i = 0; i < covered.size(); ++i) f[i] = covered[i] >= half_cell ? kInf : 0.0f;
  const int n = std::max(df.cells_x, df.cells_y);
  std::vector<float> line(n), out(n), zs(n + 1);
  std::vector<int> vs(n);
  for (int cx = 0; cx < df.cells_x; ++cx) {
    for (int cy = 0; cy < df.cells_y; ++cy) line[cy] = f[static_cast<size_t>(cy) * df.cells_x + cx];
    SquaredDistance1D(line.data(), df.cells_y, out.data(), vs.data(), zs.data());
    for (int cy = 0; cy < df.cells_y; ++cy) f[static_cast<size_t>(cy) * df.cells_x + cx] = out[cy];
  }
  df.d.resize(f.size());
  for (int cy = 0; cy < df.cells_y; ++cy) {
    float* row = &f[static_cast<size_t>(cy) * df.cells_x];
    SquaredDistance1D(row, df.cells_x, out.data(), vs.data(), zs.data());
    // Cell centres to the nearest outside centre, less half a cell: about the distance from
    // the centre to the alpha border.
    for (int cx = 0; cx < df.cells_x; ++cx) {
      df.d[static_cast<size_t>(cy) * df.cells_x + cx] =
          std::max(0.0f, (std::sqrt(out[cx]) - 0.5f) * scale);
    }
  }
  return df;
}

}  // namespace soffit
