// soffit synth: determinism, ground-truth consistency, capture layout, the manifest, and that
// what the truth says is there (cracks, blur, duplicates) is in the pixels.
#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <sstream>
#include <string>
#include <vector>

#include "io/canvas.h"
#include "io/progress.h"
#include "io/survey_json.h"
#include "tests/support/cli.h"
#include "tools/synth/image_file_writer.h"
#include "tools/synth/synth_canvas_render.h"
#include "tools/synth/synth_generator.h"
#include "tools/synth/synth_image_renderer.h"
#include "tools/synth/synth_layout.h"
#include "tools/synth/synth_params.h"
#include "tools/synth/synth_scene.h"
#include "tools/synth/synth_truth.h"

namespace soffit {
namespace {

namespace fs = std::filesystem;
using soffit::testing::RunSoffit;
using ::testing::HasSubstr;

std::string ReadBytes(const fs::path& p) {
  std::ifstream in(p, std::ios::binary);
  std::ostringstream s;
  s << in.rdbuf();
  return s.str();
}

SynthParams Tiny(uint64_t seed = 1) {
  SynthParams p = SynthPreset("tiny").value();
  p.seed = seed;
  return p;
}

// Overlap of frame A with frame B as a fraction of A's area, sampled on A's own pixel grid
// mapped to the plane and weighted by the plane area each sample stands for. Deliberately
// independent of tools/synth/footprint.h.
double SampledOverlap(const Camera& ca, const Pose& wa, const Camera& cb, const Pose& wb,
                      const Plane& plane) {
  const Pose b_from_world = wb.Inverse();
  double area_a = 0, area_both = 0;
  const int n = 80;
  for (int j = 0; j < n; ++j) {
    for (int i = 0; i < n; ++i) {
      const Eigen::Vector2d px((i + 0.5) / n * ca.width - 0.5, (j + 0.5) / n * ca.height - 0.5);
      Eigen::Vector3d p, q;
      if (!IntersectPlane(ca, wa, plane, px, &p)) continue;
      // The plane area of this sample: the footprint of a small pixel step in x and in y.
      IntersectPlane(ca, wa, plane, px + Eigen::Vector2d(1, 0), &q);
      const Eigen::Vector3d dx = q - p;
      IntersectPlane(ca, wa, plane, px + Eigen::Vector2d(0, 1), &q);
      const double area = dx.cross(q - p).norm();
      area_a += area;
      const Eigen::Vector3d in_b = b_from_world.Apply(p);
      if (in_b.z() <= 0) continue;
      const Eigen::Vector2d pb = cb.Project(in_b);
      if (pb.x() >= -0.5 && pb.y() >= -0.5 && pb.x() <= cb.width - 0.5 &&
          pb.y() <= cb.height - 0.5) {
        area_both += area;
      }
    }
  }
  return area_both / area_a;
}

double Luma(const Raster8& r, int x, int y) {
  return 0.299 * r.at(x, y, 0) + 0.587 * r.at(x, y, 1) + 0.114 * r.at(x, y, 2);
}

class SynthTest : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    Progress::SetQuiet(true);
    root_ = fs::path(::testing::TempDir()) / ("soffit_synth_test_" + std::to_string(::getpid()));
    fs::remove_all(root_);
    SynthOptions one_thread;
    one_thread.threads = 1;
    one_thread.progress = false;
    const auto r = GenerateSynthSurvey(Tiny(), root_ / "a", one_thread);
    ASSERT_TRUE(r.ok()) << r.status().message();
    summary_ = *r;
  }
  static void TearDownTestSuite() { fs::remove_all(root_); }

  static fs::path root_;
  static SynthSummary summary_;
};

fs::path SynthTest::root_;
SynthSummary SynthTest::summary_;

