// soffit_bench_synth_layers SURVEY_DIR OUT_DIR [--photometric estimate|off]: a blending
// benchmark set made from a `soffit synth` survey, in the format bench/blend/make_layers.py
// writes (OUT_DIR/layer_NNN.tif, truth.tif, layers.json), so that run.sh and metrics.py take
// it as they take the others.
//
// Each image is warped onto the survey's true canvas through the true alignment (what a
// perfect aligner writes, tools/synth/truth_alignment.h) by soffit's own warper
// (engine/render/tile_warper.h: lens undistortion, bilinear, MIP prefilter), cropped to its
// footprint's bounding box and written as nona writes a remapped image: 8-bit RGBA,
// associated alpha, XPOSITION/YPOSITION at 150 dpi, PIXAR_IMAGEFULLWIDTH/LENGTH. So soffit,
// Enblend and OpenCV blend the very same layers, which carry what real photos carry:
// vignetting, exposure and white-balance drift, sensor noise, JPEG, resampling.
//
//   --photometric estimate  (default) the layers are corrected by soffit's estimated model
//                           (engine/render/photometric.h), as `soffit render` corrects them
//                           before it blends: what is left between layers is the
//                           estimate's error, noise and resampling.
//   --photometric off       no correction: the layers differ by their exposure, white balance
//                           and vignetting, as nona's output does without Hugin's photometric
//                           optimisation.
//
// truth.tif is the true texture on the same canvas at the reference exposure
// (tools/synth/synth_canvas_render.h). A mosaic cannot know the survey's mean exposure and
// white balance (the photometric gauge keeps them), so every layer is scaled by one factor per
// channel that brings the geometric mean of the gains left in the layers to 1; the factors
// are printed. Memory: per thread one layer's warp (about 25 bytes per layer pixel), plus
// OpenImageIO's cache (256 MiB).
#include <tbb/parallel_for.h>
#include <tiffio.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <sstream>
#include <string>
#include <vector>

#include "engine/render/footprint_index.h"
#include "engine/render/photometric.h"
#include "engine/render/srgb_transfer.h"
#include "engine/render/tile_warper.h"
#include "io/atomic_file.h"
#include "io/image_reader.h"
#include "io/survey_json.h"
#include "tools/synth/synth_canvas_render.h"
#include "tools/synth/synth_truth.h"
#include "tools/synth/truth_alignment.h"

namespace fs = std::filesystem;

namespace {

constexpr float kResolution = 150.0f;  // nona's default, pixels per inch
constexpr int kRowsPerStrip = 64;

[[noreturn]] void Fail(const std::string& message) {
  std::fprintf(stderr, "soffit_bench_synth_layers: %s\n", message.c_str());
  std::exit(1);
}

// The name of layer i's file.
std::string LayerName(int i) {
  char name[32];
  std::snprintf(name, sizeof name, "layer_%03d.tif", i);
  return name;
}

// An uncompressed 8-bit TIFF of `channels` samples (3: RGB; 4: RGBA with associated alpha and
// nona's placement tags), written under a temporary name and renamed when complete
// (io/atomic_file.h).
class TiffOut {
 public:
  TiffOut(const fs::path& path, int64_t width, int64_t height, int channels, int64_t x = 0,
          int64_t y = 0, int64_t full_width = 0, int64_t full_height = 0)
      : file_(path) {
    tif_ = TIFFOpen(file_.temp_path().c_str(), "w");
    if (tif_ == nullptr) Fail(file_.temp_path().string() + ": cannot create");
    TIFFSetField(tif_, TIFFTAG_IMAGEWIDTH, static_cast<uint32_t>(width));
    TIFFSetField(tif_, TIFFTAG_IMAGELENGTH, static_cast<uint32_t>(height));
    TIFFSetField(tif_, TIFFTAG_SAMPLESPERPIXEL, channels);
    TIFFSetField(tif_, TIFFTAG_BITSPERSAMPLE, 8);
    TIFFSetField(tif_, TIFFTAG_PLANARCONFIG, PLANARCONFIG_CONTIG);
    TIFFSetField(tif_, TIFFTAG_PHOTOMETRIC, PHOTOMETRIC_RGB);
    TIFFSetField(tif_, TIFFTAG_COMPRESSION, COMPRESSION_NONE);
    TIFFSetField(tif_, TIFFTAG_ROWSPERSTRIP, kRowsPerStrip);
    if (channels == 4) {
      const uint16_t extra = EXTRASAMPLE_ASSOCALPHA;
      TIFFSetField(tif_, TIFFTAG_EXTRASAMPLES, 1, &extra);
      TIFFSetField(tif_, TIFFTAG_RESOLUTIONUNIT, RESUNIT_INCH);
      TIFFSetField(tif_, TIFFTAG_XRESOLUTION, kResolution);
      TIFFSetField(tif_, TIFFTAG_YRESOLUTION, kResolution);
      TIFFSetField(tif_, TIFFTAG_XPOSITION, static_cast<float>(static_cast<double>(x) / kResolution));
      TIFFSetField(tif_, TIFFTAG_YPOSITION, static_cast<float>(static_cast<double>(y) / kResolution));
      TIFFSetField(tif_, TIFFTAG_PIXAR_IMAGEFULLWIDTH, static_cast<uint32_t>(full_width));
      TIFFSetField(tif_, TIFFTAG_PIXAR_IMAGEFULLLENGTH, static_cast<uint32_t>(full_height));
    }
  }
  ~TiffOut() {
    if (tif_ != nullptr) TIFFClose(tif_);
  }
  void WriteRow(uint8_t* row) {
    if (TIFFWriteScanline(tif_, row, row_++, 0) != 1) {
      Fail(file_.temp_path().string() + ": write failed");
    }
  }
  void Finish() {
    TIFFClose(tif_);
    tif_ = nullptr;
    const soffit::Status s = file_.Commit();
    if (!s.ok()) Fail(s.message());
  }

