// Test support for the pyramid writers (tests/io/tiff_pyramid_writer_test.cpp,
// tests/io/dzi_writer_test.cpp): an in-memory pyramid that plays the builder's part, and
// helpers to read outputs back (OpenImageIO) and to run the peers' command-line tools.
//
// ReferencePyramid holds every level of a small synthetic image (level k+1 = 2x2 box mean of
// level k, rounded, edge pixels replicated for odd sizes: the reduction the real builder
// makes) and serves it through the LevelReader interface, refusing reads of rows that were
// not announced yet. Feed() drives one or more sinks the way the builder does: level 0 in
// bands, each reduced level announced as soon as the rows it derives from are, interleaved.
// An error can be injected into the reads of one level.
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
    announced_ = std::make_unique<std::atomic<int64_t>[]>(static_cast<size_t>(n));
    for (int k = 0; k < n; ++k) announced_[k] = 0;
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
    if (y + h > announced_[level].load()) {
      ++bad_reads_;
      return Status::Internal("read of rows not announced yet at level " + std::to_string(level));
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

  // Drives `sinks` through Begin, interleaved RowsReady calls, and Finish, stopping at the
  // first failure as the builder does.
  Status Feed(const std::vector<PyramidSink*>& sinks, int64_t band = 64) {
    for (PyramidSink* s : sinks) SOFFIT_RETURN_IF_ERROR(s->Begin(info_, *this));
    const int n = info_.level_count();
    std::vector<int64_t> rows(static_cast<size_t>(n), 0);
    auto announce = [&](int k, int64_t r) -> Status {
      if (r <= rows[static_cast<size_t>(k)]) return Status::Ok();
      rows[static_cast<size_t>(k)] = r;
      announced_[k] = r;
      for (PyramidSink* s : sinks) SOFFIT_RETURN_IF_ERROR(s->RowsReady(k, r));
      return Status::Ok();
    };
    while (rows[0] < info_.height) {
      SOFFIT_RETURN_IF_ERROR(announce(0, std::min(info_.height, rows[0] + band)));
      for (int k = 1; k < n; ++k) {
        const int64_t above = rows[static_cast<size_t>(k - 1)];
        const int64_t r = above == info_.level_height(k - 1) ? info_.level_height(k) : above / 2;
        SOFFIT_RETURN_IF_ERROR(announce(k, r));
      }
    }
    for (PyramidSink* s : sinks) SOFFIT_RETURN_IF_ERROR(s->Finish());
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

  PyramidInfo info_;
  std::vector<std::vector<uint8_t>> levels_;
  std::unique_ptr<std::atomic<int64_t>[]> announced_;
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
