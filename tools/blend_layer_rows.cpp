#include "tools/blend_layer_rows.h"

#include <tbb/parallel_for.h>

#include <algorithm>
#include <cstring>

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
  if (!opened_) {
    opened_ = true;
    // Anything libtiff cannot read by rows goes through the ImageCache instead.
    direct_ = DirectReader(spec_);
  }
  if (direct_ != nullptr) return direct_->Read(y, rows, out);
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
  return reader_.Read(spec_.file, 0, y, spec_.width, rows, 0, spec_.channels,
                      spec_.sixteen ? SampleType::kUint16 : SampleType::kUint8, out);
}

struct LayerWindows::Window {
  std::unique_ptr<LayerRowSource> source;
  std::vector<uint8_t> pixels;
  int64_t first = 0, end = 0;  // layer rows held
  bool done = false;           // the bands have passed it
};

LayerWindows::LayerWindows(const std::vector<LayerRowsSpec>& layers, const ImageReader& reader,
                           int64_t max_rows)
    : layers_(layers), reader_(reader), max_rows_(max_rows) {
  windows_.resize(layers.size());
  for (auto& w : windows_) w = std::make_unique<Window>();
}

LayerWindows::~LayerWindows() = default;

Status LayerWindows::Advance(int64_t y0, int64_t y1) {
  SOFFIT_CHECK(y1 - y0 <= max_rows_, "layer window of " << (y1 - y0) << " rows");
  // Serially: free the layers the bands have passed, hand their buffers to the ones starting.
  std::vector<size_t> load;
  for (size_t k = 0; k < layers_.size(); ++k) {
    const LayerRowsSpec& l = layers_[k];
    Window& w = *windows_[k];
    if (w.done) continue;
    const int64_t a = std::max<int64_t>(0, y0 - l.y0), b = std::min(l.height, y1 - l.y0);
    if (a >= l.height) {
      w.done = true;
      w.source.reset();
      if (!w.pixels.empty()) pool_.push_back(std::move(w.pixels));
      w.pixels = {};
      continue;
    }
    if (b <= a) continue;  // not reached yet
    if (w.pixels.empty()) {
      const size_t need = static_cast<size_t>(max_rows_ * l.row_bytes());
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
    load.push_back(k);
  }
  std::vector<Status> status(load.size());
  tbb::parallel_for(size_t{0}, load.size(), [&](size_t i) {
    const size_t k = load[i];
    const LayerRowsSpec& l = layers_[k];
    Window& w = *windows_[k];
    const int64_t a = std::max<int64_t>(0, y0 - l.y0), b = std::min(l.height, y1 - l.y0);
    const int64_t rb = l.row_bytes();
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
    status[i] =
        b > from ? w.source->Read(from, b - from, w.pixels.data() + have * rb) : Status::Ok();
    w.first = from - have;
    w.end = b;
  });
  peak_ = std::max(peak_, bytes());
  for (const Status& s : status) SOFFIT_RETURN_IF_ERROR(s);
  return Status::Ok();
}

const uint8_t* LayerWindows::Row(int k, int64_t y) const {
  const LayerRowsSpec& l = layers_[static_cast<size_t>(k)];
  const Window& w = *windows_[static_cast<size_t>(k)];
  const int64_t r = y - l.y0;
  SOFFIT_CHECK(r >= w.first && r < w.end,
               "layer row " << r << " outside its window [" << w.first << ", " << w.end << ")");
  return w.pixels.data() + (r - w.first) * l.row_bytes();
}

int64_t LayerWindows::bytes() const {
  int64_t n = 0;
  for (const auto& w : windows_) n += static_cast<int64_t>(w->pixels.size());
  for (const auto& p : pool_) n += static_cast<int64_t>(p.size());
  return n;
}

int64_t LayerWindows::peak_bytes() const { return peak_; }

int64_t LayerWindows::PeakBytes(const std::vector<LayerRowsSpec>& layers,
                                const std::vector<std::pair<int64_t, int64_t>>& bands) {
  // Buffers are kept in the pool, never freed, so the peak is the most ever in use at once
  // (a new buffer is made only when none in the pool fits): bounded by the sum below, per band,
  // of every layer that has started and not finished.
  int64_t max_rows = 0;
  for (const auto& b : bands) max_rows = std::max(max_rows, b.second - b.first);
  int64_t peak = 0;
  for (const auto& b : bands) {
    int64_t n = 0;
    for (const LayerRowsSpec& l : layers) {
      if (l.y0 < b.second && l.y0 + l.height > b.first) n += max_rows * l.row_bytes();
    }
    peak = std::max(peak, n);
  }
  return peak;
}

}  // namespace soffit
