// Test support for the pyramid writers (tests/io/tiff_pyramid_writer_test.cpp,
// tests/io/dzi_writer_test.cpp): an in-memory pyramid that plays the builder's part, and
// helpers to read outputs back (OpenImageIO) and to run the peers' command-line tools.
//
// ReferencePyramid holds every level of a small synthetic image (level k+1 = 2x2 box mean of
// level k, rounded, edge pixels replicated for odd sizes: the reduction the real builder
// makes) and serves it through the LevelReader interface, with a tile grid of its own,
// refusing reads of tiles not announced yet or already released by every sink. Feed() drives
// one or more tile sinks the way the builder does: level-0 tiles in Z order (or raster
// order), each reduced tile announced as soon as its children are, and checks that every
// sink released every tile exactly once. An error can be injected into the reads of one level.
#pragma once

#include <OpenImageIO/imageio.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <memory>
#include <string>
#include <vector>

#include "io/pyramid_sink.h"

namespace soffit::testing {

// Deterministic texture: gradients, ripples and hashed noise, the kind of content that makes
// JPEG and deflate work for their bytes. Alpha (when present) is 0 outside an ellipse that
// leaves the corners without data, with a soft rim.
inline double TextureValue(int64_t x, int64_t y, int c, int64_t w, int64_t h) {
  uint64_t hash = static_cast<uint64_t>(x) * 0x9E3779B97F4A7C15ull ^
                  static_cast<uint64_t>(y) * 0xC2B2AE3D27D4EB4Full ^ static_cast<uint64_t>(c + 1);
  hash ^= hash >> 29;
  hash *= 0xBF58476D1CE4E5B9ull;
  hash ^= hash >> 32;
  const double noise = static_cast<double>(hash & 0xFFFF) / 65535.0 - 0.5;
  const double u = static_cast<double>(x) / static_cast<double>(std::max<int64_t>(1, w));
  const double v = static_cast<double>(y) / static_cast<double>(std::max<int64_t>(1, h));
  const double ripple =
      std::sin(0.05 * static_cast<double>(x) + 0.9 * c) * std::cos(0.031 * static_cast<double>(y));
  return std::clamp(0.35 + 0.3 * u * (c == 0 ? 1.0 : 0.5) + 0.2 * v + 0.15 * ripple + 0.08 * noise,
                    0.0, 1.0);
}

inline double AlphaValue(int64_t x, int64_t y, int64_t w, int64_t h) {
  const double dx = (static_cast<double>(x) + 0.5) / static_cast<double>(w) - 0.5;
  const double dy = (static_cast<double>(y) + 0.5) / static_cast<double>(h) - 0.5;
  const double r = std::sqrt(dx * dx + dy * dy) / 0.5;  // 1 at the inscribed ellipse
  return std::clamp((1.0 - r) * 20.0, 0.0, 1.0);
}

class ReferencePyramid final : public LevelReader {
 public:
  explicit ReferencePyramid(const PyramidInfo& info) : info_(info) {
    const int n = info.level_count();
    levels_.resize(static_cast<size_t>(n));
    const int64_t bpp = info.bytes_per_pixel();
    levels_[0].resize(static_cast<size_t>(info.width * info.height * bpp));
    for (int64_t y = 0; y < info.height; ++y) {
      for (int64_t x = 0; x < info.width; ++x) {
        for (int c = 0; c < info.channels; ++c) {
          const bool alpha = c == info.channels - 1 && (info.channels == 2 || info.channels == 4);
          const double v = alpha ? AlphaValue(x, y, info.width, info.height)
                                 : TextureValue(x, y, c, info.width, info.height);
          Store(0, (y * info.width + x) * info.channels + c, v);
        }
      }
    }
    for (int k = 1; k < n; ++k) Reduce(k);
    Prepare(64, 1);
  }

  const PyramidInfo& info() const { return info_; }
  const std::vector<uint8_t>& level(int k) const { return levels_[static_cast<size_t>(k)]; }

