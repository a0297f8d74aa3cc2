#include "io/tiff_pyramid_writer.h"

#include <fcntl.h>
#include <tbb/enumerable_thread_specific.h>
#include <tbb/info.h>
#include <tiffio.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cstdarg>
#include <cstdio>
#include <cstring>
#include <limits>
#include <mutex>
#include <sstream>
#include <vector>

#include "io/atomic_file.h"
#include "io/fd_io.h"
#include "io/jpeg_codec.h"
#include "io/tile_grid_tracker.h"
#include "io/tile_job_runner.h"
#include "io/tile_pixels.h"

namespace soffit {
namespace {

// Classic TIFF addresses 4 GiB; keep a margin for directories and the last tile's overrun.
constexpr int64_t kClassicTiffLimit = (int64_t{1} << 32) - (int64_t{64} << 20);

struct SpoolEntry {
  uint64_t offset = 0;
  uint32_t size = 0;
};

struct LevelState {
  int64_t width = 0;
  int64_t height = 0;
  int64_t tiles_x = 0;
  int64_t tiles_y = 0;
  std::vector<SpoolEntry> spool;  // reduced levels: where each tile's bytes wait
};

int StoredChannels(const PyramidInfo& info, TiffCompression c) {
  const bool has_alpha = info.channels == 2 || info.channels == 4;
  return c == TiffCompression::kJpeg && has_alpha ? info.channels - 1 : info.channels;
}

int CompressionTag(TiffCompression c) {
  switch (c) {
    case TiffCompression::kJpeg:
      return COMPRESSION_JPEG;
    case TiffCompression::kDeflate:
      return COMPRESSION_ADOBE_DEFLATE;
    case TiffCompression::kZstd:
      return COMPRESSION_ZSTD;
    case TiffCompression::kNone:
      return COMPRESSION_NONE;
  }
  return COMPRESSION_NONE;
}

const char* OmePixelType(SampleType t) {
  return t == SampleType::kUint8 ? "uint8" : t == SampleType::kUint16 ? "uint16" : "float";
}

std::string XmlEscaped(const std::string& text) {
  std::string out;
  for (const char c : text) {
    switch (c) {
      case '&':
        out += "&amp;";
        break;
      case '<':
        out += "&lt;";
        break;
      case '>':
        out += "&gt;";
        break;
      case '"':
        out += "&quot;";
        break;
      default:
        out += c;
    }
  }
  return out;
}

}  // namespace

Status TiffPyramidOptions::Check() const {
  const std::string where = "TIFF pyramid options: ";
  if (level0_stripe < 0) {
    return Status::Invalid(where + "level0_stripe: must be 0 or more, got " +
                           std::to_string(level0_stripe));
  }
  if (tile_size < 16 || tile_size > 4096 || tile_size % 16 != 0) {
    return Status::Invalid(where + "tile_size: must be a multiple of 16 in [16, 4096], got " +
                           std::to_string(tile_size));
  }
  if (jpeg_quality < 1 || jpeg_quality > 100) {
    return Status::Invalid(where + "jpeg_quality: must be in [1, 100], got " +
                           std::to_string(jpeg_quality));
  }
  if (deflate_level < 1 || deflate_level > 12) {
    return Status::Invalid(where + "deflate_level: must be in [1, 12], got " +
                           std::to_string(deflate_level));
  }
  if (zstd_level < 1 || zstd_level > 22) {
    return Status::Invalid(where + "zstd_level: must be in [1, 22], got " +
                           std::to_string(zstd_level));
  }
  if (tokens < 0) return Status::Invalid(where + "tokens: must be >= 0 (0: automatic)");
  if (max_queued_tiles < 1) return Status::Invalid(where + "max_queued_tiles: must be >= 1");
  return Status::Ok();
}

int TiffPyramidWriter::LevelsToWrite(const PyramidInfo& info, int tile_size) {
  int n = 1;
  while (n < info.level_count() &&
         (info.level_width(n - 1) > tile_size || info.level_height(n - 1) > tile_size)) {
    ++n;
  }
  return n;
}

int TiffPyramidWriter::LevelsToWrite(const PyramidInfo& info, const TiffPyramidOptions& options) {
  return options.flat ? 1 : LevelsToWrite(info, options.tile_size);
}

int64_t TiffPyramidWriter::EstimateBytes(const PyramidInfo& info,
                                         const TiffPyramidOptions& options) {
  const int64_t ts = options.tile_size;
  const int64_t pixel_bytes =
      StoredChannels(info, options.compression) * int64_t{BytesPerSample(info.sample)};
  const int n = LevelsToWrite(info, options);
  int64_t raw = 0;
  int64_t tiles = 0;
  for (int level = 0; level < n; ++level) {
    const int64_t t =
        ((info.level_width(level) + ts - 1) / ts) * ((info.level_height(level) + ts - 1) / ts);
    tiles += t;
    raw += t * ts * ts * pixel_bytes;
  }
  // JPEG's worst case is noise. Measured with libjpeg-turbo on uniform noise tiles, the
  // stream is 0.25 (RGB, 4:2:0) / 0.67 (grey) of the raw bytes at quality 85, 0.30 / 0.79 at
  // 90, 0.66 / 1.58 at 100; the factors below bound those with a margin. Lossless codecs can
  // exceed the raw size slightly on incompressible data.
  int64_t data = raw + raw / 100;
  if (options.compression == TiffCompression::kJpeg) {
    const bool grey = StoredChannels(info, options.compression) == 1;
    const double factor = options.jpeg_quality <= 90 ? (grey ? 0.9 : 0.4) : (grey ? 1.7 : 0.75);
    data = static_cast<int64_t>(static_cast<double>(raw) * factor);
  }
  return data + tiles * 16 + n * 4096 + 65536;
}

class TiffPyramidWriter::Impl final : public TileJobHandler {
 public:
  Impl(std::filesystem::path path, TiffPyramidOptions options)
      : path_(std::move(path)), options_(options) {}

