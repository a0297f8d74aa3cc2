#include "io/dzi_writer.h"

#include <fcntl.h>
#include <tbb/enumerable_thread_specific.h>
#include <tbb/info.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <cerrno>
#include <cmath>
#include <cstring>
#include <deque>
#include <mutex>
#include <system_error>
#include <unordered_map>

#include "io/atomic_file.h"
#include "io/jpeg_codec.h"
#include "io/png_codec.h"
#include "io/tile_grid_tracker.h"
#include "io/tile_job_runner.h"
#include "io/tile_pixels.h"

namespace soffit {
namespace {

std::atomic<int> g_folder_counter{0};

Status WriteWholeFile(const std::string& path, const std::vector<uint8_t>& data) {
  const int fd = ::open(path.c_str(), O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC, 0644);
  if (fd < 0) return Status::IoError(path + ": cannot create tile: " + std::strerror(errno));
  const uint8_t* p = data.data();
  size_t left = data.size();
  while (left > 0) {
    const ssize_t n = ::write(fd, p, left);
    if (n < 0 && errno == EINTR) continue;
    if (n <= 0) {
      const int e = n < 0 ? errno : ENOSPC;
      ::close(fd);
      return Status::IoError(path + ": cannot write tile: " + std::strerror(e));
    }
    p += n;
    left -= static_cast<size_t>(n);
  }
  if (::close(fd) != 0) {
    return Status::IoError(path + ": cannot write tile: " + std::strerror(errno));
  }
  return Status::Ok();
}

}  // namespace

Status DziOptions::Check() const {
  const std::string where = "Deep Zoom options: ";
  if (tile_size < 1 || tile_size > 8192) {
    return Status::Invalid(where + "tile_size: must be in [1, 8192], got " +
                           std::to_string(tile_size));
  }
  if (overlap < 0 || overlap > tile_size / 2) {
    return Status::Invalid(where + "overlap: must be in [0, tile_size / 2], got " +
                           std::to_string(overlap));
  }
  if (jpeg_quality < 1 || jpeg_quality > 100) {
    return Status::Invalid(where + "jpeg_quality: must be in [1, 100], got " +
                           std::to_string(jpeg_quality));
  }
  if (png_compression < 0 || png_compression > 9) {
    return Status::Invalid(where + "png_compression: must be in [0, 9], got " +
                           std::to_string(png_compression));
  }
  if (tokens < 0) return Status::Invalid(where + "tokens: must be >= 0 (0: automatic)");
  if (max_queued_tiles < 1) return Status::Invalid(where + "max_queued_tiles: must be >= 1");
  if (max_staged_bytes < 0) return Status::Invalid(where + "max_staged_bytes: must be >= 0");
  if (stage_after < 0) return Status::Invalid(where + "stage_after: must be >= 0");
  if (source_after < 0) return Status::Invalid(where + "source_after: must be >= 0");
  return Status::Ok();
}

int DziLayout::MaxLevel(int64_t width, int64_t height) {
  // OpenSeadragon's TileSource: Math.ceil(Math.log(Math.max(w, h)) / Math.log(2)).
  const double m = static_cast<double>(std::max<int64_t>(1, std::max(width, height)));
  return static_cast<int>(std::ceil(std::log(m) / std::log(2.0)));
}

DziLayout::DziLayout(int64_t width, int64_t height, int tile_size, int overlap)
    : tile_size_(tile_size), overlap_(overlap), max_level_(MaxLevel(width, height)) {
  levels_.resize(static_cast<size_t>(max_level_ + 1));
  for (int level = 0; level <= max_level_; ++level) {
    // getLevelScale is 1 / 2^(maxLevel - level); a power-of-two scale is exact in double.
    const double scale = std::ldexp(1.0, level - max_level_);
    levels_[static_cast<size_t>(level)] = {
        static_cast<int64_t>(std::ceil(static_cast<double>(width) * scale)),
        static_cast<int64_t>(std::ceil(static_cast<double>(height) * scale))};
  }
}

int64_t DziLayout::cols(int level) const {
  return (level_width(level) + tile_size_ - 1) / tile_size_;
}

int64_t DziLayout::rows(int level) const {
  return (level_height(level) + tile_size_ - 1) / tile_size_;
}

TileRect DziLayout::tile(int level, int64_t col, int64_t row) const {
  TileRect r;
  r.x = col * tile_size_ - (col > 0 ? overlap_ : 0);
  r.y = row * tile_size_ - (row > 0 ? overlap_ : 0);
  r.w = std::min(level_width(level), (col + 1) * tile_size_ + overlap_) - r.x;
  r.h = std::min(level_height(level), (row + 1) * tile_size_ + overlap_) - r.y;
  return r;
}

int DziLayout::pyramid_level(int level, int pyramid_levels) const {
  return std::min(max_level_ - level, pyramid_levels - 1);
}

std::filesystem::path DziWriter::TilesFolder(const std::filesystem::path& dzi_path) {
  return dzi_path.parent_path() / (dzi_path.stem().string() + "_files");
}

std::string DziWriter::Descriptor(int64_t width, int64_t height, const DziOptions& options) {
  return std::string("<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n") +
         "<Image xmlns=\"http://schemas.microsoft.com/deepzoom/2008\"\n" + "  Format=\"" +
         options.format_name() + "\"\n" + "  Overlap=\"" + std::to_string(options.overlap) +
         "\"\n" + "  TileSize=\"" + std::to_string(options.tile_size) + "\"\n" + "  >\n" +
         "  <Size\n" + "    Height=\"" + std::to_string(height) + "\"\n" + "    Width=\"" +
         std::to_string(width) + "\"\n" + "  />\n" + "</Image>\n";
}

class DziWriter::Impl final : public TileJobHandler {
 public:
  Impl(std::filesystem::path path, DziOptions options)
      : path_(std::move(path)), final_folder_(TilesFolder(path_)), options_(options) {}

