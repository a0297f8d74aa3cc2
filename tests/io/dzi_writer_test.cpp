#include "io/dzi_writer.h"

#include <gtest/gtest.h>

#include <atomic>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <map>
#include <set>
#include <sstream>
#include <string>
#include <vector>

#include "io/atomic_file.h"
#include "io/tiff_pyramid_writer.h"
#include "tests/io/pyramid_test_support.h"

namespace soffit {
namespace {

namespace fs = std::filesystem;
using soffit::testing::Crop;
using soffit::testing::DecodedImage;
using soffit::testing::Flattened;
using soffit::testing::Psnr;
using soffit::testing::ReadWithOiio;
using soffit::testing::ReferencePyramid;
using soffit::testing::TempDir;
using Format = DziOptions::Format;

PyramidInfo MakeInfo(int64_t w, int64_t h, int channels, SampleType sample = SampleType::kUint8) {
  PyramidInfo info;
  info.width = w;
  info.height = h;
  info.channels = channels;
  info.sample = sample;
  return info;
}

// OpenSeadragon's TileSource and DziTileSource, transcribed from the JavaScript (doubles
// throughout, as JavaScript numbers are): the independent oracle for DziLayout.
struct OpenSeadragon {
  int64_t width, height;
  int tile_size, overlap;
  int MaxLevel() const {
    return static_cast<int>(
        std::ceil(std::log(static_cast<double>(std::max(width, height))) / std::log(2.0)));
  }
  double Scale(int level) const { return 1.0 / std::pow(2.0, MaxLevel() - level); }
  int64_t NumTilesX(int level) const {
    return static_cast<int64_t>(std::ceil(Scale(level) * static_cast<double>(width) / tile_size));
  }
  int64_t NumTilesY(int level) const {
    return static_cast<int64_t>(std::ceil(Scale(level) * static_cast<double>(height) / tile_size));
  }
  // getTileBounds in pixels of the level; the level's size as the tiles' images have it is
  // ceil(width * scale).
  TileRect Bounds(int level, int64_t x, int64_t y) const {
    const double w = std::ceil(static_cast<double>(width) * Scale(level));
    const double h = std::ceil(static_cast<double>(height) * Scale(level));
    const double px = x == 0 ? 0 : static_cast<double>(tile_size * x - overlap);
    const double py = y == 0 ? 0 : static_cast<double>(tile_size * y - overlap);
    const double sx = std::min<double>(tile_size + (x == 0 ? 1 : 2) * overlap, w - px);
    const double sy = std::min<double>(tile_size + (y == 0 ? 1 : 2) * overlap, h - py);
    return {static_cast<int64_t>(px), static_cast<int64_t>(py), static_cast<int64_t>(sx),
            static_cast<int64_t>(sy)};
  }
};

void ExpectLayoutMatchesOpenSeadragon(int64_t w, int64_t h, int tile_size, int overlap) {
  SCOPED_TRACE(std::to_string(w) + "x" + std::to_string(h) + " tile " + std::to_string(tile_size) +
               " overlap " + std::to_string(overlap));
  const DziLayout layout(w, h, tile_size, overlap);
  const OpenSeadragon osd{w, h, tile_size, overlap};
  ASSERT_EQ(layout.max_level(), osd.MaxLevel());
  const PyramidInfo info = MakeInfo(w, h, 3);
  EXPECT_EQ(layout.level_count(), info.level_count());
  for (int level = 0; level <= layout.max_level(); ++level) {
    const double scale = osd.Scale(level);
    EXPECT_EQ(layout.level_width(level), std::ceil(static_cast<double>(w) * scale));
    EXPECT_EQ(layout.level_height(level), std::ceil(static_cast<double>(h) * scale));
    // The pyramid's integer halving gives the same sizes.
    const int p = layout.pyramid_level(level, info.level_count());
    EXPECT_EQ(p, layout.max_level() - level);
    EXPECT_EQ(layout.level_width(level), info.level_width(p));
    EXPECT_EQ(layout.level_height(level), info.level_height(p));
    ASSERT_EQ(layout.cols(level), osd.NumTilesX(level));
    ASSERT_EQ(layout.rows(level), osd.NumTilesY(level));
    for (int64_t r = 0; r < layout.rows(level); ++r) {
      for (int64_t c = 0; c < layout.cols(level); ++c) {
        const TileRect a = layout.tile(level, c, r);
        const TileRect b = osd.Bounds(level, c, r);
        ASSERT_EQ(a.x, b.x);
        ASSERT_EQ(a.y, b.y);
        ASSERT_EQ(a.w, b.w);
        ASSERT_EQ(a.h, b.h);
      }
    }
  }
  EXPECT_EQ(layout.level_width(0), 1);
  EXPECT_EQ(layout.level_height(0), 1);
}

TEST(DziLayoutTest, LevelsAndTilesAreOpenSeadragons) {
  for (const auto& [w, h] : std::vector<std::pair<int64_t, int64_t>>{
           {1, 1}, {255, 257}, {1025, 3}, {40001, 7}, {254, 254}, {256, 255}, {1024, 1024}}) {
    ExpectLayoutMatchesOpenSeadragon(w, h, 254, 1);
    ExpectLayoutMatchesOpenSeadragon(w, h, 256, 0);
    ExpectLayoutMatchesOpenSeadragon(w, h, 16, 2);
  }
  const DziLayout one(1, 1, 254, 1);
  EXPECT_EQ(one.max_level(), 0);
  const DziLayout awkward(255, 257, 254, 1);
  EXPECT_EQ(awkward.max_level(), 9);
  EXPECT_EQ(awkward.cols(9), 2);
  EXPECT_EQ(awkward.rows(9), 2);
  const TileRect last = awkward.tile(9, 1, 1);
  EXPECT_EQ(last.x, 253);
  EXPECT_EQ(last.w, 2);
  EXPECT_EQ(last.y, 253);
  EXPECT_EQ(last.h, 4);
  const DziLayout wide(40001, 7, 254, 1);
  EXPECT_EQ(wide.max_level(), 16);
  EXPECT_EQ(wide.level_width(15), 20001);
  EXPECT_EQ(wide.level_height(15), 4);
  EXPECT_EQ(wide.cols(16), 158);
}

TEST(DziLayoutTest, FollowsOpenSeadragonWhereItsLogarithmIsOff) {
  // In double precision log(2^29) / log(2) is 29.000000000000004, so OpenSeadragon gives an
  // image with a 2^29-pixel side one more level than the pyramid has; both of its smallest
  // levels are 1x1 and show the pyramid's 1x1 level.
  const int64_t side = int64_t{1} << 29;
  const DziLayout layout(side, 5, 254, 1);
  const PyramidInfo info = MakeInfo(side, 5, 3);
  EXPECT_EQ(info.level_count(), 30);
  EXPECT_EQ(layout.max_level(), 30);
  EXPECT_EQ(layout.level_width(30), side);
  EXPECT_EQ(layout.level_width(1), 1);
  EXPECT_EQ(layout.level_width(0), 1);
  EXPECT_EQ(layout.pyramid_level(30, info.level_count()), 0);
  EXPECT_EQ(layout.pyramid_level(1, info.level_count()), 29);
  EXPECT_EQ(layout.pyramid_level(0, info.level_count()), 29);
  EXPECT_EQ(DziLayout::MaxLevel(1 << 28, 1), 28);
  EXPECT_EQ(DziLayout::MaxLevel((1 << 28) + 1, 1), 29);
}

struct Written {
  int files = 0;
  double min_psnr = 99;
};

// Writes a Deep Zoom image and checks every tile of every level: present, the size
// OpenSeadragon expects, the reference's pixels (exact for PNG, a PSNR bound for JPEG), and
// no file beyond those.
Written WriteAndCheck(const fs::path& dzi, const PyramidInfo& info, const DziOptions& options,
                      int64_t band = 29) {
  Written result;
  ReferencePyramid ref(info);
  {
    DziWriter writer(dzi, options);
    const Status status = ref.Feed({&writer}, band);
    EXPECT_TRUE(status.ok()) << status.message();
    if (!status.ok()) return result;
  }
  EXPECT_EQ(ref.bad_reads(), 0);
  const fs::path folder = DziWriter::TilesFolder(dzi);
  EXPECT_EQ(folder, dzi.parent_path() / (dzi.stem().string() + "_files"));
  const std::string text = soffit::ReadSmallFile(dzi).value();
  EXPECT_EQ(text, DziWriter::Descriptor(info.width, info.height, options));
  EXPECT_NE(text.find("xmlns=\"http://schemas.microsoft.com/deepzoom/2008\""), std::string::npos);
  EXPECT_NE(text.find("Width=\"" + std::to_string(info.width) + "\""), std::string::npos);
  EXPECT_NE(text.find("Height=\"" + std::to_string(info.height) + "\""), std::string::npos);
  EXPECT_NE(text.find("TileSize=\"" + std::to_string(options.tile_size) + "\""), std::string::npos);
  EXPECT_NE(text.find("Overlap=\"" + std::to_string(options.overlap) + "\""), std::string::npos);
  EXPECT_NE(text.find(std::string("Format=\"") + options.format_name() + "\""), std::string::npos);

  const DziLayout layout(info.width, info.height, options.tile_size, options.overlap);
  const bool jpeg = options.format == Format::kJpeg;
  const uint8_t background[3] = {options.background[0], options.background[1],
                                 options.background[2]};
  std::set<std::string> expected_levels;
  for (int level = 0; level <= layout.max_level(); ++level) {
    expected_levels.insert(std::to_string(level));
    const int p = layout.pyramid_level(level, info.level_count());
    const std::vector<uint8_t> reference = jpeg ? Flattened(ref, p, background) : ref.level(p);
    const int channels =
        jpeg && (info.channels == 2 || info.channels == 4) ? info.channels - 1 : info.channels;
    const int64_t pixel_bytes = channels * BytesPerSample(info.sample);
    std::set<std::string> expected_files;
    double level_sse = 0;
    int64_t level_samples = 0;
    for (int64_t r = 0; r < layout.rows(level); ++r) {
      for (int64_t c = 0; c < layout.cols(level); ++c) {
        const std::string name =
            std::to_string(c) + "_" + std::to_string(r) + "." + options.format_name();
        expected_files.insert(name);
        SCOPED_TRACE("level " + std::to_string(level) + " tile " + name);
        const DecodedImage image = ReadWithOiio((folder / std::to_string(level) / name).string());
        EXPECT_EQ(image.error, "");
        if (!image.error.empty()) continue;
        ++result.files;
        const TileRect rect = layout.tile(level, c, r);
        EXPECT_EQ(image.width, rect.w);
        EXPECT_EQ(image.height, rect.h);
        EXPECT_EQ(image.channels, channels);
        if (image.width != rect.w || image.height != rect.h) continue;
        const std::vector<uint8_t> expected =
            Crop(reference, layout.level_width(level), pixel_bytes, rect.x, rect.y, rect.w, rect.h);
        if (jpeg) {
          // Per tile only a sanity bound: 4:2:0 chroma on tiles a few pixels thin, or at the
          // hard colour edge where data meets background, costs JPEG many dB.
          const double psnr =
              Psnr(image.pixels.data(), expected.data(), static_cast<int64_t>(expected.size()));
          result.min_psnr = std::min(result.min_psnr, psnr);
          EXPECT_GT(psnr, 15.0);
          for (size_t i = 0; i < expected.size(); ++i) {
            const double d = static_cast<double>(image.pixels[i]) - expected[i];
            level_sse += d * d;
          }
          level_samples += static_cast<int64_t>(expected.size());
        } else {
          EXPECT_TRUE(image.pixels == expected) << "pixels differ from the reference";
        }
      }
    }
    if (level_samples > 0 && layout.level_width(level) >= 64 && layout.level_height(level) >= 64) {
      const double psnr =
          level_sse == 0
              ? 99.0
              : 10.0 * std::log10(255.0 * 255.0 * static_cast<double>(level_samples) / level_sse);
      EXPECT_GT(psnr, 30.0) << "level " << level;
    }
    std::set<std::string> found;
    for (const auto& e : fs::directory_iterator(folder / std::to_string(level))) {
      found.insert(e.path().filename().string());
    }
    EXPECT_EQ(found, expected_files) << "level " << level;
  }
  std::set<std::string> found_levels;
  for (const auto& e : fs::directory_iterator(folder)) {
    found_levels.insert(e.path().filename().string());
  }
  EXPECT_EQ(found_levels, expected_levels);
  return result;
}

TEST(DziWriterTest, AwkwardSizesJpeg) {
  TempDir dir;
  for (const auto& [w, h] :
       std::vector<std::pair<int64_t, int64_t>>{{1, 1}, {255, 257}, {1025, 3}, {40001, 7}}) {
    SCOPED_TRACE(std::to_string(w) + "x" + std::to_string(h));
    const fs::path dzi =
        dir.path() / ("img_" + std::to_string(w) + "x" + std::to_string(h) + ".dzi");
    const Written written = WriteAndCheck(dzi, MakeInfo(w, h, 3), DziOptions{});
    EXPECT_GT(written.files, 0);
  }
  // Only the descriptors and tile folders: no temporaries.
  EXPECT_EQ(dir.Entries().size(), 8u);
}

TEST(DziWriterTest, SmallTilesWithWideOverlapPng) {
  TempDir dir;
  DziOptions options;
  options.tile_size = 16;
  options.overlap = 3;
  options.format = Format::kPng;
  WriteAndCheck(dir.path() / "small.dzi", MakeInfo(255, 257, 3), options);
  options.overlap = 0;
  options.tile_size = 64;
  WriteAndCheck(dir.path() / "no_overlap.dzi", MakeInfo(130, 70, 1), options);
}

TEST(DziWriterTest, PngKeepsNoDataTransparent) {
  TempDir dir;
  DziOptions options;
  options.format = Format::kPng;
  options.tile_size = 64;
  WriteAndCheck(dir.path() / "rgba.dzi", MakeInfo(300, 200, 4), options);
  WriteAndCheck(dir.path() / "grey_alpha.dzi", MakeInfo(300, 200, 2), options);
  // The corner tile of the full level lies wholly outside the data: still written, and clear.
  const DecodedImage corner = ReadWithOiio((dir.path() / "rgba_files" / "9" / "0_0.png").string());
  ASSERT_EQ(corner.error, "");
  ASSERT_EQ(corner.channels, 4);
  EXPECT_EQ(corner.pixels[3], 0);
}

TEST(DziWriterTest, JpegFlattensNoDataOntoTheBackground) {
  TempDir dir;
  DziOptions options;
  options.tile_size = 32;
  options.background = {255, 128, 0};
  WriteAndCheck(dir.path() / "rgba.dzi", MakeInfo(300, 200, 4), options);
  // A tile with no data at all is written as plain background.
  const DecodedImage corner = ReadWithOiio((dir.path() / "rgba_files" / "9" / "0_0.jpeg").string());
  ASSERT_EQ(corner.error, "");
  ASSERT_EQ(corner.channels, 3);
  for (int c = 0; c < 3; ++c) EXPECT_NEAR(corner.pixels[c], options.background[c], 3);
}

TEST(DziWriterTest, SixteenBitPngIsExactAndJpegRefusesIt) {
  TempDir dir;
  DziOptions options;
  options.format = Format::kPng;
  options.tile_size = 100;
  WriteAndCheck(dir.path() / "deep.dzi", MakeInfo(210, 190, 3, SampleType::kUint16), options);

  ReferencePyramid ref(MakeInfo(64, 64, 3, SampleType::kUint16));
  DziWriter writer(dir.path() / "jpeg16.dzi");
  const Status status = writer.Begin(ref.info(), ref);
  EXPECT_EQ(status.code(), StatusCode::kInvalidInput);
  EXPECT_NE(status.message().find("PNG"), std::string::npos) << status.message();
  EXPECT_FALSE(fs::exists(dir.path() / "jpeg16_files"));
}

TEST(DziWriterTest, RejectsBadOptions) {
  DziOptions options;
  EXPECT_TRUE(options.Check().ok());
  options.overlap = 200;
  EXPECT_NE(options.Check().message().find("overlap"), std::string::npos);
  options = {};
  options.tile_size = 0;
  EXPECT_NE(options.Check().message().find("tile_size"), std::string::npos);
  options = {};
  options.png_compression = 10;
  EXPECT_EQ(options.Check().code(), StatusCode::kInvalidInput);
  options = {};
  options.max_staged_bytes = -1;
  EXPECT_NE(options.Check().message().find("max_staged_bytes"), std::string::npos);
  options = {};
  options.stage_after = -1;
  EXPECT_NE(options.Check().message().find("stage_after"), std::string::npos);
  options = {};
  options.source_after = -1;
  EXPECT_NE(options.Check().message().find("source_after"), std::string::npos);
}

// Every file under `folder`, by relative path, with its bytes.
std::map<std::string, std::string> FilesUnder(const fs::path& folder) {
  std::map<std::string, std::string> files;
  for (const auto& e : fs::recursive_directory_iterator(folder)) {
    if (!e.is_regular_file()) continue;
    std::ifstream in(e.path(), std::ios::binary);
    std::ostringstream bytes;
    bytes << in.rdbuf();
    files[fs::relative(e.path(), folder).string()] = bytes.str();
  }
  return files;
}

// Seam staging copies the parts of grid tiles that waiting Deep Zoom tiles need and
// releases the grid tiles early: the tiles written are byte for byte those written without
// it, every grid tile is still released exactly once (ReferencePyramid checks), and the
// copies never exceed their cap, including a cap too small for most parts.
TEST(DziWriterTest, SeamStagingChangesNoByteAndStaysUnderItsCap) {
  TempDir dir;
  const PyramidInfo info = MakeInfo(1100, 900, 3);
  for (const Format format : {Format::kPng, Format::kJpeg}) {
    DziOptions plain;
    plain.format = format;
    {
      ReferencePyramid ref(info);
      DziWriter writer(dir.path() / "plain.dzi", plain);
      const Status status = ref.Feed({&writer}, 64);
      ASSERT_TRUE(status.ok()) << status.message();
      EXPECT_EQ(writer.peak_staged_bytes(), 0);
    }
    const auto expected = FilesUnder(dir.path() / "plain_files");
    ASSERT_GT(expected.size(), 10u);
    const int64_t grid_tile_bytes = 64 * 64 * info.bytes_per_pixel();
    for (const int64_t cap : {int64_t{1} << 30, 2 * grid_tile_bytes}) {
      for (const int64_t after : {0, 3, 40}) {
        SCOPED_TRACE(std::string(plain.format_name()) + " cap " + std::to_string(cap) +
                     " after " + std::to_string(after));
        DziOptions staged = plain;
        staged.max_staged_bytes = cap;
        staged.stage_after = after;
        ReferencePyramid ref(info);
        DziWriter writer(dir.path() / "staged.dzi", staged);
        const Status status = ref.Feed({&writer}, 64);
        ASSERT_TRUE(status.ok()) << status.message();
        EXPECT_EQ(ref.bad_reads(), 0);
        EXPECT_GT(writer.peak_staged_bytes(), 0);
        EXPECT_LE(writer.peak_staged_bytes(), cap);
        EXPECT_TRUE(FilesUnder(dir.path() / "staged_files") == expected);
      }
    }
  }
  // With levels 0 and 1 computed again from the producer's input, their old copies are
  // dropped (source_after 0: at once; 5: after a while; a cap too small for any copy: no
  // copy at all): the same bytes again, the source asked only for those levels and for
  // rectangles inside one grid tile.
  for (const auto& [source_after, cap] : std::vector<std::pair<int64_t, int64_t>>{
           {0, int64_t{1} << 30}, {5, int64_t{1} << 30}, {5, 1}}) {
    SCOPED_TRACE("source_after " + std::to_string(source_after) + " cap " + std::to_string(cap));
    DziOptions staged;
    staged.format = Format::kPng;
    staged.max_staged_bytes = cap;
    staged.stage_after = 3;
    staged.source_after = source_after;
    ReferencePyramid ref(info);
    std::atomic<int> calls[2] = {0, 0};
    std::atomic<int> wrong{0};
    DziWriter writer(dir.path() / "sourced.dzi", staged);
    writer.SetSourceReader(
        [&](int level, int64_t x, int64_t y, int64_t w, int64_t h, void* out) {
          if (level < 0 || level > 1 || x / 64 != (x + w - 1) / 64 || y / 64 != (y + h - 1) / 64) {
            ++wrong;
            return Status::Internal("unexpected source read");
          }
          ++calls[level];
          const std::vector<uint8_t> part = Crop(ref.level(level), info.level_width(level),
                                                 info.bytes_per_pixel(), x, y, w, h);
          std::memcpy(out, part.data(), part.size());
          return Status::Ok();
        },
        2);
    const Status status = ref.Feed({&writer}, 64);
    ASSERT_TRUE(status.ok()) << status.message();
    EXPECT_GT(calls[0].load(), 0);
    EXPECT_GT(calls[1].load(), 0);
    EXPECT_EQ(wrong.load(), 0);
    EXPECT_LE(writer.peak_staged_bytes(), cap);
    DziOptions plain_png;
    plain_png.format = Format::kPng;
    {
      ReferencePyramid plain_ref(info);
      DziWriter plain(dir.path() / "plain_png.dzi", plain_png);
      ASSERT_TRUE(plain_ref.Feed({&plain}, 64).ok());
    }
    EXPECT_TRUE(FilesUnder(dir.path() / "sourced_files") == FilesUnder(dir.path() / "plain_png_files"));
  }
  // A source that fails fails the write, naming what it was reading.
  {
    DziOptions staged;
    staged.max_staged_bytes = 1 << 30;
    staged.stage_after = 0;
    staged.source_after = 0;
    ReferencePyramid ref(info);
    DziWriter writer(dir.path() / "failing.dzi", staged);
    writer.SetSourceReader(
        [](int, int64_t, int64_t, int64_t, int64_t, void*) {
          return Status::IoError("input.tif: tile (3,4): bad JPEG data");
        },
        1);
    const Status status = ref.Feed({&writer}, 64);
    EXPECT_FALSE(status.ok());
    EXPECT_NE(status.message().find("reading level 0 again: input.tif"), std::string::npos)
        << status.message();
    EXPECT_FALSE(fs::exists(dir.path() / "failing.dzi"));
  }
  // And against the reference pixels, with a grid that does not divide the tiles.
  DziOptions staged;
  staged.format = Format::kPng;
  staged.max_staged_bytes = 1 << 30;
  staged.stage_after = 2;
  WriteAndCheck(dir.path() / "odd_grid.dzi", MakeInfo(700, 530, 3), staged, 29);
}

TEST(DziWriterTest, ReplacesAPreviousOutputWhole) {
  TempDir dir;
  const fs::path dzi = dir.path() / "out.dzi";
  WriteAndCheck(dzi, MakeInfo(600, 500, 3), DziOptions{});
  // Smaller image, fewer levels: the old level 10 folder must not survive.
  WriteAndCheck(dzi, MakeInfo(100, 50, 3), DziOptions{});
  EXPECT_EQ(dir.Entries(), (std::vector<std::string>{"out.dzi", "out_files"}));
}

TEST(DziWriterTest, FailureLeavesNoNewOutputAndKeepsThePreviousOne) {
  TempDir dir;
  const fs::path dzi = dir.path() / "out.dzi";
  WriteAndCheck(dzi, MakeInfo(100, 50, 3), DziOptions{});
  const std::string previous = soffit::ReadSmallFile(dzi).value();
  for (const int failing_level : {0, 3}) {
    ReferencePyramid ref(MakeInfo(700, 600, 3));
    ref.InjectReadError(failing_level, 2);
    DziOptions options;
    options.tile_size = 64;
    {
      DziWriter writer(dzi, options);
      const Status status = ref.Feed({&writer});
      EXPECT_EQ(status.code(), StatusCode::kIoError);
      EXPECT_NE(status.message().find("injected"), std::string::npos) << status.message();
    }
    EXPECT_EQ(dir.Entries(), (std::vector<std::string>{"out.dzi", "out_files"}));
    EXPECT_EQ(soffit::ReadSmallFile(dzi).value(), previous);
    EXPECT_TRUE(fs::exists(dir.path() / "out_files" / "6" / "0_0.jpeg"));  // the old level 6
    EXPECT_FALSE(fs::exists(dir.path() / "out_files" / "9"));
  }
  // A folder that does not exist.
  ReferencePyramid ref(MakeInfo(50, 50, 3));
  DziWriter missing(dir.path() / "no_such_folder" / "x.dzi");
  EXPECT_EQ(ref.Feed({&missing}).code(), StatusCode::kIoError);
  EXPECT_EQ(dir.Entries(), (std::vector<std::string>{"out.dzi", "out_files"}));
}

TEST(DziWriterTest, AbandonedWriterLeavesNothing) {
  TempDir dir;
  ReferencePyramid ref(MakeInfo(300, 300, 3));
  {
    DziWriter writer(dir.path() / "out.dzi");
    ASSERT_TRUE(writer.Begin(ref.info(), ref).ok());
  }
  EXPECT_TRUE(dir.Entries().empty());
}

TEST(DziWriterTest, OnePyramidPassFeedsBothWriters) {
  TempDir dir;
  const PyramidInfo info = MakeInfo(900, 700, 4);
  ReferencePyramid ref(info);
  TiffPyramidOptions tiff_options;
  tiff_options.compression = TiffCompression::kDeflate;
  TiffPyramidWriter tiff(dir.path() / "both.tif", tiff_options);
  DziWriter dzi(dir.path() / "both.dzi");
  const Status status = ref.Feed({&tiff, &dzi}, 50);
  ASSERT_TRUE(status.ok()) << status.message();
  EXPECT_EQ(ref.bad_reads(), 0);
  EXPECT_EQ(dir.Entries(), (std::vector<std::string>{"both.dzi", "both.tif", "both_files"}));
  // Level 0 of the TIFF, exactly the reference; the Deep Zoom's full level, close to it.
  const DecodedImage tiff_level0 = ReadWithOiio((dir.path() / "both.tif").string());
  ASSERT_EQ(tiff_level0.error, "");
  EXPECT_TRUE(tiff_level0.pixels == ref.level(0));
  const DecodedImage tile = ReadWithOiio((dir.path() / "both_files" / "10" / "1_1.jpeg").string());
  ASSERT_EQ(tile.error, "");
  EXPECT_EQ(tile.width, 256);
  EXPECT_EQ(tile.height, 256);
}

}  // namespace
}  // namespace soffit
