#include "engine/crack/crack_planes.h"

#include <algorithm>
#include <cmath>

#include "engine/check.h"

namespace soffit {
namespace {

inline int Clamp(int i, int n) { return i < 0 ? 0 : (i >= n ? n - 1 : i); }

}  // namespace

FloatPlane PyramidReduce(const FloatPlane& in) {
  const int w = in.width, h = in.height;
  const int ow = (w + 1) / 2, oh = (h + 1) / 2;
  // Horizontal pass at the output's x, every input row; then vertical.
  FloatPlane tmp(ow, h);
  for (int y = 0; y < h; ++y) {
    const float* r = in.row(y);
    float* o = tmp.row(y);
    for (int x = 0; x < ow; ++x) {
      const int c = 2 * x;
      o[x] = (r[Clamp(c - 2, w)] + 4.f * r[Clamp(c - 1, w)] + 6.f * r[c] +
              4.f * r[Clamp(c + 1, w)] + r[Clamp(c + 2, w)]) *
             (1.f / 16.f);
    }
  }
  FloatPlane out(ow, oh);
  for (int y = 0; y < oh; ++y) {
    const int c = 2 * y;
    const float* a = tmp.row(Clamp(c - 2, h));
    const float* b = tmp.row(Clamp(c - 1, h));
    const float* m = tmp.row(c);
    const float* d = tmp.row(Clamp(c + 1, h));
    const float* e = tmp.row(Clamp(c + 2, h));
    float* o = out.row(y);
    for (int x = 0; x < ow; ++x) {
      o[x] = (a[x] + 4.f * b[x] + 6.f * m[x] + 4.f * d[x] + e[x]) * (1.f / 16.f);
    }
  }
  return out;
}

FloatPlane PyramidExpand(const FloatPlane& in, int out_w, int out_h) {
  const int w = in.width, h = in.height;
  SOFFIT_CHECK((out_w + 1) / 2 == w && (out_h + 1) / 2 == h,
               "EXPAND of " << w << "x" << h << " to " << out_w << "x" << out_h);
  FloatPlane tmp(out_w, h);
  for (int y = 0; y < h; ++y) {
    const float* r = in.row(y);
    float* o = tmp.row(y);
    for (int x = 0; x < out_w; ++x) {
      const int i = x / 2;
      o[x] = (x % 2 == 0) ? (r[Clamp(i - 1, w)] + 6.f * r[i] + r[Clamp(i + 1, w)]) * 0.125f
                          : (r[i] + r[Clamp(i + 1, w)]) * 0.5f;
    }
  }
  FloatPlane out(out_w, out_h);
  for (int y = 0; y < out_h; ++y) {
    const int i = y / 2;
    float* o = out.row(y);
    if (y % 2 == 0) {
      const float* a = tmp.row(Clamp(i - 1, h));
      const float* b = tmp.row(i);
      const float* c = tmp.row(Clamp(i + 1, h));
      for (int x = 0; x < out_w; ++x) o[x] = (a[x] + 6.f * b[x] + c[x]) * 0.125f;
    } else {
      const float* a = tmp.row(i);
      const float* b = tmp.row(Clamp(i + 1, h));
      for (int x = 0; x < out_w; ++x) o[x] = (a[x] + b[x]) * 0.5f;
    }
  }
  return out;
}

CrackPlanes ComputeCrackPlanes(const float* grey, int width, int height, int64_t stride) {
  SOFFIT_CHECK(width > 0 && height > 0 && width % kCrackPyramidAlign == 0 &&
                   height % kCrackPyramidAlign == 0,
               "crack planes need a region of multiples of " << kCrackPyramidAlign << " px, got "
                                                             << width << "x" << height);
  CrackPlanes p;
  p.intensity = FloatPlane(width, height);
  for (int y = 0; y < height; ++y) {
    std::copy(grey + y * stride, grey + y * stride + width, p.intensity.row(y));
  }

  p.gradient = FloatPlane(width, height);
  for (int y = 0; y < height; ++y) {
    const float* up = p.intensity.row(Clamp(y - 1, height));
    const float* mid = p.intensity.row(y);
    const float* down = p.intensity.row(Clamp(y + 1, height));
    float* g = p.gradient.row(y);
    for (int x = 0; x < width; ++x) {
      const float gx = 0.5f * (mid[Clamp(x + 1, width)] - mid[Clamp(x - 1, width)]);
      const float gy = 0.5f * (down[x] - up[x]);
      g[x] = std::sqrt(gx * gx + gy * gy);
    }
  }

  // Gaussian levels 0..4, Laplacian levels 1..3.
  FloatPlane gauss[5];
  gauss[0] = p.intensity;
  for (int k = 1; k <= 4; ++k) gauss[k] = PyramidReduce(gauss[k - 1]);
  for (int k = 1; k <= 3; ++k) {
    FloatPlane lap = gauss[k];
    const FloatPlane up = PyramidExpand(gauss[k + 1], gauss[k].width, gauss[k].height);
    for (size_t i = 0; i < lap.values.size(); ++i) lap.values[i] -= up.values[i];
    for (int j = k - 1; j >= 0; --j) lap = PyramidExpand(lap, gauss[j].width, gauss[j].height);
    p.level[k - 1] = std::move(lap);
  }
  p.pyramid = FloatPlane(width, height);
  for (size_t i = 0; i < p.pyramid.values.size(); ++i) {
    p.pyramid.values[i] =
        (p.level[0].values[i] + p.level[1].values[i] + p.level[2].values[i]) * (1.f / 3.f);
  }
  return p;
}

}  // namespace soffit