  // Reads of `level` fail (after `after_reads` good ones) with an IoError.
  void InjectReadError(int level, int after_reads = 0) {
    fail_level_ = level;
    fail_after_ = after_reads;
  }

  Status Read(int level, int64_t x, int64_t y, int64_t w, int64_t h, void* out) const override {
    if (level < 0 || level >= info_.level_count()) return Status::Internal("bad level");
    const int64_t lw = info_.level_width(level);
    const int64_t lh = info_.level_height(level);
    if (x < 0 || y < 0 || w < 1 || h < 1 || x + w > lw || y + h > lh) {
      return Status::Internal("read outside level " + std::to_string(level));
    }
    for (int64_t ty = y / grid_; ty <= (y + h - 1) / grid_; ++ty) {
      for (int64_t tx = x / grid_; tx <= (x + w - 1) / grid_; ++tx) {
        const Tiles& t = tiles_[static_cast<size_t>(level)];
        const int64_t i = ty * t.tiles_x + tx;
        if (!t.announced[i].load()) {
          ++bad_reads_;
          return Status::Internal("read of a tile not announced yet at level " +
                                  std::to_string(level));
        }
        if (t.released[i].load() >= sinks_) {
          ++bad_reads_;
          return Status::Internal("read of a tile every sink released at level " +
                                  std::to_string(level));
        }
      }
    }
    if (level == fail_level_ && reads_of_failing_level_++ >= fail_after_) {
      return Status::IoError("injected read failure at level " + std::to_string(level));
    }
    const int64_t bpp = info_.bytes_per_pixel();
    const uint8_t* src = levels_[static_cast<size_t>(level)].data();
    for (int64_t r = 0; r < h; ++r) {
      std::memcpy(static_cast<uint8_t*>(out) + r * w * bpp, src + ((y + r) * lw + x) * bpp,
                  static_cast<size_t>(w * bpp));
    }
    return Status::Ok();
  }

  // A grid of `grid` pixels, nothing announced, `sinks` sinks to release each tile (Feed
  // does this; the constructor prepares a 64-pixel grid for one sink).
  void Prepare(int grid, int sinks) {
    grid_ = grid;
    sinks_ = sinks;
    const int n = info_.level_count();
    tiles_ = std::vector<Tiles>(static_cast<size_t>(n));
    for (int k = 0; k < n; ++k) {
      Tiles& t = tiles_[static_cast<size_t>(k)];
      t.tiles_x = (info_.level_width(k) + grid - 1) / grid;
      t.tiles_y = (info_.level_height(k) + grid - 1) / grid;
      const size_t count = static_cast<size_t>(t.tiles_x * t.tiles_y);
      t.announced = std::make_unique<std::atomic<bool>[]>(count);
      t.released = std::make_unique<std::atomic<int>[]>(count);
      t.children.assign(count, 0);
    }
    bad_releases_ = 0;
  }

  int tile_size() const override { return grid_; }
  void Release(int level, int64_t tx, int64_t ty) const override {
    const Tiles& t = tiles_[static_cast<size_t>(level)];
    if (tx < 0 || ty < 0 || tx >= t.tiles_x || ty >= t.tiles_y ||
        !t.announced[ty * t.tiles_x + tx]) {
      ++bad_releases_;
      return;
    }
    t.released[ty * t.tiles_x + tx].fetch_add(1);
  }

