// The viewer: OUTDIR/viewer/index.html, a self-contained page that shows the mosaic's Deep Zoom
// pyramids with OpenSeadragon, opened straight from disk (file://) or from any static server.
//
// - Every layer's tile source is written inline (OpenSeadragon's JSON form of a DZI), so the
//   page makes no XML request, which file:// would refuse. Tiles load as plain <img>.
// - Layers (mosaic, crack mask, density heatmap, ...) are stacked tiled images with a toggle
//   each. Image footprints and seams are an SVG overlay drawn in canvas pixels.
// - A scale bar in millimetres follows the zoom (from the canvas GSD), and the cursor position
//   is shown in surface metres (u, v on the canvas plane).
// - OpenSeadragon itself is copied next to the page from the npm package that
//   tools/quickstart.sh installs (package.json pins the version); it is never committed.
//
// Thread safety: free functions. The page is written atomically (AtomicFile).
#pragma once

#include <cstdint>
#include <filesystem>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "io/status.h"

namespace soffit {

struct ViewerLayer {
  std::string id;     // DOM-safe: [a-z0-9_-]
  std::string label;  // shown next to its toggle
  std::string files_url;  // the DZI's NAME_files/ folder, relative to the page
  int64_t width = 0;
  int64_t height = 0;
  int tile_size = 254;
  int overlap = 1;
  std::string format = "jpeg";  // tile file extension
  double opacity = 1.0;
  bool visible = true;
};

struct ViewerFootprint {
  int image = 0;
  int strip = 0;
  std::string path;
  std::vector<Eigen::Vector2d> polygon;  // canvas pixels
};

struct ViewerPage {
  std::string title;
  double gsd_mm = 0.5;
  double u_min_m = 0;  // plane coordinates of canvas pixel (0, 0)
  double v_min_m = 0;
  std::vector<ViewerLayer> layers;  // layers[0] is the base (the mosaic)
  std::vector<ViewerFootprint> footprints;
  std::vector<std::vector<Eigen::Vector2d>> seams;  // polylines, canvas pixels
};

// The page's HTML (for tests and for WriteViewer).
std::string ViewerHtml(const ViewerPage& page);

// Writes `viewer_dir`/index.html and copies OpenSeadragon (the build folder of the npm
// package: openseadragon.min.js and images/) into `viewer_dir`/openseadragon/.
Status WriteViewer(const ViewerPage& page, const std::filesystem::path& viewer_dir,
                   const std::filesystem::path& openseadragon_dir);

// Where the installed OpenSeadragon build is: $SOFFIT_OPENSEADRAGON if set, else
// node_modules/openseadragon/build/openseadragon under the source tree this binary was built
// from. NotFound (naming where it looked and how to install it) when neither has it.
Result<std::filesystem::path> FindOpenSeadragon();

}  // namespace soffit
