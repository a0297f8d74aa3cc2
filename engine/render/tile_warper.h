// TileWarper: one placed image resampled onto a canvas rectangle, in linear light, with its
// photometric correction applied. The first stage of every rendered tile.
//
// Per canvas pixel (x, y): ImageMapping (canvas -> undistorted -> recorded pixel, through the
// inverse of canvas_from_image and Camera::DistortPixel's model); the sample is valid when the
// recorded pixel lies in the pixel-centre rectangle [0, w-1] x [0, h-1], the same border the
// footprint polygons trace (engine/render/footprint_index.h). Valid samples are interpolated
// from the source (bilinear by default; Catmull-Rom bicubic or Lanczos-3 selectable; indices
// clamped to the image, never to the region read, so the value is the same whatever rectangle
// asked for it), clamped at 0 (the negative lobes of the wider kernels), and divided by the
// image's gain and its camera's flat field (engine/render/photometric.h).
//
// Only the source region the rectangle needs is read, through the shared ImageReader (the
// bounding box of the valid samples plus the kernel's support, as the file's codes), and only
// the part of the rectangle inside the frame's canvas bounding box is mapped at all (the box
// of 64 border samples per side, grown by 2 pixels for the curvature between samples; it is
// the same for every tile, so it cannot make tiles disagree).
//
// Anti-aliasing. Where the canvas is coarser than the image (canvas_per_image_px < 1/2), the
// image is sampled from MIP level L = floor(log2(1 / canvas_per_image_px)), each level a 2x2
// box reduction of the one above (the file's own levels, or OpenImageIO's automip for JPEG
// and other flat files: the reader must be built with automip), so the remaining reduction is
// below 2x and the kernel is not asked to skip pixels. The level is chosen once per image, not
// per tile, so tiles agree. Without automip and without stored levels the warper falls back
// to level 0 (and says so: prefilter_fallbacks()).
//
// Thread safety: immutable after Create; Warp and Validity are const and may run on any
// number of threads, each with its own Scratch. Memory: per call, the Scratch (about 12 bytes
// per rectangle pixel plus 3 bytes, 6 for 16-bit files, per source pixel read) and the output
// layer (13 bytes per pixel, 1 from Validity); nothing is kept between calls but the
// Scratch's capacity.
#pragma once

#include <cstdint>
#include <filesystem>
#include <memory>
#include <string>
#include <vector>

#include "engine/align/alignment.h"
#include "engine/render/image_mapping.h"
#include "engine/render/photometric.h"
#include "engine/render/pixel_rect.h"
#include "engine/render/source_image.h"
#include "io/camera.h"
#include "io/image_reader.h"
#include "io/status.h"

namespace soffit {

enum class Interpolation { kBilinear, kBicubic, kLanczos3 };

const char* InterpolationName(Interpolation interpolation);  // "bilinear", "bicubic", "lanczos"
// Inverse of InterpolationName; false for any other name.
bool InterpolationFromName(const std::string& name, Interpolation* interpolation);
// Source pixels the kernel reads on each side of the sample (1, 2 or 3).
int InterpolationRadius(Interpolation interpolation);

struct TileWarperOptions {
  Interpolation interpolation = Interpolation::kBilinear;
  bool mip_prefilter = true;  // false: always sample level 0 (aliases on coarse canvases)
};

// One image over a rectangle: what the blender consumes.
struct WarpedLayer {
  int image = -1;
  int64_t valid_count = 0;
  std::vector<float> rgb;      // 3 floats per pixel, row-major, linear light, corrected
  std::vector<uint8_t> valid;  // 1 where the image has a sample
};

class TileWarper {
 public:
  // Per-thread buffers, reused from call to call.
  struct Scratch {
    std::vector<float> lx, ly;     // sample position at the source level, per pixel
    std::vector<float> inv_light;  // 1 / flat field, per pixel
    std::vector<double> px, py;    // one row's recorded pixels (ImageMapping::ToImageRow)
    std::vector<uint8_t> ok;       // and where they are in the frame
    std::vector<uint16_t> region;  // source codes (uint8_t or uint16_t, see SourceImage)
  };

  // Opens every placed image's header through `reader` and chooses its MIP level. `files` has
  // one entry per alignment image; `photometric` may be null (no correction). The reader and
  // the photometric model must outlive the warper.
  static Result<std::unique_ptr<TileWarper>> Create(const Alignment& alignment,
                                                    const std::vector<Camera>& cameras,
                                                    const std::vector<std::filesystem::path>& files,
                                                    const ImageReader* reader,
                                                    const PhotometricModel* photometric,
                                                    const TileWarperOptions& options);

  // Resamples image `image` (placed) over `rect` into `out` (resized; out->valid_count 0 when
  // the image has no sample there). A source that cannot be read gives its Status.
  Status Warp(int image, const PixelRect& rect, Scratch* scratch, WarpedLayer* out) const;
  // Warp's first pass alone: out->valid and out->valid_count, the very mask Warp gives, with
  // out->rgb emptied and nothing read. What the seams need of the images that own nothing.
  void Validity(int image, const PixelRect& rect, Scratch* scratch, WarpedLayer* out) const;

  // The MIP level image `image` is sampled from.
  int level(int image) const { return sources_[static_cast<size_t>(image)].level; }
  // Images that wanted a coarser level than their file (and the reader) could give.
  int prefilter_fallbacks() const { return prefilter_fallbacks_; }
  const TileWarperOptions& options() const { return options_; }

 private:
  struct Source;
  const Source& PlacedSource(int image) const;  // checked: the image is placed
  // Pass 1's rows: for each canvas row of `rect` that can see the frame, the recorded pixels
  // of its columns [i0, i1) into scratch->px, py, ok, then row(j, i0, i1).
  template <typename RowFn>
  void MapRows(const Source& s, const PixelRect& rect, Scratch* scratch, RowFn&& row) const;
  // Pass 2 of Warp for codes of type T.
  template <typename T>
  void Interpolate(const Source& s, int64_t n, int64_t rx0, int64_t ry0, int64_t rw,
                   const T* region, const Scratch& scratch, WarpedLayer* out) const;

  struct Source {
    bool placed = false;
    ImageMapping mapping;
    SourceImage file;
    int camera = 0;
    int level = 0;
    int64_t level_width = 0, level_height = 0;
    Eigen::Vector3f inv_gain = Eigen::Vector3f::Ones();
    // Canvas pixels outside [x0, x1) x [y0, y1) cannot see the frame: pass 1 skips them.
    int64_t x0 = 0, y0 = 0, x1 = 0, y1 = 0;
  };

  TileWarper() = default;

  const ImageReader* reader_ = nullptr;
  const PhotometricModel* photometric_ = nullptr;
  std::vector<InverseFalloffTable> falloff_;  // per camera, with a photometric model
  TileWarperOptions options_;
  std::vector<Source> sources_;
  int prefilter_fallbacks_ = 0;
};

}  // namespace soffit