  // Drives `sinks` (tile sinks) through Begin, TileReady calls in a grid of `grid` pixels,
  // and Finish, stopping at the first failure as the builder does. Level-0 tiles come in Z
  // order (raster order with `raster`), each reduced tile right after its last child. After
  // Finish, every tile must have been released once by each sink (an Internal error if not).
  Status Feed(const std::vector<PyramidSink*>& sinks, int grid = 64, bool raster = false) {
    Prepare(grid, static_cast<int>(sinks.size()));
    for (PyramidSink* s : sinks) {
      if (!s->wants_tiles()) return Status::Internal(s->name() + ": not a tile sink");
    }
    for (PyramidSink* s : sinks) SOFFIT_RETURN_IF_ERROR(s->Begin(info_, *this));
    const int n = info_.level_count();
    // Announces a tile, then every parent it completes.
    auto announce = [&](int k, int64_t tx, int64_t ty) -> Status {
      while (true) {
        Tiles& t = tiles_[static_cast<size_t>(k)];
        t.announced[ty * t.tiles_x + tx] = true;
        for (PyramidSink* s : sinks) SOFFIT_RETURN_IF_ERROR(s->TileReady(k, tx, ty));
        if (k + 1 == n) return Status::Ok();
        Tiles& p = tiles_[static_cast<size_t>(k + 1)];
        const int64_t px = tx / 2, py = ty / 2;
        const int expected = (2 * px + 1 < t.tiles_x ? 2 : 1) * (2 * py + 1 < t.tiles_y ? 2 : 1);
        if (++p.children[static_cast<size_t>(py * p.tiles_x + px)] != expected) {
          return Status::Ok();
        }
        k += 1;
        tx = px;
        ty = py;
      }
    };
    const Tiles& base = tiles_[0];
    if (raster) {
      for (int64_t ty = 0; ty < base.tiles_y; ++ty) {
        for (int64_t tx = 0; tx < base.tiles_x; ++tx) SOFFIT_RETURN_IF_ERROR(announce(0, tx, ty));
      }
    } else {
      int64_t side = 1;
      while (side < std::max(base.tiles_x, base.tiles_y)) side *= 2;
      for (int64_t code = 0; code < side * side; ++code) {
        int64_t tx = 0, ty = 0;
        for (int b = 0; b < 31 && (code >> (2 * b)) != 0; ++b) {
          tx |= ((code >> (2 * b)) & 1) << b;
          ty |= ((code >> (2 * b + 1)) & 1) << b;
        }
        if (tx < base.tiles_x && ty < base.tiles_y) SOFFIT_RETURN_IF_ERROR(announce(0, tx, ty));
      }
    }
    for (PyramidSink* s : sinks) SOFFIT_RETURN_IF_ERROR(s->Finish());
    int64_t wrong = bad_releases_.load();
    for (const Tiles& t : tiles_) {
      for (int64_t i = 0; i < t.tiles_x * t.tiles_y; ++i) wrong += t.released[i] != sinks_;
    }
    if (wrong != 0) {
      return Status::Internal(std::to_string(wrong) +
                              " tiles not released exactly once by every sink");
    }
    return Status::Ok();
  }

  int64_t bad_reads() const { return bad_reads_.load(); }

  // Sample i of level k as a double on the sample type's scale (0..255, 0..65535, 0..1).
  double Sample(int k, int64_t i) const {
    const uint8_t* p = levels_[static_cast<size_t>(k)].data();
    switch (info_.sample) {
      case SampleType::kUint8:
        return p[i];
      case SampleType::kUint16:
        return reinterpret_cast<const uint16_t*>(p)[i];
      case SampleType::kFloat32:
        return reinterpret_cast<const float*>(p)[i];
    }
    return 0;
  }

 private:
  void Store(int k, int64_t i, double unit) {
    uint8_t* p = levels_[static_cast<size_t>(k)].data();
    switch (info_.sample) {
      case SampleType::kUint8:
        p[i] = static_cast<uint8_t>(std::lround(unit * 255));
        break;
      case SampleType::kUint16:
        reinterpret_cast<uint16_t*>(p)[i] = static_cast<uint16_t>(std::lround(unit * 65535));
        break;
      case SampleType::kFloat32:
        reinterpret_cast<float*>(p)[i] = static_cast<float>(unit);
        break;
    }
  }