  ~Impl() override {
    runner_.reset();  // joins the worker before the file and buffers go
    if (tif_ != nullptr) TIFFClose(tif_);
    if (spool_fd_ >= 0) ::close(spool_fd_);
    // file_ (an uncommitted AtomicFile) removes the temporary.
  }

  Status Begin(const PyramidInfo& info, const LevelReader& reader);
  Status TileReady(int level, int64_t tx, int64_t ty);
  Status Finish();

  Status EncodeTile(const TileJob& job, std::vector<uint8_t>* encoded) override;
  Status WriteTile(const TileJob& job, const std::vector<uint8_t>& encoded) override;

  static int OnTiffError(TIFF*, void* user_data, const char* module, const char* fmt, va_list ap) {
    auto* self = static_cast<Impl*>(user_data);
    char buffer[1024];
    std::vsnprintf(buffer, sizeof(buffer), fmt, ap);
    std::lock_guard<std::mutex> lock(self->tiff_error_mu_);
    if (self->tiff_error_.empty()) self->tiff_error_ = std::string(module) + ": " + buffer;
    return 1;  // handled: keep libtiff's global handler (stderr) quiet
  }

  // Warnings (e.g. about tags a reader may not know) are no failure; a library stays quiet.
  static int OnTiffWarning(TIFF*, void*, const char*, const char*, va_list) { return 1; }

  const std::filesystem::path& path() const { return path_; }
  const TiffPyramidOptions& options() const { return options_; }
  int64_t backlog() const { return runner_ != nullptr ? runner_->pending() : 0; }
  bool bigtiff() const { return bigtiff_; }
  int levels() const { return static_cast<int>(levels_.size()); }

 private:
  struct Scratch {
    std::unique_ptr<TiffTileEncoder> encoder;
    std::vector<uint8_t> read;
    std::vector<uint8_t> tile;
  };

