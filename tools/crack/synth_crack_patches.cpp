#include "tools/crack/synth_crack_patches.h"

#include <tbb/parallel_for.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <mutex>

#include "io/canvas.h"
#include "io/progress.h"
#include "tools/synth/synth_canvas_render.h"
#include "tools/synth/synth_params.h"
#include "tools/synth/synth_random.h"
#include "tools/synth/synth_scene.h"

namespace soffit {
namespace {

constexpr uint64_t kSceneTag = 0x5343454e45ull;  // "SCENE"
constexpr uint64_t kPatchTag = 0x5041544348ull;  // "PATCH"
// The demo preset's formwork board width (joints every board, from the plane's v_min).
constexpr double kBoardWidthM = 0.15;

Result<SynthScene> SceneFor(const SynthPatchOptions& o, int scene) {
  Result<SynthParams> p = SynthPreset("demo");
  if (!p.ok()) return p.status();
  p->seed = DeriveSeed(o.seed, kSceneTag, static_cast<uint64_t>(scene));
  p->frames = 12;
  p->crack_density = o.crack_density;
  p->min_cracks = 10;
  p->board_width_m = kBoardWidthM;
  return BuildSynthScene(*p);
}

// A separable Gaussian blur of a float image in place (sigma in pixels, edges clamped).
void Blur(std::vector<float>* img, int w, int h, double sigma) {
  if (sigma < 0.2) return;
  const int r = static_cast<int>(std::ceil(3 * sigma));
  std::vector<float> k(2 * r + 1);
  double sum = 0;
  for (int i = -r; i <= r; ++i)
    sum += k[i + r] = static_cast<float>(std::exp(-0.5 * i * i / (sigma * sigma)));
  for (float& v : k) v = static_cast<float>(v / sum);
  std::vector<float> tmp(img->size());
  for (int y = 0; y < h; ++y) {
    for (int x = 0; x < w; ++x) {
      float s = 0;
      for (int i = -r; i <= r; ++i) s += k[i + r] * (*img)[y * w + std::clamp(x + i, 0, w - 1)];
      tmp[y * w + x] = s;
    }
  }
  for (int y = 0; y < h; ++y) {
    for (int x = 0; x < w; ++x) {
      float s = 0;
      for (int i = -r; i <= r; ++i) s += k[i + r] * tmp[std::clamp(y + i, 0, h - 1) * w + x];
      (*img)[y * w + x] = s;
    }
  }
}

}  // namespace

Result<SynthPatch> RenderSynthPatch(const SynthPatchOptions& o, int index) {
  Result<SynthScene> scene = SceneFor(o, index / o.patches_per_scene);
  if (!scene.ok()) return scene.status();
  const SynthSurface& surface = *scene->surface;
  SynthRandom rng(DeriveSeed(o.seed, kPatchTag, static_cast<uint64_t>(index)));

  SynthPatch patch;
  patch.gsd_mm = rng.LogUniform(o.gsd_min_mm, o.gsd_max_mm);
  CanvasGeometry canvas;
  canvas.plane = surface.plane();
  canvas.gsd_m = patch.gsd_mm * 1e-3;
  canvas.width = static_cast<int64_t>((canvas.plane.u_max - canvas.plane.u_min) / canvas.gsd_m);
  canvas.height = static_cast<int64_t>((canvas.plane.v_max - canvas.plane.v_min) / canvas.gsd_m);
  if (canvas.width < o.width || canvas.height < o.height) {
    return Status::Internal("synthetic crack patch: plane smaller than a patch");
  }

  // Centre: a random crack vertex inside the plane; or a structure that is not a crack but
  // has a crack's dark edges (a marker, a chamfer's edge), so the model learns to tell them
  // apart; or anywhere.
  Eigen::Vector2d centre(rng.Uniform(0, canvas.width), rng.Uniform(0, canvas.height));
  const auto& lines = surface.cracks().polylines();
  const double pick = rng.Uniform();
  if (!lines.empty() && pick < o.on_crack) {
    for (int attempt = 0; attempt < 20; ++attempt) {
      const SynthCrackPolyline& line = lines[rng.Index(static_cast<int>(lines.size()))];
      const Eigen::Vector2d c =
          canvas.CanvasFromUv(line.uv[rng.Index(static_cast<int>(line.uv.size()))]);
      if (c.x() >= 0 && c.y() >= 0 && c.x() < canvas.width && c.y() < canvas.height) {
        centre = c;
        break;
      }
    }
  } else if (pick < o.on_crack + o.on_structure) {
    const auto& markers = surface.markers();
    const auto& bevels = surface.bevels();
    const double kind = rng.Uniform();
    if (kind < 0.4) {  // a formwork board joint
      const double v_extent = canvas.plane.v_max - canvas.plane.v_min;
      const int joints = std::max(1, static_cast<int>(v_extent / kBoardWidthM));
      const double v = canvas.plane.v_min + (1 + rng.Index(joints)) * kBoardWidthM;
      centre.y() = canvas.CanvasFromUv(Eigen::Vector2d(canvas.plane.u_min, v)).y();
    } else if (!bevels.empty() && (markers.empty() || kind < 0.7)) {
      const SynthBevel& bv = bevels[rng.Index(static_cast<int>(bevels.size()))];
      const double v = bv.v_m + (rng.Chance(0.5) ? 0.0 : bv.width_m);
      centre.y() = canvas.CanvasFromUv(Eigen::Vector2d(canvas.plane.u_min, v)).y();
    } else if (!markers.empty()) {
      centre = canvas.CanvasFromUv(markers[rng.Index(static_cast<int>(markers.size()))].uv);
    }
  }
  CanvasRect rect;
  rect.width = o.width;
  rect.height = o.height;
  rect.x0 = std::clamp<int64_t>(std::llround(centre.x()) - o.width / 2, 0, canvas.width - o.width);
  rect.y0 =
      std::clamp<int64_t>(std::llround(centre.y()) - o.height / 2, 0, canvas.height - o.height);

  // Linear grey reflectance and the cracks' darkening, pixel by pixel.
  const RasterF albedo = RenderTrueAlbedo(surface, canvas, rect);
  const int w = o.width, h = o.height;
  const size_t n = static_cast<size_t>(w) * h;
  std::vector<float> base(n), dark(n);
  for (int y = 0; y < h; ++y) {
    for (int x = 0; x < w; ++x) {
      const Eigen::Vector2d uv = canvas.UvFromCanvas(
          Eigen::Vector2d(static_cast<double>(rect.x0 + x), static_cast<double>(rect.y0 + y)));
      const float d =
          static_cast<float>(surface.SampleCracks(uv.x(), uv.y(), canvas.gsd_m).darkening);
      const float l = 0.2126f * albedo.at(x, y, 0) + 0.7152f * albedo.at(x, y, 1) +
                      0.0722f * albedo.at(x, y, 2);
      dark[y * w + x] = d;
      base[y * w + x] = l / std::max(1.f - d, 0.05f);  // the surface without its cracks
    }
  }
  // Domain randomisation of the surface, so the model does not learn one concrete: the
  // texture's contrast around its local tone scaled by `texture_gain`, a grain of random
  // scale and strength, and the cracks' contrast scaled by `crack_gain`.
  const double texture_gain = rng.LogUniform(1.0, o.max_texture_gain);
  const double crack_gain = rng.Uniform(0.6, 1.3);
  const double grain_sigma = rng.Uniform(0.6, 2.0);
  const double grain_amount = rng.Uniform(0.0, o.max_grain);
  std::vector<float> tone = base;
  Blur(&tone, w, h, 12.0);
  std::vector<float> grain(n);
  SynthRandom grain_rng(DeriveSeed(o.seed, kPatchTag ^ 2, static_cast<uint64_t>(index)));
  for (float& g : grain) g = static_cast<float>(grain_rng.Normal());
  Blur(&grain, w, h, grain_sigma);
  // A blurred unit normal field has a standard deviation of about 1 / (2 sigma sqrt(pi)).
  const float grain_scale = static_cast<float>(grain_amount * 2 * grain_sigma * std::sqrt(M_PI));
  std::vector<float> grey(n);
  patch.mask.pixels.resize(n);
  for (size_t i = 0; i < n; ++i) {
    float t = tone[i] + static_cast<float>(texture_gain) * (base[i] - tone[i]);
    t *= 1.f + grain_scale * grain[i];
    const float d = std::min(0.97f, static_cast<float>(crack_gain) * dark[i]);
    const float l = std::clamp(t * (1.f - d), 0.f, 1.f);
    grey[i] = 255.f * std::pow(l, 1.f / 2.2f);
    patch.mask.pixels[i] = d >= o.mask_darkening ? 255 : d >= o.faint_darkening ? 128 : 0;
  }
  // The camera: blur, exposure, gamma, noise.
  Blur(&grey, w, h, rng.Uniform(0, o.max_blur_px));
  const double gain = std::exp(rng.Normal(0, 0.2));
  const double gamma = std::exp(rng.Normal(0, 0.15));
  const double offset = rng.Normal(0, 8);
  const double noise = rng.Uniform(0.5, 4.0);
  SynthRandom noise_rng(DeriveSeed(o.seed, kPatchTag ^ 1, static_cast<uint64_t>(index)));
  patch.grey.width = patch.mask.width = w;
  patch.grey.height = patch.mask.height = h;
  patch.grey.pixels.resize(n);
  for (size_t i = 0; i < n; ++i) {
    double v = 255.0 * std::pow(std::clamp(grey[i] / 255.0, 0.0, 1.0), gamma);
    v = gain * v + offset + noise * noise_rng.Normal();
    patch.grey.pixels[i] = static_cast<uint8_t>(std::clamp(v + 0.5, 0.0, 255.0));
  }
  return patch;
}

Result<DatasetSamples> CollectSynthSamples(const SynthPatchOptions& o,
                                           const CrackSampleOptions& sample_options) {
  if (o.count < 1 || o.patches_per_scene < 1 || o.width < 64 || o.height < 64) {
    return Status::Invalid("--synth: need at least one patch of at least 64x64 px");
  }
  if (!o.save_dir.empty()) {
    std::error_code ec;
    std::filesystem::create_directories(std::filesystem::path(o.save_dir) / "images", ec);
    std::filesystem::create_directories(std::filesystem::path(o.save_dir) / "masks", ec);
    if (ec) return Status::IoError(o.save_dir + ": cannot create folder: " + ec.message());
  }
  std::vector<CrackSamples> per(o.count);
  std::vector<std::array<int64_t, 3>> counts(o.count, {0, 0, 0});
  std::mutex error_mutex;
  Status error;
  Progress progress("crack-train: synthetic patches", o.count, "patches");
  tbb::parallel_for(0, o.count, [&](int i) {
    Result<SynthPatch> p = RenderSynthPatch(o, i);
    Status s = p.status();
    if (s.ok() && !o.save_dir.empty()) {
      char name[32];
      std::snprintf(name, sizeof name, "%05d.png", i);
      s = WriteGreyImage(std::filesystem::path(o.save_dir) / "images" / name, p->grey);
      if (s.ok()) s = WriteGreyImage(std::filesystem::path(o.save_dir) / "masks" / name, p->mask);
    }
    if (!s.ok()) {
      std::lock_guard lock(error_mutex);
      if (error.ok()) error = s;
      return;
    }
    per[i] = SamplesFromImage(p->grey.pixels.data(), p->mask.pixels.data(), p->grey.width,
                              p->grey.height, sample_options, i, counts[i].data());
    progress.Advance();
  });
  progress.Finish();
  if (!error.ok()) return error;
  DatasetSamples out;
  out.images = o.count;
  for (int i = 0; i < o.count; ++i) {
    out.samples.Append(per[i]);
    for (int k = 0; k < 3; ++k) out.label_counts[k] += counts[i][k];
  }
  return out;
}

}  // namespace soffit
