#include "tools/layer_distance_field.h"

#include <algorithm>
#include <bit>
#include <cmath>
#include <cstring>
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

DistanceFieldBuilder::DistanceFieldBuilder(int64_t width, int64_t height, int scale)
    : width_(width), shift_(std::countr_zero(static_cast<unsigned>(scale))) {
  df_.scale = scale;
  df_.cells_x = static_cast<int>((width + scale - 1) / scale) + 2;
  df_.cells_y = static_cast<int>((height + scale - 1) / scale) + 2;
  covered_.assign(static_cast<size_t>(df_.cells_x) * df_.cells_y, 0.0f);
}

void DistanceFieldBuilder::AddRow(int64_t y, const uint8_t* valid) {
  float* cells = &covered_[static_cast<size_t>((y >> shift_) + 1) * df_.cells_x + 1];
  // A cell's pixels counted first, then added once: adding each pixel into its cell made every
  // addition wait for the one before it (a store, then a load of the same float).
  const int64_t per_cell = int64_t{1} << shift_;
  int64_t x = 0;
  if (per_cell == 4) {
    // Eight cells at a time: a cell's four 0/1 bytes as one 32-bit lane, summed by one
    // multiplication (into its top byte), then added to the cells as floats: the same counts
    // and additions as the loop below.
    using U8 = uint32_t __attribute__((vector_size(32)));
    using F8 = float __attribute__((vector_size(32)));
    for (; x + 32 <= width_; x += 32) {
      U8 w;
      std::memcpy(&w, valid + x, sizeof(w));
      const U8 n = (w * 0x01010101u) >> 24;
      F8 c;
      std::memcpy(&c, cells + (x >> 2), sizeof(c));
      c += __builtin_convertvector(n, F8);
      std::memcpy(cells + (x >> 2), &c, sizeof(c));
    }
  }
  for (; x + per_cell <= width_; x += per_cell) {
    int n = 0;
    for (int64_t i = 0; i < per_cell; ++i) n += valid[x + i];
    cells[x >> shift_] += static_cast<float>(n);
  }
  for (; x < width_; ++x) cells[x >> shift_] += static_cast<float>(valid[x]);
}

DistanceField DistanceFieldBuilder::Finish() {
  DistanceField df = std::move(df_);
  const int scale = df.scale;
  constexpr float kInf = std::numeric_limits<float>::infinity();
  const float half_cell = 0.5f * scale * scale;
  std::vector<float>& f = covered_;
  for (float& v : f) v = v >= half_cell ? kInf : 0.0f;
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
  std::vector<float>().swap(covered_);
  return df;
}

Result<DistanceField> ComputeDistanceField(const ImageReader& reader,
                                           const std::filesystem::path& file,
                                           const LayerPlacement& place, int scale) {
  const int64_t w = place.width, h = place.height;
  DistanceFieldBuilder builder(w, h, scale);
  // Bands of 256 rows: few calls into the ImageCache, which decodes untiled files in bands of
  // that height anyway.
  const int64_t band_rows = 256;
  std::vector<uint8_t> band(static_cast<size_t>(w * band_rows));
  const int a = place.alpha_channel;
  for (int64_t y = 0; y < h; y += band_rows) {
    const int64_t rows = std::min<int64_t>(band_rows, h - y);
    SOFFIT_RETURN_IF_ERROR(
        reader.Read(file, 0, y, w, rows, a, a + 1, SampleType::kUint8, band.data()));
    for (int64_t r = 0; r < rows; ++r) {
      uint8_t* px = &band[static_cast<size_t>(r * w)];
      for (int64_t x = 0; x < w; ++x) px[x] = px[x] > 127 ? 1 : 0;
      builder.AddRow(y + r, px);
    }
  }
  return builder.Finish();
}

}  // namespace soffit