TEST_F(SynthTest, SameSeedSameBytesForAnyThreadCountDifferentSeedDifferentBytes) {
  // The second run goes through the command line with two threads.
  const fs::path b = root_ / "b";
  const auto cli = RunSoffit("-q synth --preset tiny --seed 1 --threads 2 -o '" + b.string() + "'");
  ASSERT_EQ(cli.exit_code, 0) << cli.err;
  EXPECT_THAT(cli.out, HasSubstr("gigapixels"));
  const fs::path a = root_ / "a";
  EXPECT_EQ(ReadBytes(a / "survey.json"), ReadBytes(b / "survey.json"));
  EXPECT_EQ(ReadBytes(a / "truth" / "truth.json"), ReadBytes(b / "truth" / "truth.json"));
  EXPECT_EQ(ReadBytes(a / "truth" / "cracks.json"), ReadBytes(b / "truth" / "cracks.json"));
  int images = 0;
  for (const auto& e : fs::directory_iterator(a / "images")) {
    ++images;
    EXPECT_EQ(ReadBytes(e.path()), ReadBytes(b / "images" / e.path().filename()))
        << e.path().filename();
  }
  EXPECT_EQ(images, summary_.images);

  SynthOptions quiet;
  quiet.progress = false;
  ASSERT_TRUE(GenerateSynthSurvey(Tiny(2), root_ / "c", quiet).ok());
  EXPECT_NE(ReadBytes(a / "survey.json"), ReadBytes(root_ / "c" / "survey.json"));
  const std::string name = "images/s00_f000_c0.jpg";
  EXPECT_NE(ReadBytes(a / name), ReadBytes(root_ / "c" / name));
}

TEST_F(SynthTest, TrueHomographyAgreesWithTrueProjection) {
  auto truth = LoadSynthTruth(root_ / "a");
  ASSERT_TRUE(truth.ok()) << truth.status().message();
  const SynthLayout& layout = truth->scene.layout;
  const CanvasGeometry& canvas = truth->canvas;
  int checked = 0;
  for (const SynthImageTruth& t : truth->images) {
    const Camera& cam = layout.cameras()[t.camera];
    for (int j = 0; j < 5; ++j) {
      for (int i = 0; i < 5; ++i) {
        // A plane point seen near pixel ((i + 0.5) / 5 w, (j + 0.5) / 5 h).
        Eigen::Vector3d p;
        ASSERT_TRUE(IntersectPlane(cam, t.world_from_camera, canvas.plane,
                                   {(i + 0.5) / 5 * cam.width, (j + 0.5) / 5 * cam.height}, &p));
        const Eigen::Vector2d uv = canvas.plane.UvOf(p);
        const Eigen::Vector2d pixel = cam.Project(t.world_from_camera.Inverse().Apply(p));
        const Eigen::Vector2d on_canvas =
            ApplyHomography(t.canvas_from_image, cam.UndistortPixel(pixel));
        EXPECT_LT((on_canvas - canvas.CanvasFromUv(uv)).norm(), 1e-6) << "image " << t.index;
        ++checked;
      }
    }
    // The stored homography is CanvasFromImage of the stored true rig pose.
    const Eigen::Matrix3d h = CanvasFromImage(cam, t.world_from_rig, canvas);
    EXPECT_LT((h - t.canvas_from_image).norm(), 1e-9 * h.norm());
  }
  EXPECT_EQ(checked, 25 * summary_.images);
}

// Consecutive frames of a strip (near-duplicates skipped: the selector drops them) overlap
// 60-80%; neighbouring cameras of the rig and the facing cameras of neighbouring strips 20-40%.
void ExpectOverlapBands(const SynthLayout& layout) {
  const auto& images = layout.images();
  const int n = static_cast<int>(images.size());
  const int cams = layout.params().cameras;
  const auto pose = [&](int i) { return layout.TrueWorldFromCamera(i); };
  const auto cam = [&](int i) -> const Camera& { return layout.cameras()[images[i].camera]; };
  int along = 0, rig = 0, across = 0;
  std::vector<int> last_of_camera_strip(static_cast<size_t>(layout.params().strips) * cams, -1);
  for (int i = 0; i < n; ++i) {
    const SynthInstant& in = layout.instant_of(i);
    if (in.duplicate_of >= 0) continue;
    int& prev = last_of_camera_strip[static_cast<size_t>(in.strip) * cams + images[i].camera];
    if (prev >= 0) {
      const double o = SampledOverlap(cam(i), pose(i), cam(prev), pose(prev), layout.plane());
      EXPECT_GE(o, 0.60) << images[i].path;
      EXPECT_LE(o, 0.80) << images[i].path;
      ++along;
    }
    prev = i;
    if (images[i].camera + 1 < cams) {
      const double o = SampledOverlap(cam(i), pose(i), cam(i + 1), pose(i + 1), layout.plane());
      EXPECT_GE(o, 0.20) << images[i].path;
      EXPECT_LE(o, 0.40) << images[i].path;
      ++rig;
    }
    if (images[i].camera == cams - 1 && in.strip + 1 < layout.params().strips) {
      // The best-overlapping frame of the next strip's first camera.
      double best = 0;
      for (int k = 0; k < n; ++k) {
        if (layout.instant_of(k).strip != in.strip + 1 || images[k].camera != 0) continue;
        best = std::max(best, SampledOverlap(cam(i), pose(i), cam(k), pose(k), layout.plane()));
      }
      EXPECT_GE(best, 0.20) << images[i].path;
      EXPECT_LE(best, 0.40) << images[i].path;
      ++across;
    }
  }
  EXPECT_GT(along, 0);
  EXPECT_GT(rig, 0);
  EXPECT_GT(across, 0);
}

