#include "tools/synth/synth_canvas_render.h"

#include <tbb/parallel_for.h>

#include "tools/synth/srgb.h"

namespace soffit {
namespace {

// Calls fn(raster_x, raster_y, u, v) for every pixel of the rectangle, rows in parallel.
template <typename Fn>
void ForEachCanvasPixel(const CanvasGeometry& canvas, const CanvasRect& rect, Fn&& fn) {
  tbb::parallel_for(0, rect.height, [&](int j) {
    for (int i = 0; i < rect.width; ++i) {
      const Eigen::Vector2d uv =
          canvas.UvFromCanvas({static_cast<double>(rect.x0 + i), static_cast<double>(rect.y0 + j)});
      fn(i, j, uv.x(), uv.y());
    }
  });
}

}  // namespace

Raster8 RenderTrueTexture(const SynthSurface& surface, const CanvasGeometry& canvas,
                          const CanvasRect& rect) {
  Raster8 r(rect.width, rect.height, 3);
  ForEachCanvasPixel(canvas, rect, [&](int i, int j, double u, double v) {
    const Eigen::Vector3d a = surface.Albedo(u, v, canvas.gsd_m);
    for (int c = 0; c < 3; ++c) r.at(i, j, c) = EncodeSrgb8(a[c]);
  });
  return r;
}

RasterF RenderTrueAlbedo(const SynthSurface& surface, const CanvasGeometry& canvas,
                         const CanvasRect& rect) {
  RasterF r(rect.width, rect.height, 3);
  ForEachCanvasPixel(canvas, rect, [&](int i, int j, double u, double v) {
    const Eigen::Vector3d a = surface.Albedo(u, v, canvas.gsd_m);
    for (int c = 0; c < 3; ++c) r.at(i, j, c) = static_cast<float>(a[c]);
  });
  return r;
}

RasterF RenderCrackCoverage(const SynthSurface& surface, const CanvasGeometry& canvas,
                            const CanvasRect& rect) {
  RasterF r(rect.width, rect.height, 1);
  ForEachCanvasPixel(canvas, rect, [&](int i, int j, double u, double v) {
    r.at(i, j) = static_cast<float>(surface.CrackCoverage(u, v, canvas.gsd_m));
  });
  return r;
}

Raster8 RenderCrackMask(const SynthSurface& surface, const CanvasGeometry& canvas,
                        const CanvasRect& rect, double threshold) {
  Raster8 r(rect.width, rect.height, 1);
  ForEachCanvasPixel(canvas, rect, [&](int i, int j, double u, double v) {
    r.at(i, j) = surface.CrackCoverage(u, v, canvas.gsd_m) >= threshold ? 255 : 0;
  });
  return r;
}

}  // namespace soffit