  void Reduce(int k) {
    const int64_t pw = info_.level_width(k - 1);
    const int64_t ph = info_.level_height(k - 1);
    const int64_t w = info_.level_width(k);
    const int64_t h = info_.level_height(k);
    const int ch = info_.channels;
    levels_[static_cast<size_t>(k)].resize(static_cast<size_t>(w * h * info_.bytes_per_pixel()));
    uint8_t* dst = levels_[static_cast<size_t>(k)].data();
    for (int64_t y = 0; y < h; ++y) {
      const int64_t y0 = 2 * y;
      const int64_t y1 = std::min(ph - 1, 2 * y + 1);
      for (int64_t x = 0; x < w; ++x) {
        const int64_t x0 = 2 * x;
        const int64_t x1 = std::min(pw - 1, 2 * x + 1);
        for (int c = 0; c < ch; ++c) {
          auto at = [&](int64_t yy, int64_t xx) { return Sample(k - 1, (yy * pw + xx) * ch + c); };
          const double sum = at(y0, x0) + at(y0, x1) + at(y1, x0) + at(y1, x1);
          const int64_t i = (y * w + x) * ch + c;
          switch (info_.sample) {
            case SampleType::kUint8:
              dst[i] = static_cast<uint8_t>((static_cast<int>(sum) + 2) / 4);
              break;
            case SampleType::kUint16:
              reinterpret_cast<uint16_t*>(dst)[i] =
                  static_cast<uint16_t>((static_cast<int64_t>(sum) + 2) / 4);
              break;
            case SampleType::kFloat32:
              reinterpret_cast<float*>(dst)[i] = static_cast<float>(sum / 4);
              break;
          }
        }
      }
    }
  }

  struct Tiles {
    int64_t tiles_x = 0;
    int64_t tiles_y = 0;
    std::unique_ptr<std::atomic<bool>[]> announced;
    std::unique_ptr<std::atomic<int>[]> released;
    std::vector<int> children;  // of this level's tiles announced so far
  };

  PyramidInfo info_;
  std::vector<std::vector<uint8_t>> levels_;
  int grid_ = 64;
  int sinks_ = 0;
  std::vector<Tiles> tiles_;
  mutable std::atomic<int64_t> bad_releases_{0};
  int fail_level_ = -1;
  int fail_after_ = 0;
  mutable std::atomic<int> reads_of_failing_level_{0};
  mutable std::atomic<int64_t> bad_reads_{0};
};

// The reference as a viewer of a format without alpha sees it: 8-bit, alpha flattened onto
// `background` exactly as io/tile_pixels.h does it.
inline std::vector<uint8_t> Flattened(const ReferencePyramid& ref, int k,
                                      const uint8_t background[3]) {
  const PyramidInfo& info = ref.info();
  const std::vector<uint8_t>& src = ref.level(k);
  if (info.channels == 1 || info.channels == 3) return src;
  const int colour = info.channels - 1;
  const int64_t n = info.level_width(k) * info.level_height(k);
  std::vector<uint8_t> out(static_cast<size_t>(n * colour));
  for (int64_t i = 0; i < n; ++i) {
    const uint32_t a = src[static_cast<size_t>(i * info.channels + colour)];
    for (int c = 0; c < colour; ++c) {
      const uint32_t v =
          src[static_cast<size_t>(i * info.channels + c)] * a + background[c] * (255 - a);
      out[static_cast<size_t>(i * colour + c)] = static_cast<uint8_t>((v + 127) / 255);
    }
  }
  return out;
}

// The w x h block at (x, y) of a level stored as rows of level_w pixels of pixel_bytes bytes.
inline std::vector<uint8_t> Crop(const std::vector<uint8_t>& level, int64_t level_w,
                                 int64_t pixel_bytes, int64_t x, int64_t y, int64_t w, int64_t h) {
  std::vector<uint8_t> out(static_cast<size_t>(w * h * pixel_bytes));
  for (int64_t r = 0; r < h; ++r) {
    std::memcpy(out.data() + r * w * pixel_bytes,
                level.data() + ((y + r) * level_w + x) * pixel_bytes,
                static_cast<size_t>(w * pixel_bytes));
  }
  return out;
}

inline double Psnr(const uint8_t* a, const uint8_t* b, int64_t n) {
  double sse = 0;
  for (int64_t i = 0; i < n; ++i) {
    const double d = static_cast<double>(a[i]) - static_cast<double>(b[i]);
    sse += d * d;
  }
  if (sse == 0) return 99.0;
  return 10.0 * std::log10(255.0 * 255.0 * static_cast<double>(n) / sse);
}

// A fresh folder under the system's temporary folder, removed with everything in it.
class TempDir {
 public:
  TempDir() {
    path_ = std::filesystem::temp_directory_path() /
            ("soffit_writer_test_" + std::to_string(::getpid()) + "_" + std::to_string(counter_++));
    std::filesystem::remove_all(path_);
    std::filesystem::create_directories(path_);
  }
  ~TempDir() { std::filesystem::remove_all(path_); }
  TempDir(const TempDir&) = delete;
  TempDir& operator=(const TempDir&) = delete;
  const std::filesystem::path& path() const { return path_; }
  // File names directly in the folder, sorted.
  std::vector<std::string> Entries() const {
    std::vector<std::string> names;
    for (const auto& e : std::filesystem::directory_iterator(path_)) {
      names.push_back(e.path().filename().string());
    }
    std::sort(names.begin(), names.end());
    return names;
  }

