// Ground truth on the output canvas: the true texture and the true crack mask of any canvas
// rectangle, for evaluating later stages (blending PSNR, crack detection) tile by tile.
//
// The true texture is the surface's reflectance at the canvas GSD, encoded like the images
// at their reference exposure (gain 1, neutral white balance, no vignetting, no noise): a
// mosaic whose exposure compensation is perfect would reproduce it. Canvas pixel (x, y) is
// the pixel of side gsd centred on CanvasGeometry::UvFromCanvas(x, y).
//
// Thread safety: pure functions of their arguments; they run rows in parallel on the
// calling thread's TBB arena and may themselves be called from several threads.
// Memory: the returned raster only (3 bytes or 4 bytes per pixel); ask for tiles, not the
// whole canvas.
#pragma once

#include "io/canvas.h"
#include "tools/synth/raster.h"
#include "tools/synth/synth_surface.h"

namespace soffit {

// 8-bit sRGB RGB of the true texture.
Raster8 RenderTrueTexture(const SynthSurface& surface, const CanvasGeometry& canvas,
                          const CanvasRect& rect);
// Linear RGB reflectance, for error measures that want it unquantised.
RasterF RenderTrueAlbedo(const SynthSurface& surface, const CanvasGeometry& canvas,
                         const CanvasRect& rect);
// Crack coverage in [0, 1], one channel.
RasterF RenderCrackCoverage(const SynthSurface& surface, const CanvasGeometry& canvas,
                            const CanvasRect& rect);
// A binary crack mask: 255 where coverage >= threshold, else 0. The default marks every
// pixel a crack of the minimum width (0.1 mm) at 0.5 mm GSD crosses at all.
Raster8 RenderCrackMask(const SynthSurface& surface, const CanvasGeometry& canvas,
                        const CanvasRect& rect, double threshold = 0.05);

}  // namespace soffit