TEST_F(SynthTest, OverlapRatiosLieInTheRequestedBands) {
  ExpectOverlapBands(SynthLayout::Create(Tiny()).value());
  SynthParams demo = SynthPreset("demo").value();
  demo.frames = 8;  // the layout of the demo preset, fewer frames to keep the test quick
  ExpectOverlapBands(SynthLayout::Create(demo).value());
}

TEST_F(SynthTest, ManifestLoadsValidatesAndCoversEveryFootprint) {
  auto survey = LoadSurvey(root_ / "a" / "survey.json");
  ASSERT_TRUE(survey.ok()) << survey.status().message();
  EXPECT_TRUE(ValidateSurvey(*survey).ok());
  ASSERT_EQ(static_cast<int>(survey->images.size()), summary_.images);
  EXPECT_TRUE(survey->has_poses());
  EXPECT_EQ(survey->strip_count(), 2);
  EXPECT_EQ(survey->cameras.size(), 2u);
  EXPECT_EQ(survey->output.tile_size, 256);
  EXPECT_DOUBLE_EQ(survey->output.gsd_mm, 0.5);
  EXPECT_EQ(survey->lines.size(), 4u);
  EXPECT_FALSE(survey->markers.empty());
  EXPECT_EQ(survey->images[0].path, "images/s00_f000_c0.jpg");

  auto truth = LoadSynthTruth(root_ / "a" / "truth" / "truth.json");
  ASSERT_TRUE(truth.ok()) << truth.status().message();
  const Plane& plane = survey->planes[0];
  double along_err2 = 0;
  for (size_t i = 0; i < survey->images.size(); ++i) {
    const SurveyImage& im = survey->images[i];
    EXPECT_TRUE(fs::exists(im.file)) << im.path;
    ASSERT_TRUE(im.rough_pose.has_value());
    const SynthImageTruth& t = truth->images[i];
    EXPECT_EQ(t.strip, im.strip);
    EXPECT_EQ(t.order, im.order);
    // Rough poses are noisy but not wild: within five sigma of the truth.
    const Eigen::Vector3d d = im.rough_pose->world_from_rig.position - t.world_from_rig.position;
    for (int k = 0; k < 3; ++k) EXPECT_LT(std::abs(d[k]), 5 * im.rough_pose->sigma_position_m[k]);
    along_err2 += d.x() * d.x();
    // Every true footprint lies inside the plane's extent.
    const Camera& cam = survey->cameras[im.camera];
    for (double fy : {0.0, 1.0}) {
      for (double fx : {0.0, 0.5, 1.0}) {
        Eigen::Vector3d p;
        ASSERT_TRUE(IntersectPlane(cam, t.world_from_camera, plane,
                                   {fx * (cam.width - 1), fy * (cam.height - 1)}, &p));
        const Eigen::Vector2d uv = plane.UvOf(p);
        EXPECT_GT(uv.x(), plane.u_min);
        EXPECT_LT(uv.x(), plane.u_max);
        EXPECT_GT(uv.y(), plane.v_min);
        EXPECT_LT(uv.y(), plane.v_max);
      }
    }
  }
  EXPECT_GT(along_err2, 0);  // the rough poses are not the truth
  EXPECT_GT(survey->planes[0].u_max - survey->planes[0].u_min, 0.3);
}