  ~Impl() override {
    runner_.reset();  // joins the worker before the folder goes
    if (!temp_folder_.empty() && !committed_) {
      std::error_code ec;
      std::filesystem::remove_all(temp_folder_, ec);
    }
  }

  Status Begin(const PyramidInfo& info, const LevelReader& reader);
  Status TileReady(int level, int64_t tx, int64_t ty);
  Status Finish();

  Status EncodeTile(const TileJob& job, std::vector<uint8_t>* encoded) override;
  Status WriteTile(const TileJob&, const std::vector<uint8_t>&) override {
    return Status::Ok();  // EncodeTile writes each tile's own file; no order to keep
  }

  const std::filesystem::path& path() const { return path_; }
  int64_t backlog() const { return runner_ != nullptr ? runner_->pending() : 0; }
  int64_t peak_staged_bytes() const { return peak_staged_bytes_.load(); }
  void SetSourceReader(SourceReader source, int levels) {
    source_ = std::move(source);
    source_levels_ = source_ != nullptr ? levels : 0;
  }

 private:
  // A grid tile announced while some Deep Zoom tile over it still waited.
  struct HeldTile {
    int level = 0;  // pyramid level
    int64_t tx = 0;
    int64_t ty = 0;
    int64_t seq = 0;  // announcements before it
  };
  // The part of grid tile (gx, gy) one waiting Deep Zoom tile needs, copied out.
  struct StagedPart {
    int level = 0;  // pyramid level
    int64_t gx = 0;
    int64_t gy = 0;
    TileRect rect;  // in the level's pixels
    std::vector<uint8_t> pixels;  // empty: read again from source_
  };
  static uint64_t Key(const OutputTile& t) {
    return (static_cast<uint64_t>(t.output) << 56) | (static_cast<uint64_t>(t.row) << 28) |
           static_cast<uint64_t>(t.col);
  }
  TileRect GridRect(int level, int64_t tx, int64_t ty) const;
  Status Stage(const HeldTile& held);
  // Reads Deep Zoom tile `t` (rectangle r) into `out` from its staged parts and the grid
  // tiles it did not stage, then lets go of the grid tiles.
  Status ReadStaged(const OutputTile& t, const TileRect& r, std::vector<StagedPart>* parts,
                    uint8_t* out);

  struct LevelState {
    int pyramid_level = 0;
    std::string folder;  // ".../NAME_files.tmp-*/LEVEL/"
  };
  struct Scratch {
    std::unique_ptr<JpegEncoder> jpeg;
    std::unique_ptr<PngEncoder> png;
    std::vector<uint8_t> pixels;
  };

  Status MoveIntoPlace();