 private:
  static inline int counter_ = 0;
  std::filesystem::path path_;
};

inline bool HaveTool(const std::string& name) {
  return std::system(("command -v " + name + " > /dev/null 2>&1").c_str()) == 0;
}

struct CommandResult {
  int exit_code = -1;
  std::string output;  // stdout and stderr
};

inline CommandResult RunCommand(const std::string& command) {
  CommandResult result;
  FILE* pipe = ::popen((command + " 2>&1").c_str(), "r");
  if (pipe == nullptr) return result;
  char buffer[4096];
  size_t n;
  while ((n = std::fread(buffer, 1, sizeof(buffer), pipe)) > 0) result.output.append(buffer, n);
  const int status = ::pclose(pipe);
  result.exit_code = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  return result;
}

// A quoted shell word.
inline std::string Quote(const std::string& s) {
  std::string q = "'";
  for (char c : s) q += c == '\'' ? std::string("'\\''") : std::string(1, c);
  return q + "'";
}

struct DecodedImage {
  int width = 0;
  int height = 0;
  int channels = 0;
  std::vector<uint8_t> pixels;  // native sample type, interleaved
  std::string error;
};

// Decodes one subimage of a file with OpenImageIO, in the file's own sample type, alpha left
// unassociated as stored (OpenImageIO would otherwise premultiply it).
inline DecodedImage ReadWithOiio(const std::string& path, int subimage = 0) {
  DecodedImage image;
  OIIO::ImageSpec config;
  config.attribute("oiio:UnassociatedAlpha", 1);
  auto in = OIIO::ImageInput::open(path, &config);
  if (!in) {
    image.error = "OpenImageIO cannot open " + path + ": " + OIIO::geterror();
    return image;
  }
  if (!in->seek_subimage(subimage, 0)) {
    image.error = "no subimage " + std::to_string(subimage);
    return image;
  }
  const OIIO::ImageSpec& spec = in->spec();
  image.width = spec.width;
  image.height = spec.height;
  image.channels = spec.nchannels;
  image.pixels.resize(spec.image_bytes());
  if (!in->read_image(subimage, 0, 0, spec.nchannels, spec.format, image.pixels.data())) {
    image.error = "OpenImageIO cannot read " + path + ": " + in->geterror();
  }
  return image;
}

inline int OiioSubimages(const std::string& path) {
  auto in = OIIO::ImageInput::open(path);
  if (!in) return 0;
  int n = 0;
  while (in->seek_subimage(n, 0)) ++n;
  return n;
}

}  // namespace soffit::testing