TEST_F(SynthTest, BlurredAndNearDuplicateFramesAreRecordedAndReal) {
  const auto index = nlohmann::json::parse(ReadBytes(root_ / "a" / "truth" / "truth.json"));
  EXPECT_EQ(index["format"], "soffit-synth-truth");
  EXPECT_EQ(index["version"], 1);
  ASSERT_FALSE(index["blurred_images"].empty());
  ASSERT_FALSE(index["near_duplicate_images"].empty());

  auto truth = LoadSynthTruth(root_ / "a");
  ASSERT_TRUE(truth.ok()) << truth.status().message();
  const SynthLayout& layout = truth->scene.layout;
  for (const auto& d : index["near_duplicate_images"]) {
    const int i = d["image"], of = d["of"];
    EXPECT_EQ(truth->images[i].duplicate_of, of);
    const double o = SampledOverlap(layout.cameras()[truth->images[i].camera],
                                    truth->images[i].world_from_camera,
                                    layout.cameras()[truth->images[of].camera],
                                    truth->images[of].world_from_camera, layout.plane());
    EXPECT_GT(o, 0.95);
  }
  // Motion blur along x takes away horizontal detail: compare the mean absolute horizontal
  // difference of a blurred frame with the same frame rendered sharp.
  const int blurred = index["blurred_images"][0];
  EXPECT_GT(truth->images[blurred].blur_px, 2.0);
  const auto file = ReadImageFile(root_ / "a" / truth->images[blurred].path);
  ASSERT_TRUE(file.ok()) << file.status().message();
  SynthParams sharp_params = truth->params;
  sharp_params.blurred = 0;
  auto sharp_scene = BuildSynthScene(sharp_params);
  ASSERT_TRUE(sharp_scene.ok());
  // Without blurred frames the same nominal instants keep their poses, and the image at this
  // index is the same frame.
  EXPECT_LT((sharp_scene->layout.TrueWorldFromCamera(blurred).position -
             truth->images[blurred].world_from_camera.position)
                .norm(),
            1e-12);
  const Raster8 sharp = RenderSynthImage(sharp_scene->layout, *sharp_scene->surface, blurred);
  const auto detail = [](const Raster8& r) {
    double sum = 0;
    for (int y = 0; y < r.height; ++y) {
      for (int x = 1; x < r.width; ++x) sum += std::abs(Luma(r, x, y) - Luma(r, x - 1, y));
    }
    return sum;
  };
  EXPECT_LT(detail(*file), 0.8 * detail(sharp));
}

TEST_F(SynthTest, CracksAreVisibleInTheImagesAndInTheTruthMask) {
  auto truth = LoadSynthTruth(root_ / "a");
  ASSERT_TRUE(truth.ok()) << truth.status().message();
  const SynthSurface& surface = *truth->scene.surface;
  const SynthLayout& layout = truth->scene.layout;
  // The widest crack vertex that a sharp frame sees well inside its border.
  double best_width = 0;
  int best_image = -1;
  Eigen::Vector2d best_pixel, best_uv;
  for (const SynthCrackPolyline& line : surface.cracks().polylines()) {
    for (size_t k = 0; k < line.uv.size(); ++k) {
      if (line.width_m[k] <= best_width || line.contrast[k] < 0.4) continue;
      for (const SynthImageTruth& t : truth->images) {
        if (t.blur_px > 0) continue;
        const Camera& cam = layout.cameras()[t.camera];
        const Eigen::Vector3d p = t.world_from_camera.Inverse().Apply(
            surface.plane().PointAt(line.uv[k].x(), line.uv[k].y()));
        const Eigen::Vector2d px = cam.Project(p);
        if (px.x() < 30 || px.y() < 30 || px.x() > cam.width - 31 || px.y() > cam.height - 31)
          continue;
        best_width = line.width_m[k];
        best_image = t.index;
        best_pixel = px;
        best_uv = line.uv[k];
        break;
      }
    }
  }
  ASSERT_GE(best_image, 0) << "no crack inside a sharp frame";
  ASSERT_GT(best_width, 0.3e-3);
  EXPECT_GT(surface.CrackCoverage(best_uv.x(), best_uv.y(), 0.0005), 0.5);

  const auto image = ReadImageFile(root_ / "a" / truth->images[best_image].path);
  ASSERT_TRUE(image.ok()) << image.status().message();
  const int cx = static_cast<int>(std::lround(best_pixel.x()));
  const int cy = static_cast<int>(std::lround(best_pixel.y()));
  double at_crack = 1e9;
  for (int dy = -1; dy <= 1; ++dy) {
    for (int dx = -1; dx <= 1; ++dx) at_crack = std::min(at_crack, Luma(*image, cx + dx, cy + dy));
  }
  std::vector<double> ring;  // a ring 8 px out; the crack crosses it twice at most
  for (int a = 0; a < 32; ++a) {
    const double t = a * 2 * kPi / 32;
    ring.push_back(Luma(*image, cx + static_cast<int>(std::lround(8 * std::cos(t))),
                        cy + static_cast<int>(std::lround(8 * std::sin(t)))));
  }
  std::nth_element(ring.begin(), ring.begin() + 16, ring.end());
  EXPECT_LT(at_crack, ring[16] - 10)
      << "crack at " << cx << "," << cy << " of " << truth->images[best_image].path;

  // The truth mask around the same point: crack in the middle, none far away.
  const Eigen::Vector2d c = truth->canvas.CanvasFromUv(best_uv);
  const CanvasRect rect{static_cast<int64_t>(c.x()) - 20, static_cast<int64_t>(c.y()) - 20, 41, 41};
  const RasterF coverage = RenderCrackCoverage(surface, truth->canvas, rect);
  const Raster8 mask = RenderCrackMask(surface, truth->canvas, rect);
  float peak = 0;
  int masked = 0;
  for (float v : coverage.pixels) peak = std::max(peak, v);
  for (uint8_t v : mask.pixels) masked += v ? 1 : 0;
  EXPECT_GT(peak, 0.5f);
  EXPECT_GT(masked, 10);
  EXPECT_LT(masked, 41 * 41 / 2);
}