 private:
  soffit::AtomicFile file_;
  TIFF* tif_ = nullptr;
  uint32_t row_ = 0;
};

}  // namespace

int main(int argc, char** argv) {
  if (argc != 3 && !(argc == 5 && std::strcmp(argv[3], "--photometric") == 0)) {
    std::fprintf(stderr,
                 "usage: soffit_bench_synth_layers SURVEY_DIR OUT_DIR [--photometric estimate|off]\n");
    return 2;
  }
  const fs::path survey_dir = argv[1], out = argv[2];
  const std::string mode = argc == 5 ? argv[4] : "estimate";
  if (mode != "estimate" && mode != "off") Fail("--photometric: expected estimate or off");
  fs::create_directories(out);

  soffit::Result<soffit::Survey> survey = soffit::LoadSurvey(survey_dir / "survey.json");
  if (!survey.ok()) Fail(survey.status().message());
  soffit::Result<soffit::SynthTruth> truth = soffit::LoadSynthTruth(survey_dir);
  if (!truth.ok()) Fail(truth.status().message());
  const soffit::Alignment alignment = soffit::AlignmentFromTruth(*truth);
  if (alignment.images.size() != survey->images.size()) Fail("survey and truth differ in images");
  const std::vector<soffit::Camera> cameras = soffit::AlignedCameras(alignment, survey->cameras);
  std::vector<fs::path> files;
  for (const soffit::SurveyImage& im : survey->images) files.push_back(im.file);
  soffit::Result<soffit::FootprintIndex> index = soffit::FootprintIndex::Build(alignment, cameras);
  if (!index.ok()) Fail(index.status().message());
  soffit::ImageReaderOptions reader_options;
  reader_options.automip = true;
  const soffit::ImageReader reader(reader_options);

  const int n = static_cast<int>(alignment.images.size());
  soffit::PhotometricModel model =
      soffit::PhotometricModel::Identity(static_cast<int>(cameras.size()), n);
  if (mode == "estimate") {
    const soffit::PhotometricInputs inputs{&alignment, &cameras, &files, &*index, &reader};
    soffit::PhotometricSummary summary;
    soffit::Result<soffit::PhotometricModel> est =
        soffit::EstimatePhotometric(inputs, soffit::PhotometricOptions(), &summary);
    if (!est.ok()) Fail(est.status().message());
    model = std::move(est).value();
    std::fprintf(stderr, "photometric: %d pairs, %lld points, RMS log ratio %.4f -> %.4f\n",
                 summary.pairs, static_cast<long long>(summary.points), summary.rms_before,
                 summary.rms_after);
  }
  // The gauge: gains left in layer i are truth_i / model_i; scale the model so their geometric
  // mean is 1 per channel.
  Eigen::Vector3d log_left = Eigen::Vector3d::Zero();
  for (int i = 0; i < n; ++i) {
    const soffit::SynthImageTruth& t = truth->images[static_cast<size_t>(i)];
    for (int c = 0; c < 3; ++c) {
      log_left[c] += std::log(t.gain * t.white_balance[c] / model.gains[static_cast<size_t>(i)][c]);
    }
  }
  const Eigen::Vector3d gauge = (log_left / n).array().exp();
  for (Eigen::Vector3d& g : model.gains) g = g.cwiseProduct(gauge);
  std::fprintf(stderr, "gauge (the survey's mean gain per channel left in the layers): %.4f %.4f %.4f\n",
               gauge[0], gauge[1], gauge[2]);

  soffit::Result<std::unique_ptr<soffit::TileWarper>> warper = soffit::TileWarper::Create(
      alignment, cameras, files, &reader, &model, soffit::TileWarperOptions());
  if (!warper.ok()) Fail(warper.status().message());
  const int64_t cw = alignment.canvas.width, ch = alignment.canvas.height;

  std::vector<soffit::PixelRect> rects(static_cast<size_t>(n));
  std::atomic<int> done{0};
  const bool tty = isatty(STDERR_FILENO) != 0;  // progress on a terminal, not in a log
  tbb::parallel_for(0, n, [&](int i) {
    const soffit::Footprint* f = index->footprint(i);
    if (f == nullptr) Fail("image " + std::to_string(i) + " is not placed");
    const int64_t x0 = std::max<int64_t>(0, static_cast<int64_t>(std::floor(f->min_x)));
    const int64_t y0 = std::max<int64_t>(0, static_cast<int64_t>(std::floor(f->min_y)));
    const int64_t x1 = std::min<int64_t>(cw, static_cast<int64_t>(std::ceil(f->max_x)) + 1);
    const int64_t y1 = std::min<int64_t>(ch, static_cast<int64_t>(std::ceil(f->max_y)) + 1);
    const soffit::PixelRect rect{x0, y0, x1 - x0, y1 - y0};
    rects[static_cast<size_t>(i)] = rect;
    soffit::TileWarper::Scratch scratch;
    soffit::WarpedLayer layer;
    const soffit::Status s = (*warper)->Warp(i, rect, &scratch, &layer);
    if (!s.ok()) Fail(s.message());
    TiffOut tif(out / LayerName(i), rect.width, rect.height, 4, rect.x, rect.y, cw, ch);
    std::vector<uint8_t> row(static_cast<size_t>(rect.width) * 4);
    for (int64_t y = 0; y < rect.height; ++y) {
      for (int64_t x = 0; x < rect.width; ++x) {
        const size_t p = static_cast<size_t>(y * rect.width + x);
        uint8_t* o = &row[static_cast<size_t>(x) * 4];
        const bool valid = !layer.valid.empty() && layer.valid[p] != 0;
        for (int c = 0; c < 3; ++c) o[c] = valid ? soffit::LinearToSrgb8(layer.rgb[p * 3 + c]) : 0;
        o[3] = valid ? 255 : 0;
      }
      tif.WriteRow(row.data());
    }
    tif.Finish();
    const int count = ++done;
    if (tty) std::fprintf(stderr, "\rlayers: %d of %d", count, n);
  });
  if (tty) std::fprintf(stderr, "\n");

  {
    TiffOut tif(out / "truth.tif", cw, ch, 3);
    for (int64_t y0 = 0; y0 < ch; y0 += 256) {
      const int rows = static_cast<int>(std::min<int64_t>(256, ch - y0));
      const soffit::Raster8 band = soffit::RenderTrueTexture(
          *truth->scene.surface, truth->canvas, {0, y0, static_cast<int>(cw), rows});
      std::vector<uint8_t> row(static_cast<size_t>(cw) * 3);
      for (int j = 0; j < rows; ++j) {
        std::memcpy(row.data(), &band.pixels[static_cast<size_t>(j) * cw * 3], row.size());
        tif.WriteRow(row.data());
      }
    }
    tif.Finish();
  }

  std::ostringstream f;
  f << "{\"canvas\": [" << cw << ", " << ch << "], \"photometric\": \"" << mode
    << "\", \"layers\": [\n";
  for (int i = 0; i < n; ++i) {
    const soffit::SynthImageTruth& t = truth->images[static_cast<size_t>(i)];
    f << " {\"file\": \"" << LayerName(i) << "\", \"x\": " << rects[static_cast<size_t>(i)].x
      << ", \"y\": " << rects[static_cast<size_t>(i)].y << ", \"gain\": " << t.gain << "}"
      << (i + 1 < n ? ",\n" : "\n");
  }
  f << "]}\n";
  const soffit::Status written = soffit::WriteFileAtomically(out / "layers.json", f.str());
  if (!written.ok()) Fail(written.message());
  std::printf("%d layers on a %lldx%lld canvas (%.1f MP), photometric %s, in %s\n", n,
              static_cast<long long>(cw), static_cast<long long>(ch), cw * ch / 1e6, mode.c_str(),
              out.string().c_str());
  return 0;
}
