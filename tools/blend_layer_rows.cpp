#include "tools/blend_layer_rows.h"

#include <tbb/parallel_for.h>

#include <algorithm>
#include <cstring>
#include <utility>

#include "engine/check.h"

namespace soffit {

LayerRowSource::LayerRowSource(const LayerRowsSpec& spec, const ImageReader& reader)
    : spec_(spec), reader_(reader) {}

namespace {

// libtiff's reader of the layer's rows, or null where it cannot read them as the spec says.
std::unique_ptr<TiffRowReader> DirectReader(const LayerRowsSpec& spec) {
  Result<std::unique_ptr<TiffRowReader>> r = TiffRowReader::Open(spec.file);
  if (r.ok() && r.value()->row_bytes() == spec.row_bytes() && r.value()->height() == spec.height) {
    return std::move(r).value();
  }
  return nullptr;
}

}  // namespace

bool LayerRowSource::ReadsDirectly(const LayerRowsSpec& spec) {
  return DirectReader(spec) != nullptr;
}

Status LayerRowSource::Read(int64_t y, int64_t rows, uint8_t* out) {
  return Read(y, rows, 0, spec_.width, out);
}

Status LayerRowSource::Read(int64_t y, int64_t rows, int64_t x0, int64_t width, uint8_t* out) {
  if (!opened_) {
    opened_ = true;
    // Anything libtiff cannot read by rows goes through the ImageCache instead.
    direct_ = DirectReader(spec_);
  }
  if (direct_ != nullptr) return direct_->ReadColumns(y, rows, x0, width, out);
  if (!checked_) {
    // OpenImageIO must see the image libtiff's tags described (the placement, the canvas).
    checked_ = true;
    Result<ImageInfo> info = reader_.Info(spec_.file);
    if (!info.ok()) return info.status();
    if (info->width != spec_.width || info->height != spec_.height ||
        info->channels < spec_.channels) {
      return Status::Invalid(spec_.file.string() +
                             ": OpenImageIO reads a different image than its TIFF tags describe");
    }
  }
  return reader_.Read(spec_.file, x0, y, width, rows, 0, spec_.channels,
                      spec_.sixteen ? SampleType::kUint16 : SampleType::kUint8, out);
}

struct LayerWindows::Window {
  std::unique_ptr<LayerRowSource> source;
  std::vector<uint8_t> pixels;
  int64_t first = 0, end = 0;  // layer rows held
  int64_t col0 = 0, cols = 0;  // layer columns held (this stripe's)
  bool done = false;           // the bands have passed it
};

LayerWindows::LayerWindows(const std::vector<LayerRowsSpec>& layers, const ImageReader& reader,
                           int64_t max_rows)
    : layers_(layers), reader_(reader), max_rows_(max_rows) {
  windows_.resize(layers.size());
  for (auto& w : windows_) w = std::make_unique<Window>();
}

LayerWindows::~LayerWindows() = default;

namespace {

// Layer columns [c0, c1) inside canvas columns [x0, x1) (empty when it has none there).
std::pair<int64_t, int64_t> LayerColumns(const LayerRowsSpec& l, int64_t x0, int64_t x1) {
  const int64_t c0 = std::clamp<int64_t>(x0 - l.x0, 0, l.width);
  const int64_t c1 = std::clamp<int64_t>(x1 - l.x0, 0, l.width);
  return {c0, std::max(c0, c1)};
}

}  // namespace

Status LayerWindows::Advance(int64_t x0, int64_t x1, int64_t y0, int64_t y1) {
  SOFFIT_CHECK(y1 - y0 <= max_rows_, "layer window of " << (y1 - y0) << " rows");
  if (x0 != x0_ || x1 != x1_ || y0 < y0_) {
    // A new stripe (or the first): every window starts again from the stripe's top. The
    // buffers go back to the heap (which keeps their pages: RunBlend does not trim it), so
    // the pool never holds another stripe's sizes.
    for (auto& w : windows_) *w = Window{};
    pool_.clear();
    x0_ = x0, x1_ = x1;
  }
  y0_ = y0;
  // Serially: free the layers the bands have passed first, then hand their buffers to the
  // ones starting (so a new buffer is made only when every buffer alive is in use after this
  // band: PeakBytes bounds them).
  std::vector<size_t> load;
  for (size_t k = 0; k < layers_.size(); ++k) {
    const LayerRowsSpec& l = layers_[k];
    Window& w = *windows_[k];
    if (w.done) continue;
    const auto [c0, c1] = LayerColumns(l, x0, x1);
    if (y0 - l.y0 >= l.height || c1 <= c0) {
      w.done = true;
      w.source.reset();
      if (!w.pixels.empty()) pool_.push_back(std::move(w.pixels));
      w.pixels = {};
      continue;
    }
    if (std::min(l.height, y1 - l.y0) > std::max<int64_t>(0, y0 - l.y0)) load.push_back(k);
  }
  for (const size_t k : load) {
    const LayerRowsSpec& l = layers_[k];
    Window& w = *windows_[k];
    if (!w.pixels.empty()) continue;
    const auto [c0, c1] = LayerColumns(l, x0, x1);
    w.col0 = c0, w.cols = c1 - c0;
    const size_t need = static_cast<size_t>(max_rows_ * w.cols * l.pixel_bytes());
    // Best fit from the pool (the smallest buffer large enough), else a new one.
    size_t best = pool_.size();
    for (size_t i = 0; i < pool_.size(); ++i) {
      if (pool_[i].size() >= need &&
          (best == pool_.size() || pool_[i].size() < pool_[best].size())) {
        best = i;
      }
    }
    if (best < pool_.size()) {
      w.pixels = std::move(pool_[best]);
      pool_.erase(pool_.begin() + static_cast<std::ptrdiff_t>(best));
    } else {
      pool_.clear();  // all too small: freed, so buffers never outnumber those in use at once
      w.pixels.resize(need);
    }
    w.source = std::make_unique<LayerRowSource>(l, reader_);
  }
  std::vector<Status> status(load.size());
  tbb::parallel_for(size_t{0}, load.size(), [&](size_t i) {
    const size_t k = load[i];
    const LayerRowsSpec& l = layers_[k];
    Window& w = *windows_[k];
    const int64_t a = std::max<int64_t>(0, y0 - l.y0), b = std::min(l.height, y1 - l.y0);
    const int64_t rb = w.cols * l.pixel_bytes();
    // Rows already held move to the front (bands only move down, so they are the first
    // rows needed); the rest are read.
    const int64_t keep0 = std::max(a, w.first), keep1 = std::min(b, w.end);
    int64_t have = 0, from = a;
    if (keep1 > keep0) {
      if (keep0 > w.first) {
        std::memmove(w.pixels.data(), w.pixels.data() + (keep0 - w.first) * rb,
                     static_cast<size_t>((keep1 - keep0) * rb));
      }
      have = keep1 - keep0;
      from = keep1;
    }
    status[i] = b > from
                    ? w.source->Read(from, b - from, w.col0, w.cols, w.pixels.data() + have * rb)
                    : Status::Ok();
    w.first = from - have;
    w.end = b;
  });
  peak_ = std::max(peak_, bytes());
  for (const Status& s : status) SOFFIT_RETURN_IF_ERROR(s);
  return Status::Ok();
}

const uint8_t* LayerWindows::Pixel(int k, int64_t x, int64_t y) const {
  const LayerRowsSpec& l = layers_[static_cast<size_t>(k)];
  const Window& w = *windows_[static_cast<size_t>(k)];
  const int64_t r = y - l.y0, c = x - l.x0;
  SOFFIT_CHECK(r >= w.first && r < w.end && c >= w.col0 && c < w.col0 + w.cols,
               "layer pixel (" << c << ", " << r << ") outside its window [" << w.col0 << ", "
                               << w.col0 + w.cols << ") x [" << w.first << ", " << w.end << ")");
  return w.pixels.data() + ((r - w.first) * w.cols + (c - w.col0)) * l.pixel_bytes();
}

int64_t LayerWindows::stride(int k) const {
  return windows_[static_cast<size_t>(k)]->cols * layers_[static_cast<size_t>(k)].pixel_bytes();
}

int64_t LayerWindows::bytes() const {
  int64_t n = 0;
  for (const auto& w : windows_) n += static_cast<int64_t>(w->pixels.size());
  for (const auto& p : pool_) n += static_cast<int64_t>(p.size());
  return n;
}

int64_t LayerWindows::peak_bytes() const { return peak_; }

int64_t LayerWindows::PeakBytes(const std::vector<LayerRowsSpec>& layers,
                                const std::vector<std::pair<int64_t, int64_t>>& stripes,
                                const std::vector<std::pair<int64_t, int64_t>>& bands) {
  // Buffers are kept in the pool, never freed, so the peak is the most ever in use at once
  // (a new buffer is made only when none in the pool fits): bounded by the sum below, per
  // stripe and band, of every layer that has started and not finished.
  int64_t max_rows = 0;
  for (const auto& b : bands) max_rows = std::max(max_rows, b.second - b.first);
  int64_t peak = 0;
  for (const auto& s : stripes) {
    for (const auto& b : bands) {
      int64_t n = 0;
      for (const LayerRowsSpec& l : layers) {
        const auto [c0, c1] = LayerColumns(l, s.first, s.second);
        if (c1 > c0 && l.y0 < b.second && l.y0 + l.height > b.first) {
          n += max_rows * (c1 - c0) * l.pixel_bytes();
        }
      }
      peak = std::max(peak, n);
    }
  }
  return peak;
}

}  // namespace soffit