  const std::filesystem::path path_;
  const std::filesystem::path final_folder_;
  const DziOptions options_;
  PyramidInfo info_;
  const LevelReader* reader_ = nullptr;
  std::unique_ptr<DziLayout> layout_;
  std::vector<LevelState> levels_;            // by Deep Zoom level
  std::unique_ptr<TileGridTracker> tracker_;  // output id = Deep Zoom level
  std::vector<OutputTile> ready_;             // scratch of TileReady
  std::vector<TileJob> jobs_;                 // scratch of TileReady
  bool flatten_alpha_ = false;
  int tile_channels_ = 0;
  bool begun_ = false;
  bool finished_ = false;
  bool committed_ = false;
  std::filesystem::path temp_folder_;
  tbb::enumerable_thread_specific<Scratch> scratch_;
  std::unique_ptr<TileJobRunner> runner_;

  // Seam staging. held_ and waiting_ belong to the TileReady thread; staged_ is filled
  // there and emptied by the encoding threads, under staged_mu_.
  std::deque<HeldTile> held_;
  // Copies of parts of levels source_ computes: (Deep Zoom tile key, its grid tile's seq).
  std::deque<std::pair<uint64_t, int64_t>> copied_;
  int64_t announced_ = 0;
  std::vector<OutputTile> waiting_;
  std::mutex staged_mu_;
  std::unordered_map<uint64_t, std::vector<StagedPart>> staged_;
  std::atomic<int64_t> staged_bytes_{0};
  std::atomic<int64_t> peak_staged_bytes_{0};
  SourceReader source_;
  int source_levels_ = 0;  // pyramid levels source_ computes
};

Status DziWriter::Impl::Begin(const PyramidInfo& info, const LevelReader& reader) {
  const std::string where = path_.string() + ": ";
  if (begun_) return Status::Internal(where + "Begin() called twice");
  begun_ = true;
  SOFFIT_RETURN_IF_ERROR(options_.Check());
  if (info.width < 1 || info.height < 1) {
    return Status::Invalid(where + "size: empty image " + std::to_string(info.width) + "x" +
                           std::to_string(info.height));
  }
  if (info.channels < 1 || info.channels > 4) {
    return Status::Invalid(where + "channels: must be 1 to 4, got " +
                           std::to_string(info.channels));
  }
  const bool jpeg = options_.format == DziOptions::Format::kJpeg;
  if (info.sample == SampleType::kFloat32 || (jpeg && info.sample != SampleType::kUint8)) {
    return Status::Invalid(where + "format: " + options_.format_name() + " tiles cannot store " +
                           (info.sample == SampleType::kFloat32 ? "float" : "16-bit") + " samples" +
                           (jpeg ? "; use PNG tiles for 16-bit images" : ""));
  }
  if (reader.tile_size() < 1) {
    return Status::Internal(where + "the level reader has no tile grid (tile_size() == 0)");
  }
  info_ = info;
  reader_ = &reader;
  flatten_alpha_ = jpeg && (info.channels == 2 || info.channels == 4);
  tile_channels_ = flatten_alpha_ ? info.channels - 1 : info.channels;

  layout_ =
      std::make_unique<DziLayout>(info.width, info.height, options_.tile_size, options_.overlap);
  const int pyramid_levels = info.level_count();
  levels_.resize(static_cast<size_t>(layout_->level_count()));
  std::vector<std::pair<int64_t, int64_t>> sizes;
  for (int k = 0; k < pyramid_levels; ++k)
    sizes.emplace_back(info.level_width(k), info.level_height(k));
  tracker_ = std::make_unique<TileGridTracker>(reader.tile_size(), sizes);
  for (int level = 0; level < layout_->level_count(); ++level) {
    const int p = layout_->pyramid_level(level, pyramid_levels);
    if (layout_->level_width(level) != info.level_width(p) ||
        layout_->level_height(level) != info.level_height(p)) {
      return Status::Internal(where + "Deep Zoom level " + std::to_string(level) +
                              " does not match pyramid level " + std::to_string(p));
    }
    levels_[static_cast<size_t>(level)].pyramid_level = p;
    tracker_->AddOutput(p, options_.tile_size, options_.overlap);
  }

  temp_folder_ = final_folder_;
  temp_folder_ += ".tmp-" + std::to_string(::getpid()) + "-" + std::to_string(g_folder_counter++);
  std::error_code ec;
  if (!std::filesystem::create_directory(temp_folder_, ec) || ec) {
    const std::string why = ec ? ec.message() : "it already exists";
    temp_folder_.clear();
    return Status::IoError(where + "cannot create the tile folder: " + why);
  }
  for (int level = 0; level < layout_->level_count(); ++level) {
    const std::filesystem::path folder = temp_folder_ / std::to_string(level);
    if (!std::filesystem::create_directory(folder, ec) || ec) {
      return Status::IoError(folder.string() + ": cannot create the level folder: " +
                             (ec ? ec.message() : std::string("it already exists")));
    }
    levels_[static_cast<size_t>(level)].folder = folder.string() + "/";
  }

  const int tokens =
      options_.tokens > 0 ? options_.tokens : 2 * std::max(1, tbb::info::default_concurrency());
  runner_ = std::make_unique<TileJobRunner>(this, tokens, options_.max_queued_tiles);
  return Status::Ok();
}

Status DziWriter::Impl::TileReady(int level, int64_t tx, int64_t ty) {
  if (!begun_ || finished_ || runner_ == nullptr) {
    return Status::Internal(path_.string() + ": TileReady() outside Begin()..Finish()");
  }
  SOFFIT_RETURN_IF_ERROR(SubmitCompletedTiles(path_.string(), level, tx, ty, tracker_.get(),
                                              *reader_, runner_.get(), &ready_, &jobs_));
  if (options_.max_staged_bytes == 0) return Status::Ok();
  waiting_.clear();
  tracker_->WaitingOutputs(level, tx, ty, &waiting_);
  if (!waiting_.empty()) held_.push_back({level, tx, ty, announced_});
  ++announced_;
  // Tiles of a small Z block wait for each other briefly; only one still held after
  // `stage_after` more announcements waits on a far seam and is worth copying from.
  while (!held_.empty() && announced_ - held_.front().seq > options_.stage_after) {
    const HeldTile held = held_.front();
    held_.pop_front();
    SOFFIT_RETURN_IF_ERROR(Stage(held));
  }
  while (!copied_.empty() && announced_ - copied_.front().second > options_.source_after) {
    const uint64_t key = copied_.front().first;
    copied_.pop_front();
    std::lock_guard<std::mutex> lock(staged_mu_);
    const auto it = staged_.find(key);
    if (it == staged_.end()) continue;  // its tile was read already
    for (StagedPart& p : it->second) {
      if (p.level >= source_levels_ || p.pixels.empty()) continue;
      staged_bytes_.fetch_sub(static_cast<int64_t>(p.pixels.size()));
      std::vector<uint8_t>().swap(p.pixels);
    }
  }
  return Status::Ok();
}

TileRect DziWriter::Impl::GridRect(int level, int64_t tx, int64_t ty) const {
  const int64_t ts = reader_->tile_size();
  TileRect g;
  g.x = tx * ts;
  g.y = ty * ts;
  g.w = std::min(ts, info_.level_width(level) - g.x);
  g.h = std::min(ts, info_.level_height(level) - g.y);
  return g;
}

namespace {

TileRect Intersect(const TileRect& a, const TileRect& b) {
  TileRect r;
  r.x = std::max(a.x, b.x);
  r.y = std::max(a.y, b.y);
  r.w = std::max<int64_t>(0, std::min(a.x + a.w, b.x + b.w) - r.x);
  r.h = std::max<int64_t>(0, std::min(a.y + a.h, b.y + b.h) - r.y);
  return r;
}

// Copies `src` (rows of src_rect.w pixels) into `dst` (rows of dst_rect.w pixels) where
// src_rect lies inside dst_rect.
void CopyInto(const uint8_t* src, const TileRect& src_rect, uint8_t* dst, const TileRect& dst_rect,
              int64_t bpp) {
  const size_t row_bytes = static_cast<size_t>(src_rect.w * bpp);
  for (int64_t y = 0; y < src_rect.h; ++y) {
    std::memcpy(dst + ((src_rect.y - dst_rect.y + y) * dst_rect.w + (src_rect.x - dst_rect.x)) * bpp,
                src + y * src_rect.w * bpp, row_bytes);
  }
}

}  // namespace

Status DziWriter::Impl::Stage(const HeldTile& held) {
  waiting_.clear();
  tracker_->WaitingOutputs(held.level, held.tx, held.ty, &waiting_);
  const TileRect grid = GridRect(held.level, held.tx, held.ty);
  const int64_t bpp = info_.bytes_per_pixel();
  const bool sourced = held.level < source_levels_;
  for (const OutputTile& t : waiting_) {
    const TileRect part = Intersect(layout_->tile(t.output, t.col, t.row), grid);
    const int64_t bytes = part.w * part.h * bpp;
    // Past the cap the grid tile simply stays held for the tiles not staged, unless the
    // source can compute the part: then it is staged with no copy at once.
    const bool fits =
        staged_bytes_.load(std::memory_order_relaxed) + bytes <= options_.max_staged_bytes;
    if (!fits && !sourced) break;
    StagedPart p{held.level, held.tx, held.ty, part, {}};
    if (fits) {
      p.pixels.resize(static_cast<size_t>(bytes));
      const Status status =
          reader_->Read(held.level, part.x, part.y, part.w, part.h, p.pixels.data());
      if (!status.ok()) {
        return Status(status.code(), path_.string() + ": reading level " +
                                         std::to_string(held.level) + ": " + status.message());
      }
      const int64_t now = staged_bytes_.fetch_add(bytes) + bytes;
      int64_t peak = peak_staged_bytes_.load();
      while (now > peak && !peak_staged_bytes_.compare_exchange_weak(peak, now)) {
      }
      if (sourced) copied_.emplace_back(Key(t), held.seq);
    }
    {
      std::lock_guard<std::mutex> lock(staged_mu_);
      staged_[Key(t)].push_back(std::move(p));
    }
    tracker_->DropGridTile(t, held.tx, held.ty,
                           [this](int level, int64_t gx, int64_t gy) { reader_->Release(level, gx, gy); });
  }
  return Status::Ok();
}

Status DziWriter::Impl::ReadStaged(const OutputTile& t, const TileRect& r,
                                   std::vector<StagedPart>* parts, uint8_t* out) {
  const LevelState& l = levels_[static_cast<size_t>(t.output)];
  const int64_t ts = reader_->tile_size();
  const int64_t bpp = info_.bytes_per_pixel();
  const auto staged = [&](int64_t gx, int64_t gy) -> const StagedPart* {
    for (const StagedPart& p : *parts) {
      if (p.gx == gx && p.gy == gy) return &p;
    }
    return nullptr;
  };
  std::vector<uint8_t> buffer;
  for (int64_t gy = r.y / ts; gy <= (r.y + r.h - 1) / ts; ++gy) {
    for (int64_t gx = r.x / ts; gx <= (r.x + r.w - 1) / ts; ++gx) {
      if (const StagedPart* p = staged(gx, gy)) {
        if (!p->pixels.empty()) {
          CopyInto(p->pixels.data(), p->rect, out, r, bpp);
          continue;
        }
        buffer.resize(static_cast<size_t>(p->rect.w * p->rect.h * bpp));
        const Status status = source_(l.pyramid_level, p->rect.x, p->rect.y, p->rect.w,
                                      p->rect.h, buffer.data());
        if (!status.ok()) {
          return Status(status.code(), path_.string() + ": reading level " +
                                           std::to_string(l.pyramid_level) +
                                           " again: " + status.message());
        }
        CopyInto(buffer.data(), p->rect, out, r, bpp);
        continue;
      }
      const TileRect part = Intersect(r, GridRect(l.pyramid_level, gx, gy));
      buffer.resize(static_cast<size_t>(part.w * part.h * bpp));
      const Status status =
          reader_->Read(l.pyramid_level, part.x, part.y, part.w, part.h, buffer.data());
      if (!status.ok()) {
        return Status(status.code(), path_.string() + ": reading level " +
                                         std::to_string(l.pyramid_level) + ": " +
                                         status.message());
      }
      CopyInto(buffer.data(), part, out, r, bpp);
    }
  }
  tracker_->OutputTileRead(
      t, [this](int level, int64_t gx, int64_t gy) { reader_->Release(level, gx, gy); },
      [&](int64_t gx, int64_t gy) { return staged(gx, gy) != nullptr; });
  int64_t bytes = 0;
  for (const StagedPart& p : *parts) bytes += static_cast<int64_t>(p.pixels.size());
  parts->clear();
  staged_bytes_.fetch_sub(bytes);
  return Status::Ok();
}

Status DziWriter::Impl::EncodeTile(const TileJob& job, std::vector<uint8_t>* encoded) {
  const LevelState& l = levels_[static_cast<size_t>(job.level)];
  const TileRect r = layout_->tile(job.level, job.col, job.row);
  Scratch& s = scratch_.local();
  s.pixels.resize(static_cast<size_t>(r.w * r.h * info_.bytes_per_pixel()));
  const OutputTile tile{job.level, job.col, job.row};
  std::vector<StagedPart> parts;
  if (options_.max_staged_bytes > 0) {
    std::lock_guard<std::mutex> lock(staged_mu_);
    const auto it = staged_.find(Key(tile));
    if (it != staged_.end()) {
      parts = std::move(it->second);
      staged_.erase(it);
    }
  }
  Status status;
  if (!parts.empty()) {
    status = ReadStaged(tile, r, &parts, s.pixels.data());
    if (!status.ok()) return status;
  } else {
    status = reader_->Read(l.pyramid_level, r.x, r.y, r.w, r.h, s.pixels.data());
    if (!status.ok()) {
      return Status(status.code(), path_.string() + ": reading level " +
                                       std::to_string(l.pyramid_level) + ": " + status.message());
    }
    // Read once: the grid tiles no other Deep Zoom tile needs are free while this one encodes.
    tracker_->OutputTileRead(
        tile, [this](int level, int64_t gx, int64_t gy) { reader_->Release(level, gx, gy); });
  }
  const int w = static_cast<int>(r.w);
  const int h = static_cast<int>(r.h);
  if (options_.format == DziOptions::Format::kJpeg) {
    if (flatten_alpha_) {
      FlattenAlpha(s.pixels.data(), r.w * r.h, info_.channels, options_.background,
                   s.pixels.data());
    }
    if (s.jpeg == nullptr) {
      s.jpeg = std::make_unique<JpegEncoder>(options_.jpeg_quality, tile_channels_,
                                             JpegEncoder::Stream::kInterchange);
    }
    status = s.jpeg->Encode(s.pixels.data(), w, h, int64_t{w} * tile_channels_, encoded);
  } else {
    if (s.png == nullptr) s.png = std::make_unique<PngEncoder>(options_.png_compression);
    status = s.png->Encode(s.pixels.data(), w, h, w * info_.bytes_per_pixel(), info_.channels,
                           8 * BytesPerSample(info_.sample), encoded);
  }
  if (!status.ok()) return Status(status.code(), path_.string() + ": " + status.message());
  return WriteWholeFile(l.folder + std::to_string(job.col) + "_" + std::to_string(job.row) + "." +
                            options_.format_name(),
                        *encoded);
}

Status DziWriter::Impl::MoveIntoPlace() {
  std::error_code ec;
  // No descriptor may point at a folder in transition.
  std::filesystem::remove(path_, ec);
  if (ec) return Status::IoError(path_.string() + ": cannot replace: " + ec.message());
  std::filesystem::path old_folder;
  if (std::filesystem::exists(final_folder_, ec)) {
    old_folder = final_folder_;
    old_folder += ".old-" + std::to_string(::getpid()) + "-" + std::to_string(g_folder_counter++);
    std::filesystem::rename(final_folder_, old_folder, ec);
    if (ec) return Status::IoError(final_folder_.string() + ": cannot replace: " + ec.message());
  }
  std::filesystem::rename(temp_folder_, final_folder_, ec);
  if (ec) {
    return Status::IoError(final_folder_.string() +
                           ": cannot move the tiles into place: " + ec.message());
  }
  committed_ = true;
  if (!old_folder.empty()) std::filesystem::remove_all(old_folder, ec);
  return WriteFileAtomically(path_, Descriptor(info_.width, info_.height, options_));
}

Status DziWriter::Impl::Finish() {
  const std::string where = path_.string() + ": ";
  if (!begun_ || finished_ || runner_ == nullptr) {
    return Status::Internal(where + "Finish() outside Begin()..Finish()");
  }
  finished_ = true;
  if (tracker_->outstanding() != 0) {
    return Status::Internal(where + "Finish() with " + std::to_string(tracker_->outstanding()) +
                            " Deep Zoom tiles not complete");
  }
  SOFFIT_RETURN_IF_ERROR(runner_->Drain());
  runner_.reset();
  return MoveIntoPlace();
}

DziWriter::DziWriter(std::filesystem::path dzi_path, DziOptions options)
    : impl_(std::make_unique<Impl>(std::move(dzi_path), options)) {}

DziWriter::~DziWriter() = default;

Status DziWriter::Begin(const PyramidInfo& info, const LevelReader& reader) {
  return impl_->Begin(info, reader);
}

Status DziWriter::TileReady(int level, int64_t tx, int64_t ty) {
  return impl_->TileReady(level, tx, ty);
}

Status DziWriter::Finish() { return impl_->Finish(); }

std::string DziWriter::name() const { return impl_->path().string(); }
int64_t DziWriter::backlog() const { return impl_->backlog(); }
int64_t DziWriter::peak_staged_bytes() const { return impl_->peak_staged_bytes(); }
void DziWriter::SetSourceReader(SourceReader source, int levels) {
  impl_->SetSourceReader(std::move(source), levels);
}

}  // namespace soffit