TEST_F(SynthTest, CoverageIsAnAreaAverage) {
  // A crack narrower than a pixel is a faint line: coverage at a coarse footprint matches
  // the mean of the coverage at a fine one over the same area.
  auto scene = BuildSynthScene(Tiny());
  ASSERT_TRUE(scene.ok());
  const SynthSurface& s = *scene->surface;
  const SynthCrackPolyline& line = s.cracks().polylines()[0];
  int compared = 0;
  for (size_t k = 0; k < line.uv.size(); k += 37) {
    const double coarse = 0.002, fine = coarse / 16;
    double mean = 0;
    for (int j = 0; j < 16; ++j) {
      for (int i = 0; i < 16; ++i) {
        mean += s.CrackCoverage(line.uv[k].x() + (i - 7.5) * fine,
                                line.uv[k].y() + (j - 7.5) * fine, fine);
      }
    }
    mean /= 256;
    EXPECT_NEAR(s.CrackCoverage(line.uv[k].x(), line.uv[k].y(), coarse), mean, 0.2 * mean + 0.03);
    EXPECT_LT(s.CrackCoverage(line.uv[k].x(), line.uv[k].y(), coarse), 1.0);
    ++compared;
  }
  EXPECT_GT(compared, 2);
}

TEST_F(SynthTest, TrueTextureMatchesTheImagesWhereExposureIsNeutral) {
  // The truth texture is the images' reference exposure: at an image centre (no vignetting)
  // a frame and the truth agree to within the exposure and white balance of the frame.
  auto truth = LoadSynthTruth(root_ / "a");
  ASSERT_TRUE(truth.ok()) << truth.status().message();
  const SynthImageTruth& t = truth->images[0];
  const Camera& cam = truth->scene.layout.cameras()[t.camera];
  const Eigen::Vector2d centre = ApplyHomography(t.canvas_from_image, {cam.cx, cam.cy});
  const CanvasRect rect{static_cast<int64_t>(centre.x()) - 16,
                        static_cast<int64_t>(centre.y()) - 16, 32, 32};
  const Raster8 texture = RenderTrueTexture(*truth->scene.surface, truth->canvas, rect);
  const auto image = ReadImageFile(root_ / "a" / t.path);
  ASSERT_TRUE(image.ok());
  double truth_mean = 0, image_mean = 0;
  for (int y = 0; y < 32; ++y) {
    for (int x = 0; x < 32; ++x) {
      truth_mean += Luma(texture, x, y) / 1024;
      image_mean +=
          Luma(*image, static_cast<int>(cam.cx) - 16 + x, static_cast<int>(cam.cy) - 16 + y) / 1024;
    }
  }
  EXPECT_NEAR(image_mean, truth_mean * std::pow(t.gain, 1 / 2.2), 12.0);
}

