#include "engine/crack/crack_density.h"

#include <algorithm>
#include <cmath>
#include <fstream>
#include <sstream>

#include "io/atomic_file.h"
#include "io/png_codec.h"

namespace soffit {
namespace {

int64_t FloorDiv(int64_t a, int64_t b) { return a >= 0 ? a / b : -((-a + b - 1) / b); }

// Unique sorted values and, per input, its index among them.
std::vector<int64_t> Unique(const std::vector<int64_t>& v, std::vector<int>* index) {
  std::vector<int64_t> u = v;
  std::sort(u.begin(), u.end());
  u.erase(std::unique(u.begin(), u.end()), u.end());
  index->resize(v.size());
  for (size_t i = 0; i < v.size(); ++i) {
    (*index)[i] = static_cast<int>(std::lower_bound(u.begin(), u.end(), v[i]) - u.begin());
  }
  return u;
}

}  // namespace

int64_t DensityOptions::window_px() const {
  return std::max<int64_t>(1, std::llround(window_mm / mm_per_pixel));
}

Status DensityOptions::Check() const {
  if (!(window_mm > 0) || !(mm_per_pixel > 0)) {
    return Status::Invalid("density: window and mm per pixel must be positive");
  }
  if (!(density_max > 0 && density_max <= 1)) {
    return Status::Invalid("--density-max: must lie in (0, 1]");
  }
  return Status::Ok();
}

void WindowBlocks(int64_t p, const DensityOptions& o, int64_t* b0, int64_t* b1) {
  // Block k's centre is at k b + (b - 1) / 2; in doubled units to stay in integers:
  // 2 k b + b - 1 in [2p - W, 2p + W].
  const int64_t W = o.window_px(), b = o.block_size;
  // Smallest k with 2kb + b - 1 >= 2p - W, and one past the largest with <= 2p + W.
  *b0 = -FloorDiv(-(2 * p - W - b + 1), 2 * b);
  *b1 = FloorDiv(2 * p + W - b + 1, 2 * b) + 1;
}

Status DensityTile(const TiledSummedAreaTable& crack, const TiledSummedAreaTable& valid,
                   const DensityOptions& o, int64_t x0, int64_t y0, int w, int h, float* out) {
  std::vector<int64_t> xa(w), xb(w), ya(h), yb(h);
  for (int i = 0; i < w; ++i) WindowBlocks(x0 + i, o, &xa[i], &xb[i]);
  for (int j = 0; j < h; ++j) WindowBlocks(y0 + j, o, &ya[j], &yb[j]);
  std::vector<int64_t> xs = xa, ys = ya;
  xs.insert(xs.end(), xb.begin(), xb.end());
  ys.insert(ys.end(), yb.begin(), yb.end());
  std::vector<int> xi, yi;
  const std::vector<int64_t> ux = Unique(xs, &xi), uy = Unique(ys, &yi);
  std::vector<double> sc(ux.size() * uy.size()), sv(ux.size() * uy.size());
  SOFFIT_RETURN_IF_ERROR(crack.PrefixSums(ux, uy, sc.data()));
  SOFFIT_RETURN_IF_ERROR(valid.PrefixSums(ux, uy, sv.data()));
  const size_t nx = ux.size();
  for (int j = 0; j < h; ++j) {
    const size_t r0 = static_cast<size_t>(yi[j]) * nx, r1 = static_cast<size_t>(yi[h + j]) * nx;
    for (int i = 0; i < w; ++i) {
      const size_t c0 = xi[i], c1 = xi[w + i];
      const double nc = sc[r1 + c1] - sc[r1 + c0] - sc[r0 + c1] + sc[r0 + c0];
      const double nv = sv[r1 + c1] - sv[r1 + c0] - sv[r0 + c1] + sv[r0 + c0];
      out[static_cast<size_t>(j) * w + i] = nv > 0 ? static_cast<float>(nc / nv) : 0.f;
    }
  }
  return Status::Ok();
}

std::array<uint8_t, 3> Viridis(double t) {
  t = std::clamp(t, 0.0, 1.0);
  static constexpr double c[7][3] = {{0.2777273272234177, 0.005407344544966578, 0.3340998053353061},
                                     {0.1050930431085774, 1.404613529898575, 1.384590162594685},
                                     {-0.3308618287255563, 0.214847559468213, 0.09509516302823659},
                                     {-4.634230498983486, -5.799100973351585, -19.33244095627987},
                                     {6.228269936347081, 14.17993336680509, 56.69055260068105},
                                     {4.776384997670288, -13.74514537774601, -65.35303263337234},
                                     {-5.435455855934631, 4.645852612178535, 26.3124352495832}};
  std::array<uint8_t, 3> rgb;
  for (int k = 0; k < 3; ++k) {
    double v = c[6][k];
    for (int i = 5; i >= 0; --i) v = c[i][k] + t * v;
    rgb[k] = static_cast<uint8_t>(std::clamp(std::lround(v * 255.0), 0l, 255l));
  }
  return rgb;
}

std::array<uint8_t, 4> HeatmapColour(float density, double density_max) {
  if (density < 0) return {0, 0, 0, 0};
  const std::array<uint8_t, 3> c = Viridis(density / density_max);
  return {c[0], c[1], c[2], 255};
}

Status WriteDensityLegend(const std::filesystem::path& svg, const std::filesystem::path& bar_png,
                          const DensityOptions& o) {
  const int bw = 512, bh = 32;
  std::vector<uint8_t> bar(static_cast<size_t>(bw) * bh * 3);
  for (int x = 0; x < bw; ++x) {
    const std::array<uint8_t, 3> c = Viridis(x / (bw - 1.0));
    for (int y = 0; y < bh; ++y) std::copy(c.begin(), c.end(), &bar[(y * bw + x) * 3]);
  }
  PngEncoder png(6);
  std::vector<uint8_t> bytes;
  SOFFIT_RETURN_IF_ERROR(png.Encode(bar.data(), bw, bh, bw * 3, 3, 8, &bytes));
  SOFFIT_RETURN_IF_ERROR(WriteFileAtomically(
      bar_png, std::string_view(reinterpret_cast<const char*>(bytes.data()), bytes.size())));
  const double block_m = o.block_size * o.mm_per_pixel * 1e-3;
  std::ostringstream s;
  s << "<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"560\" height=\"110\" "
       "font-family=\"sans-serif\" font-size=\"12\">\n"
    << "<defs><linearGradient id=\"viridis\">\n";
  for (int i = 0; i <= 16; ++i) {
    const std::array<uint8_t, 3> c = Viridis(i / 16.0);
    char stop[96];
    std::snprintf(stop, sizeof stop, "<stop offset=\"%.4f\" stop-color=\"#%02x%02x%02x\"/>\n",
                  i / 16.0, c[0], c[1], c[2]);
    s << stop;
  }
  s << "</linearGradient></defs>\n"
    << "<text x=\"24\" y=\"16\">Crack density: share of a " << o.window_mm
    << " mm window in crack blocks (" << o.block_size << " px = " << o.block_size * o.mm_per_pixel
    << " mm)</text>\n"
    << "<rect x=\"24\" y=\"26\" width=\"512\" height=\"32\" fill=\"url(#viridis)\"/>\n";
  for (int i = 0; i <= 4; ++i) {
    const double d = o.density_max * i / 4.0;
    const double x = 24 + 512.0 * i / 4.0;
    char tick[256];
    std::snprintf(
        tick, sizeof tick,
        "<line x1=\"%.1f\" y1=\"58\" x2=\"%.1f\" y2=\"64\" stroke=\"black\"/>"
        "<text x=\"%.1f\" y=\"78\" text-anchor=\"middle\">%.1f%%%s</text>"
        "<text x=\"%.1f\" y=\"94\" text-anchor=\"middle\" fill=\"#555\">%.0f /m&#178;</text>\n",
        x, x, x, 100 * d, i == 4 ? "+" : "", x, d / (block_m * block_m));
    s << tick;
  }
  s << "</svg>\n";
  return WriteFileAtomically(svg, s.str());
}

}  // namespace soffit