  // WriteBehind's status with the file's name.
  Status Synced(const Status& status) const {
    if (status.ok()) return status;
    return Status::IoError(path_.string() + ": " + status.message());
  }
  Status TiffFailure(const std::string& what) {
    std::lock_guard<std::mutex> lock(tiff_error_mu_);
    std::string message = path_.string() + ": " + what;
    if (!tiff_error_.empty()) message += " (libtiff: " + tiff_error_ + ")";
    if (!bigtiff_ && tiff_error_.find("Maximum TIFF file size") != std::string::npos) {
      message += "; write BigTIFF (bigtiff = always)";
    }
    return Status::IoError(message);
  }
  Status SetDirectoryTags(int level);
  std::string OmeXml() const;
  Status CopySpooledLevel(int level);

  const std::filesystem::path path_;
  const TiffPyramidOptions options_;
  PyramidInfo info_;
  const LevelReader* reader_ = nullptr;
  TiffTileFormat format_;
  bool flatten_alpha_ = false;
  bool bigtiff_ = false;
  bool begun_ = false;
  bool finished_ = false;
  std::vector<LevelState> levels_;
  std::unique_ptr<TileGridTracker> tracker_;  // output level k = pyramid level k
  std::vector<OutputTile> ready_;             // scratch of TileReady
  std::vector<TileJob> jobs_;                 // scratch of TileReady
  std::vector<uint8_t> jpeg_tables_;

  std::unique_ptr<AtomicFile> file_;
  TIFF* tif_ = nullptr;
  int spool_fd_ = -1;
  uint64_t spool_end_ = 0;  // touched by WriteTile (serial) and Finish (after Drain)
  // Level-0 tiles go into the file in a fixed order (level0_order_: tile indices), so the
  // bytes do not depend on the order tiles complete in: the next place in it due, and tiles
  // that came early wait in the spool.
  std::vector<uint32_t> level0_order_;
  int64_t next_level0_ = 0;
  std::vector<uint8_t> early_;  // read-back buffer for those, WriteTile only
  // The output's pages go to the disk as they are written, so Commit's fsync waits for the
  // last few megabytes only (WriteTile, then Finish: one thread at a time).
  WriteBehind write_behind_;
  std::mutex tiff_error_mu_;
  std::string tiff_error_;