TEST_F(SynthTest, BadFlagsAreOneLineAndExitCodeTwo) {
  for (const std::string args : {"synth --preset huge -o x", "synth --overlap 2 -o x",
                                 "synth --format tiff -o x", "synth --strips 0 -o x"}) {
    const auto r = RunSoffit(args);
    EXPECT_EQ(r.exit_code, 2) << args;
    EXPECT_EQ(std::count(r.err.begin(), r.err.end(), '\n'), 1) << r.err;
    EXPECT_THAT(r.err, HasSubstr("soffit: --")) << r.err;
  }
  // A non-empty folder that is not a survey is never written over.
  const fs::path other = root_ / "not_a_survey";
  fs::create_directories(other);
  std::ofstream(other / "photo.jpg") << "precious";
  const auto r = RunSoffit("-q synth --preset tiny -o '" + other.string() + "'");
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_THAT(r.err, HasSubstr("refusing"));
  EXPECT_EQ(ReadBytes(other / "photo.jpg"), "precious");
}

TEST_F(SynthTest, RegeneratingOverAnEarlierSurveyReplacesIt) {
  const fs::path dir = root_ / "again";
  SynthOptions quiet;
  quiet.progress = false;
  SynthParams p = Tiny(3);
  p.width = 160;
  p.height = 120;
  ASSERT_TRUE(GenerateSynthSurvey(p, dir, quiet).ok());
  std::ofstream(dir / "images" / "stale.jpg") << "old";
  p.frames = 2;
  ASSERT_TRUE(GenerateSynthSurvey(p, dir, quiet).ok());
  EXPECT_FALSE(fs::exists(dir / "images" / "stale.jpg"));
  auto survey = LoadSurvey(dir / "survey.json");
  ASSERT_TRUE(survey.ok()) << survey.status().message();
  int files = 0;
  for ([[maybe_unused]] const auto& e : fs::directory_iterator(dir / "images")) ++files;
  EXPECT_EQ(files, static_cast<int>(survey->images.size()));
}

TEST_F(SynthTest, TruthThatNoLongerMatchesItsSceneIsRejected) {
  const fs::path dir = root_ / "tampered";
  fs::create_directories(dir);
  fs::copy(root_ / "a" / "truth", dir, fs::copy_options::recursive);
  auto index = nlohmann::json::parse(ReadBytes(dir / "truth.json"));
  index["params"]["crack_density"] = 50.0;  // the same layout, more cracks
  std::ofstream(dir / "truth.json") << index.dump();
  const auto r = LoadSynthTruth(dir);
  ASSERT_FALSE(r.ok());
  EXPECT_THAT(r.status().message(), HasSubstr("cracks differ"));
  index["version"] = 99;
  std::ofstream(dir / "truth.json") << index.dump();
  EXPECT_THAT(LoadSynthTruth(dir).status().message(), HasSubstr("version"));
}

TEST(SynthParamsTest, JsonRoundTripAndPresets) {
  for (const char* name : {"tiny", "demo", "large"}) {
    const auto p = SynthPreset(name);
    ASSERT_TRUE(p.ok()) << name;
    EXPECT_TRUE(p->Check().ok()) << name;
    const auto back = SynthParamsFromJson(SynthParamsToJson(*p));
    ASSERT_TRUE(back.ok());
    EXPECT_EQ(SynthParamsToJson(*back), SynthParamsToJson(*p));
  }
  EXPECT_FALSE(SynthPreset("huge").ok());
  // The large preset is what it says: 1,000+ images and over a gigapixel of canvas.
  const auto large = SynthLayout::Create(SynthPreset("large").value());
  ASSERT_TRUE(large.ok());
  EXPECT_GE(large->images().size(), 1000u);
  EXPECT_GT(large->canvas().pixel_count(), int64_t{1000000000});
  const auto demo = SynthLayout::Create(SynthPreset("demo").value());
  ASSERT_TRUE(demo.ok());
  EXPECT_GE(demo->images().size(), 100u);
  EXPECT_GT(demo->canvas().pixel_count(), int64_t{100000000});
}

}  // namespace
}  // namespace soffit