  tbb::enumerable_thread_specific<Scratch> scratch_;
  std::unique_ptr<TileJobRunner> runner_;
};

Status TiffPyramidWriter::Impl::Begin(const PyramidInfo& info, const LevelReader& reader) {
  const std::string where = path_.string() + ": ";
  if (begun_) return Status::Internal(where + "Begin() called twice");
  begun_ = true;
  SOFFIT_RETURN_IF_ERROR(options_.Check());
  if (info.width < 1 || info.height < 1 ||
      std::max(info.width, info.height) > std::numeric_limits<uint32_t>::max()) {
    return Status::Invalid(where + "size: TIFF needs 1 to 2^32-1 pixels a side, got " +
                           std::to_string(info.width) + "x" + std::to_string(info.height));
  }
  if (info.channels < 1 || info.channels > 4) {
    return Status::Invalid(where + "channels: must be 1 to 4, got " +
                           std::to_string(info.channels));
  }
  if (options_.compression == TiffCompression::kJpeg && info.sample != SampleType::kUint8) {
    return Status::Invalid(where +
                           "compression: JPEG stores 8-bit samples only; use deflate, "
                           "zstd or none for 16-bit or float images");
  }
  if (reader.tile_size() < 1) {
    return Status::Internal(where + "the level reader has no tile grid (tile_size() == 0)");
  }
  info_ = info;
  reader_ = &reader;

  format_.compression = options_.compression;
  format_.tile_size = options_.tile_size;
  format_.channels = StoredChannels(info, options_.compression);
  format_.bytes_per_sample = BytesPerSample(info.sample);
  format_.predictor = options_.predictor && info.sample != SampleType::kFloat32 &&
                      (options_.compression == TiffCompression::kDeflate ||
                       options_.compression == TiffCompression::kZstd);
  format_.level = options_.compression == TiffCompression::kJpeg      ? options_.jpeg_quality
                  : options_.compression == TiffCompression::kDeflate ? options_.deflate_level
                                                                      : options_.zstd_level;
  flatten_alpha_ = format_.channels != info.channels;

  const int64_t ts = options_.tile_size;
  levels_.resize(static_cast<size_t>(LevelsToWrite(info, options_)));
  for (size_t k = 0; k < levels_.size(); ++k) {
    LevelState& l = levels_[k];
    l.width = info.level_width(static_cast<int>(k));
    l.height = info.level_height(static_cast<int>(k));
    l.tiles_x = (l.width + ts - 1) / ts;
    l.tiles_y = (l.height + ts - 1) / ts;
    l.spool.resize(static_cast<size_t>(l.tiles_x * l.tiles_y));
  }
  {
    // Level 0's order in the file: row by row within each stripe of level0_stripe pixels,
    // stripe by stripe; a tile belongs to the stripe of its last column.
    const LevelState& l0 = levels_[0];
    const int64_t stripe = options_.level0_stripe > 0 ? options_.level0_stripe : l0.width;
    const auto stripe_of = [&](int64_t col) {
      return (std::min((col + 1) * ts, l0.width) - 1) / stripe;
    };
    level0_order_.clear();
    level0_order_.reserve(static_cast<size_t>(l0.tiles_x * l0.tiles_y));
    for (int64_t c0 = 0; c0 < l0.tiles_x;) {
      int64_t c1 = c0 + 1;
      while (c1 < l0.tiles_x && stripe_of(c1) == stripe_of(c0)) ++c1;
      for (int64_t row = 0; row < l0.tiles_y; ++row) {
        for (int64_t col = c0; col < c1; ++col) {
          level0_order_.push_back(static_cast<uint32_t>(row * l0.tiles_x + col));
        }
      }
      c0 = c1;
    }
  }
  std::vector<std::pair<int64_t, int64_t>> sizes;
  for (int k = 0; k < info.level_count(); ++k) {
    sizes.emplace_back(info.level_width(k), info.level_height(k));
  }
  tracker_ = std::make_unique<TileGridTracker>(reader.tile_size(), sizes);
  for (int k = 0; k < levels(); ++k) tracker_->AddOutput(k, options_.tile_size, 0);

  switch (options_.bigtiff) {
    case TiffPyramidOptions::BigTiff::kAlways:
      bigtiff_ = true;
      break;
    case TiffPyramidOptions::BigTiff::kNever:
      bigtiff_ = false;
      break;
    case TiffPyramidOptions::BigTiff::kAuto:
      bigtiff_ = EstimateBytes(info, options_) > kClassicTiffLimit;
      break;
  }

  if (options_.compression == TiffCompression::kJpeg) {
    Result<std::vector<uint8_t>> tables =
        JpegEncoder::TablesStream(options_.jpeg_quality, format_.channels);
    if (!tables.ok()) return Status::Internal(where + tables.status().message());
    jpeg_tables_ = std::move(tables).value();
  }

  file_ = std::make_unique<AtomicFile>(path_);
  TIFFOpenOptions* open_options = TIFFOpenOptionsAlloc();
  TIFFOpenOptionsSetErrorHandlerExtR(open_options, &Impl::OnTiffError, this);
  TIFFOpenOptionsSetWarningHandlerExtR(open_options, &Impl::OnTiffWarning, nullptr);
  tif_ = TIFFOpenExt(file_->temp_path().c_str(), bigtiff_ ? "w8" : "w", open_options);
  TIFFOpenOptionsFree(open_options);
  if (tif_ == nullptr) return TiffFailure("cannot create the output file");

  {
    // The spool is unlinked at once: it vanishes with the process whatever happens.
    const std::string spool_path = file_->temp_path().string() + ".levels";
    spool_fd_ = ::open(spool_path.c_str(), O_RDWR | O_CREAT | O_TRUNC | O_CLOEXEC, 0600);
    if (spool_fd_ < 0) {
      return Status::IoError(where + "cannot create the level spool " + spool_path + ": " +
                             std::strerror(errno));
    }
    ::unlink(spool_path.c_str());
  }
  SOFFIT_RETURN_IF_ERROR(SetDirectoryTags(0));

  const int tokens =
      options_.tokens > 0 ? options_.tokens : 2 * std::max(1, tbb::info::default_concurrency());
  runner_ = std::make_unique<TileJobRunner>(this, tokens, options_.max_queued_tiles);
  return Status::Ok();
}

Status TiffPyramidWriter::Impl::SetDirectoryTags(int level) {
  const LevelState& l = levels_[static_cast<size_t>(level)];
  TIFF* t = tif_;
  bool ok = true;
  auto set = [&ok](int result) { ok = ok && result == 1; };
  const bool jpeg = options_.compression == TiffCompression::kJpeg;
  const int channels = format_.channels;

  set(TIFFSetField(t, TIFFTAG_SUBFILETYPE, level > 0 ? uint32_t{FILETYPE_REDUCEDIMAGE} : 0u));
  set(TIFFSetField(t, TIFFTAG_IMAGEWIDTH, static_cast<uint32_t>(l.width)));
  set(TIFFSetField(t, TIFFTAG_IMAGELENGTH, static_cast<uint32_t>(l.height)));
  set(TIFFSetField(t, TIFFTAG_TILEWIDTH, static_cast<uint32_t>(options_.tile_size)));
  set(TIFFSetField(t, TIFFTAG_TILELENGTH, static_cast<uint32_t>(options_.tile_size)));
  set(TIFFSetField(t, TIFFTAG_BITSPERSAMPLE, 8 * format_.bytes_per_sample));
  set(TIFFSetField(t, TIFFTAG_SAMPLESPERPIXEL, channels));
  set(TIFFSetField(t, TIFFTAG_SAMPLEFORMAT,
                   info_.sample == SampleType::kFloat32 ? SAMPLEFORMAT_IEEEFP : SAMPLEFORMAT_UINT));
  set(TIFFSetField(t, TIFFTAG_PLANARCONFIG, PLANARCONFIG_CONTIG));
  // The codec first: libtiff's JPEG codec intercepts Photometric.
  set(TIFFSetField(t, TIFFTAG_COMPRESSION, CompressionTag(options_.compression)));
  if (jpeg && channels == 3) {
    set(TIFFSetField(t, TIFFTAG_PHOTOMETRIC, PHOTOMETRIC_YCBCR));
    set(TIFFSetField(t, TIFFTAG_YCBCRSUBSAMPLING, 2, 2));
    float reference_black_white[6] = {0.f, 255.f, 128.f, 255.f, 128.f, 255.f};
    set(TIFFSetField(t, TIFFTAG_REFERENCEBLACKWHITE, reference_black_white));
  } else {
    set(TIFFSetField(t, TIFFTAG_PHOTOMETRIC,
                     channels >= 3 ? PHOTOMETRIC_RGB : PHOTOMETRIC_MINISBLACK));
  }
  if (jpeg) {
    set(TIFFSetField(t, TIFFTAG_JPEGTABLES, static_cast<uint32_t>(jpeg_tables_.size()),
                     jpeg_tables_.data()));
  }
  if (format_.predictor) set(TIFFSetField(t, TIFFTAG_PREDICTOR, PREDICTOR_HORIZONTAL));
  if (channels == 2 || channels == 4) {
    uint16_t extra = EXTRASAMPLE_UNASSALPHA;
    set(TIFFSetField(t, TIFFTAG_EXTRASAMPLES, 1, &extra));
  }
  if (info_.mm_per_pixel > 0) {
    // Pixels per centimetre: 10 mm / (mm per pixel), and each level's pixels are twice as big.
    const double per_cm = 10.0 / info_.mm_per_pixel / static_cast<double>(int64_t{1} << level);
    set(TIFFSetField(t, TIFFTAG_RESOLUTIONUNIT, RESUNIT_CENTIMETER));
    set(TIFFSetField(t, TIFFTAG_XRESOLUTION, per_cm));
    set(TIFFSetField(t, TIFFTAG_YRESOLUTION, per_cm));
  }
  set(TIFFSetField(t, TIFFTAG_SOFTWARE, "soffit"));
  if (level == 0 && options_.layout == TiffPyramidOptions::Layout::kSubIfd) {
    if (levels_.size() > 1) {
      // Placeholders: libtiff fills in the offsets as the next directories are written.
      std::vector<uint64_t> offsets(levels_.size() - 1, 0);
      set(TIFFSetField(t, TIFFTAG_SUBIFD, static_cast<int>(offsets.size()), offsets.data()));
    }
    if (options_.ome_xml) set(TIFFSetField(t, TIFFTAG_IMAGEDESCRIPTION, OmeXml().c_str()));
  }
  if (!ok) return TiffFailure("cannot set the tags of level " + std::to_string(level));
  return Status::Ok();
}

std::string TiffPyramidWriter::Impl::OmeXml() const {
  std::ostringstream xml;
  xml.precision(17);
  xml << "<?xml version=\"1.0\" encoding=\"UTF-8\"?>"
      << "<OME xmlns=\"http://www.openmicroscopy.org/Schemas/OME/2016-06\""
      << " xmlns:xsi=\"http://www.w3.org/2001/XMLSchema-instance\""
      << " xsi:schemaLocation=\"http://www.openmicroscopy.org/Schemas/OME/2016-06"
      << " http://www.openmicroscopy.org/Schemas/OME/2016-06/ome.xsd\" Creator=\"soffit\">"
      << "<Image ID=\"Image:0\" Name=\"" << XmlEscaped(path_.stem().string()) << "\">"
      << "<Pixels ID=\"Pixels:0\" DimensionOrder=\"XYCZT\" Type=\"" << OmePixelType(info_.sample)
      << "\" SizeX=\"" << info_.width << "\" SizeY=\"" << info_.height << "\" SizeC=\""
      << format_.channels << "\" SizeZ=\"1\" SizeT=\"1\" Interleaved=\"true\"";
  if (info_.mm_per_pixel > 0) {
    xml << " PhysicalSizeX=\"" << info_.mm_per_pixel << "\" PhysicalSizeXUnit=\"mm\""
        << " PhysicalSizeY=\"" << info_.mm_per_pixel << "\" PhysicalSizeYUnit=\"mm\"";
  }
  xml << "><Channel ID=\"Channel:0:0\" SamplesPerPixel=\"" << format_.channels << "\"/>"
      << "<TiffData IFD=\"0\" PlaneCount=\"1\"/></Pixels></Image></OME>";
  return xml.str();
}

Status TiffPyramidWriter::Impl::TileReady(int level, int64_t tx, int64_t ty) {
  if (!begun_ || finished_ || runner_ == nullptr) {
    return Status::Internal(path_.string() + ": TileReady() outside Begin()..Finish()");
  }
  return SubmitCompletedTiles(path_.string(), level, tx, ty, tracker_.get(), *reader_,
                              runner_.get(), &ready_, &jobs_);
}

Status TiffPyramidWriter::Impl::EncodeTile(const TileJob& job, std::vector<uint8_t>* encoded) {
  const LevelState& l = levels_[static_cast<size_t>(job.level)];
  const int ts = options_.tile_size;
  const int64_t x = job.col * ts;
  const int64_t y = job.row * ts;
  const int w = static_cast<int>(std::min<int64_t>(ts, l.width - x));
  const int h = static_cast<int>(std::min<int64_t>(ts, l.height - y));
  Scratch& s = scratch_.local();
  if (s.encoder == nullptr) s.encoder = std::make_unique<TiffTileEncoder>(format_);
  s.tile.resize(static_cast<size_t>(format_.tile_bytes()));
  const bool whole = w == ts && h == ts && !flatten_alpha_;
  // A whole tile stored as it is (no compression, no predictor) is its own encoding: read
  // straight into it, one copy of the output fewer.
  const bool stored = whole && format_.compression == TiffCompression::kNone && !format_.predictor;
  uint8_t* target = s.tile.data();
  if (stored) {
    encoded->resize(static_cast<size_t>(format_.tile_bytes()));
    target = encoded->data();
  } else if (!whole) {
    s.read.resize(static_cast<size_t>(int64_t{w} * h * info_.bytes_per_pixel()));
    target = s.read.data();
  }
  Status read = reader_->Read(job.level, x, y, w, h, target);
  if (!read.ok()) {
    return Status(read.code(), path_.string() + ": reading level " + std::to_string(job.level) +
                                   ": " + read.message());
  }
  // Read once: the grid tiles no other TIFF tile needs are free while this one encodes.
  tracker_->OutputTileRead(
      {job.level, job.col, job.row},
      [this](int level, int64_t gx, int64_t gy) { reader_->Release(level, gx, gy); });
  if (stored) return Status::Ok();
  if (!whole) {
    if (flatten_alpha_) {
      FlattenAlpha(s.read.data(), int64_t{w} * h, info_.channels, options_.background,
                   s.read.data());
    }
    PadTile(s.read.data(), w, h, format_.channels * format_.bytes_per_sample, ts, ts,
            s.tile.data());
  }
  Status status = s.encoder->Encode(s.tile.data(), encoded);
  if (!status.ok()) return Status(status.code(), path_.string() + ": " + status.message());
  return Status::Ok();
}

Status TiffPyramidWriter::Impl::WriteTile(const TileJob& job, const std::vector<uint8_t>& encoded) {
  LevelState& l = levels_[static_cast<size_t>(job.level)];
  const int64_t index = job.row * l.tiles_x + job.col;
  if (job.level == 0 && index == level0_order_[static_cast<size_t>(next_level0_)]) {
    const tmsize_t size = static_cast<tmsize_t>(encoded.size());
    if (TIFFWriteRawTile(tif_, static_cast<uint32_t>(index), const_cast<uint8_t*>(encoded.data()),
                         size) != size) {
      return TiffFailure("cannot write a level-0 tile");
    }
    SOFFIT_RETURN_IF_ERROR(Synced(write_behind_.Wrote(TIFFFileno(tif_), size)));
    // Then the tiles that came early and waited for this one.
    for (++next_level0_; next_level0_ < static_cast<int64_t>(level0_order_.size());
         ++next_level0_) {
      const uint32_t next = level0_order_[static_cast<size_t>(next_level0_)];
      const SpoolEntry& e = l.spool[next];
      if (e.size == 0) break;
      early_.resize(e.size);
      Status status = PreadAll(spool_fd_, early_.data(), e.size, e.offset);
      if (!status.ok()) {
        return Status::IoError(path_.string() + ": level spool: " + status.message());
      }
      if (TIFFWriteRawTile(tif_, next, early_.data(), static_cast<tmsize_t>(e.size)) !=
          static_cast<tmsize_t>(e.size)) {
        return TiffFailure("cannot write a level-0 tile");
      }
      SOFFIT_RETURN_IF_ERROR(Synced(write_behind_.Wrote(TIFFFileno(tif_), e.size)));
    }
    return Status::Ok();
  }
  // A reduced level's tile, or a level-0 tile that came before its turn.
  Status status = PwriteAll(spool_fd_, encoded.data(), encoded.size(), spool_end_);
  if (!status.ok()) return Status::IoError(path_.string() + ": level spool: " + status.message());
  l.spool[static_cast<size_t>(index)] = {spool_end_, static_cast<uint32_t>(encoded.size())};
  spool_end_ += encoded.size();
  return Status::Ok();
}

Status TiffPyramidWriter::Impl::CopySpooledLevel(int level) {
  SOFFIT_RETURN_IF_ERROR(SetDirectoryTags(level));
  const LevelState& l = levels_[static_cast<size_t>(level)];
  std::vector<uint8_t> buffer;
  for (size_t i = 0; i < l.spool.size(); ++i) {
    const SpoolEntry& e = l.spool[i];
    buffer.resize(e.size);
    Status status = PreadAll(spool_fd_, buffer.data(), e.size, e.offset);
    if (!status.ok()) return Status::IoError(path_.string() + ": level spool: " + status.message());
    if (TIFFWriteRawTile(tif_, static_cast<uint32_t>(i), buffer.data(),
                         static_cast<tmsize_t>(e.size)) != static_cast<tmsize_t>(e.size)) {
      return TiffFailure("cannot write a tile of level " + std::to_string(level));
    }
    SOFFIT_RETURN_IF_ERROR(Synced(write_behind_.Wrote(TIFFFileno(tif_), e.size)));
  }
  if (!TIFFWriteDirectory(tif_)) {
    return TiffFailure("cannot write the directory of level " + std::to_string(level));
  }
  return Status::Ok();
}

Status TiffPyramidWriter::Impl::Finish() {
  const std::string where = path_.string() + ": ";
  if (!begun_ || finished_ || runner_ == nullptr) {
    return Status::Internal(where + "Finish() outside Begin()..Finish()");
  }
  finished_ = true;
  if (tracker_->outstanding() != 0) {
    return Status::Internal(where + "Finish() with " + std::to_string(tracker_->outstanding()) +
                            " TIFF tiles not complete");
  }
  SOFFIT_RETURN_IF_ERROR(runner_->Drain());
  runner_.reset();
  if (next_level0_ != static_cast<int64_t>(level0_order_.size())) {
    return Status::Internal(where + "Finish() with level-0 tile " +
                            std::to_string(level0_order_[static_cast<size_t>(next_level0_)]) +
                            " never written");
  }
  if (!TIFFWriteDirectory(tif_)) return TiffFailure("cannot write the directory of level 0");
  for (int level = 1; level < levels(); ++level) SOFFIT_RETURN_IF_ERROR(CopySpooledLevel(level));
  TIFFClose(tif_);
  tif_ = nullptr;
  {
    std::lock_guard<std::mutex> lock(tiff_error_mu_);
    if (!tiff_error_.empty()) {
      return Status::IoError(where + "closing the file: libtiff: " + tiff_error_);
    }
  }
  if (spool_fd_ >= 0) {
    ::close(spool_fd_);
    spool_fd_ = -1;
  }
  return file_->Commit();
}

TiffPyramidWriter::TiffPyramidWriter(std::filesystem::path path, TiffPyramidOptions options)
    : impl_(std::make_unique<Impl>(std::move(path), options)) {}

TiffPyramidWriter::~TiffPyramidWriter() = default;

Status TiffPyramidWriter::Begin(const PyramidInfo& info, const LevelReader& reader) {
  return impl_->Begin(info, reader);
}

Status TiffPyramidWriter::TileReady(int level, int64_t tx, int64_t ty) {
  return impl_->TileReady(level, tx, ty);
}

Status TiffPyramidWriter::Finish() { return impl_->Finish(); }

std::string TiffPyramidWriter::name() const { return impl_->path().string(); }
int TiffPyramidWriter::levels_read(const PyramidInfo& info) const {
  return LevelsToWrite(info, impl_->options());
}
int64_t TiffPyramidWriter::backlog() const { return impl_->backlog(); }

bool TiffPyramidWriter::is_bigtiff() const { return impl_->bigtiff(); }

int TiffPyramidWriter::levels() const { return impl_->levels(); }

}  // namespace soffit
