#include "engine/crack/crack_mapper.h"

#include <tbb/parallel_for.h>
#include <tbb/parallel_pipeline.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <mutex>
#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>

#include "engine/crack/crack_skeleton.h"
#include "io/progress.h"
#include "tiles/pyramid_builder.h"
#include "tiles/tiled_canvas.h"

namespace soffit {
namespace {

// Pixels past the clean-up halo that the thinning and the width estimates may look at.
constexpr int kSkeletonMargin = 16;

// Channels of the block attribute canvas. kAttrSure: score >= the high threshold (before
// hysteresis; the crack canvas holds the final flags).
enum BlockAttr { kAttrScore = 0, kAttrWidth, kAttrSure, kAttrValid };

void ThrowIf(const Status& s) {
  if (!s.ok()) throw StatusError(s);
}

template <typename T>
T ValueOr(Result<T> r) {
  ThrowIf(r.status());
  return std::move(r).value();
}

double Seconds(std::chrono::steady_clock::time_point since) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - since).count();
}

int MaskHalo(const CrackMapOptions& o) { return o.detect.mask.CleanupHalo() + kSkeletonMargin; }

}  // namespace

Status CrackMapOptions::Check() const {
  SOFFIT_RETURN_IF_ERROR(detect.features.Check());
  SOFFIT_RETURN_IF_ERROR(detect.mask.Check());
  SOFFIT_RETURN_IF_ERROR(density().Check());
  if (!(frame.mm_per_pixel > 0)) return Status::Invalid("--mm-per-pixel: must be positive");
  if (work_tile_blocks < 1 || work_tile_blocks > 256) {
    return Status::Invalid("work tile: must be 1..256 blocks");
  }
  if (tile_size < 16 || tile_size > 4096 || tile_size % 2 != 0) {
    return Status::Invalid("tile size: must be even, 16..4096");
  }
  if (table_tile < 1 || block_tile < 2 || block_tile % 2 != 0) {
    return Status::Invalid("table and block tiles: must be positive (block tile even)");
  }
  if (!(segment_m > 0)) return Status::Invalid("--segment-m: must be positive");
  if (tokens < 1) return Status::Invalid("tokens: must be positive");
  return Status::Ok();
}

DensityOptions CrackMapOptions::density() const {
  DensityOptions d;
  d.window_mm = density_window_mm;
  d.mm_per_pixel = frame.mm_per_pixel;
  d.block_size = detect.features.block_size;
  d.density_max = density_max;
  return d;
}

int64_t ScratchBytesPerToken(const CrackMapOptions& o) {
  const int64_t work = int64_t{o.work_tile_blocks} * o.detect.features.block_size;
  const int64_t region = work + 2 * (kCrackHalo + kCrackPyramidAlign);
  // Input floats, grey and validity, six float planes, the pyramid's temporaries.
  const int64_t pass1 = region * region * (4 + 2 + 24 + 16);
  const int64_t window = o.tile_size + 2 * MaskHalo(o);
  // Mask, skeleton, widths, OpenCV's labels and temporaries; the tile's three outputs.
  const int64_t pass3 = window * window * 20 + int64_t{o.tile_size} * o.tile_size * 13;
  return std::max(pass1, pass3);
}

Result<CrackMapSummary> MapCracks(const CrackCanvasSource& source,
                                  const CrackClassifier& classifier, const CrackMapOptions& o,
                                  TileCache* cache, const CrackMapOutputs& outputs) {
  SOFFIT_RETURN_IF_ERROR(o.Check());
  CrackMapSummary summary;
  const int64_t W = source.width(), H = source.height();
  summary.width = W;
  summary.height = H;
  const int b = o.detect.features.block_size;
  const BlockGrid grid = BlockGrid::For(W, H, b);
  summary.grid = grid;
  if (grid.blocks_x < 1 || grid.blocks_y < 1) {
    return Status::Invalid("cracks: the canvas (" + std::to_string(W) + "x" + std::to_string(H) +
                           ") is smaller than one block");
  }

  try {
    // Block-grid canvases: the fitted segment (x0, y0, x1, y1) and the attributes.
    CanvasSpec spec;
    spec.width = grid.blocks_x;
    spec.height = grid.blocks_y;
    spec.channels = 4;
    spec.sample = SampleType::kFloat32;
    spec.tile_size = o.block_tile;
    spec.name = "crack block segments";
    std::unique_ptr<TiledCanvas> seg_canvas = ValueOr(TiledCanvas::Create(cache, spec));
    spec.name = "crack block attributes";
    std::unique_ptr<TiledCanvas> attr_canvas = ValueOr(TiledCanvas::Create(cache, spec));

    spec.channels = 1;
    spec.name = "crack blocks";
    std::unique_ptr<TiledCanvas> crack_canvas = ValueOr(TiledCanvas::Create(cache, spec));
    const double high = o.detect.high(classifier), low = o.detect.low(classifier);

    // Pass 1: blocks.
    auto start = std::chrono::steady_clock::now();
    {
      const int64_t wt = o.work_tile_blocks;
      const int64_t wtx = (grid.blocks_x + wt - 1) / wt, wty = (grid.blocks_y + wt - 1) / wt;
      Progress progress("cracks: blocks", wtx * wty, "tiles");
      int64_t next = 0;
      tbb::parallel_pipeline(
          static_cast<size_t>(o.tokens),
          tbb::make_filter<void, int64_t>(tbb::filter_mode::serial_in_order,
                                          [&](tbb::flow_control& fc) -> int64_t {
                                            if (next >= wtx * wty) {
                                              fc.stop();
                                              return 0;
                                            }
                                            return next++;
                                          }) &
              tbb::make_filter<int64_t, void>(tbb::filter_mode::parallel, [&](int64_t index) {
                const int64_t bx0 = index % wtx * wt, by0 = index / wtx * wt;
                const int64_t bx1 = std::min(bx0 + wt, grid.blocks_x);
                const int64_t by1 = std::min(by0 + wt, grid.blocks_y);
                const int64_t x = bx0 * b, y = by0 * b;
                const int64_t w = std::min(bx1 * b, W) - x, h = std::min(by1 * b, H) - y;
                const PlaneRegion region = PlaneRegion::Around(x, y, w, h);
                const int64_t ix0 = std::max<int64_t>(0, region.x0);
                const int64_t iy0 = std::max<int64_t>(0, region.y0);
                const int64_t ix1 = std::min(W, region.x0 + region.w);
                const int64_t iy1 = std::min(H, region.y0 + region.h);
                const int iw = static_cast<int>(ix1 - ix0), ih = static_cast<int>(iy1 - iy0);
                std::vector<uint8_t> grey(static_cast<size_t>(iw) * ih), valid(grey.size());
                ThrowIf(source.Read(ix0, iy0, iw, ih, grey.data(), valid.data()));
                PlaneRegion local = region;
                local.x0 -= ix0;
                local.y0 -= iy0;
                std::vector<float> pixels = ExtractRegion(grey.data(), iw, ih, iw, local);
                const CrackPlanes planes =
                    ComputeCrackPlanes(pixels.data(), region.w, region.h, region.w);
                pixels = {};
                std::vector<CrackBlock> blocks =
                    AnalyzeBlocks(planes, region, W, H, bx0, by0, bx1, by1, o.detect.features);
                ClassifyBlocks(classifier, high, &blocks);
                const int64_t nbx = bx1 - bx0, nby = by1 - by0;
                std::vector<float> seg(static_cast<size_t>(nbx * nby) * 4, 0.f);
                std::vector<float> attr(seg.size(), 0.f);
                for (size_t i = 0; i < blocks.size(); ++i) {
                  const CrackBlock& blk = blocks[i];
                  bool all_valid = true;
                  for (int yy = 0; yy < blk.h && all_valid; ++yy) {
                    const uint8_t* v =
                        valid.data() + (blk.by * b + yy - iy0) * iw + (blk.bx * b - ix0);
                    for (int xx = 0; xx < blk.w; ++xx) all_valid &= v[xx] != 0;
                  }
                  const CrackSegment& s = blk.features.pyramid_line;
                  float* sg = &seg[i * 4];
                  sg[0] = s.x0;
                  sg[1] = s.y0;
                  sg[2] = s.x1;
                  sg[3] = s.y1;
                  float* at = &attr[i * 4];
                  at[kAttrScore] = all_valid ? blk.score : 0.f;
                  at[kAttrWidth] = blk.features.width_px;
                  at[kAttrSure] = all_valid && blk.crack ? 1.f : 0.f;
                  at[kAttrValid] = all_valid ? 1.f : 0.f;
                }
                ThrowIf(seg_canvas->Write(bx0, by0, nbx, nby, seg.data()));
                ThrowIf(attr_canvas->Write(bx0, by0, nbx, nby, attr.data()));
                progress.Advance();
              }));
      progress.Finish();
      source.ReadsDone();
    }

    // Pass 1b: hysteresis on the block grid, per block tile with a margin of `steps` blocks.
    {
      const int m = o.detect.hysteresis_steps, bt = o.block_tile;
      const int64_t btx = crack_canvas->tiles_x(), bty = crack_canvas->tiles_y();
      tbb::parallel_for(int64_t{0}, btx * bty, [&](int64_t index) {
        const int64_t tx = index % btx, ty = index / btx;
        const int64_t cx0 = tx * bt, cy0 = ty * bt;
        const int64_t cx1 = std::min(grid.blocks_x, cx0 + bt),
                      cy1 = std::min(grid.blocks_y, cy0 + bt);
        const int64_t x0 = std::max<int64_t>(0, cx0 - m), y0 = std::max<int64_t>(0, cy0 - m);
        const int64_t x1 = std::min(grid.blocks_x, cx1 + m), y1 = std::min(grid.blocks_y, cy1 + m);
        const int w = static_cast<int>(x1 - x0), h = static_cast<int>(y1 - y0);
        std::vector<float> attr(static_cast<size_t>(w) * h * 4), score(static_cast<size_t>(w) * h);
        std::vector<uint8_t> valid(score.size()), crack(score.size());
        ThrowIf(attr_canvas->Read(x0, y0, w, h, attr.data()));
        for (size_t i = 0; i < score.size(); ++i) {
          score[i] = attr[i * 4 + kAttrScore];
          valid[i] = attr[i * 4 + kAttrValid] > 0.5f;
        }
        ApplyHysteresis(score.data(), valid.data(), w, h, high, low, m, crack.data());
        const int cw = static_cast<int>(cx1 - cx0), ch = static_cast<int>(cy1 - cy0);
        std::vector<float> out(static_cast<size_t>(cw) * ch);
        for (int j = 0; j < ch; ++j) {
          for (int i = 0; i < cw; ++i) {
            out[j * cw + i] = crack[(cy0 - y0 + j) * w + (cx0 - x0 + i)] ? 1.f : 0.f;
          }
        }
        ThrowIf(crack_canvas->Write(cx0, cy0, cw, ch, out.data()));
      });
    }
    summary.seconds_blocks = Seconds(start);

    // Pass 2: summed-area tables of crack blocks and valid blocks.
    start = std::chrono::steady_clock::now();
    auto reader = [&](const TiledCanvas* canvas, int channels, int channel) {
      return [canvas, channels, channel](int64_t x, int64_t y, int w, int h, double* out) {
        std::vector<float> a(static_cast<size_t>(w) * h * channels);
        SOFFIT_RETURN_IF_ERROR(canvas->Read(x, y, w, h, a.data()));
        for (size_t i = 0; i < static_cast<size_t>(w) * h; ++i) out[i] = a[i * channels + channel];
        return Status::Ok();
      };
    };
    std::unique_ptr<TiledSummedAreaTable> crack_table = ValueOr(TiledSummedAreaTable::Build(
        cache, grid.blocks_x, grid.blocks_y, o.table_tile, reader(crack_canvas.get(), 1, 0)));
    std::unique_ptr<TiledSummedAreaTable> valid_table =
        ValueOr(TiledSummedAreaTable::Build(cache, grid.blocks_x, grid.blocks_y, o.table_tile,
                                            reader(attr_canvas.get(), 4, kAttrValid)));
    summary.crack_blocks =
        std::llround(ValueOr(crack_table->PrefixSum(grid.blocks_x, grid.blocks_y)));
    summary.valid_blocks =
        std::llround(ValueOr(valid_table->PrefixSum(grid.blocks_x, grid.blocks_y)));
    summary.seconds_tables = Seconds(start);

    // Pass 3: mask, skeleton, density and heatmap tiles.
    start = std::chrono::steady_clock::now();
    const DensityOptions dopt = o.density();
    const int T = o.tile_size;
    auto make_builder = [&](const std::vector<PyramidSink*>& sinks, int channels,
                            SampleType sample) -> std::unique_ptr<PyramidBuilder> {
      if (sinks.empty()) return nullptr;
      PyramidInfo info;
      info.width = W;
      info.height = H;
      info.channels = channels;
      info.sample = sample;
      info.mm_per_pixel = o.frame.mm_per_pixel;
      PyramidBuilderOptions bo;
      bo.tile_size = T;
      return ValueOr(PyramidBuilder::Create(cache, info, sinks, bo));
    };
    std::unique_ptr<PyramidBuilder> mask_builder =
        make_builder(outputs.mask, 1, SampleType::kUint8);
    std::unique_ptr<PyramidBuilder> density_builder =
        make_builder(outputs.density, 1, SampleType::kFloat32);
    std::unique_ptr<PyramidBuilder> heatmap_builder =
        make_builder(outputs.heatmap, 4, SampleType::kUint8);
    const int64_t pending =
        o.max_pending_rows > 0 ? o.max_pending_rows : std::max<int64_t>(4 * T, 1024 + T);

    CrackPolylineCollector collector;
    const int64_t first_segment = SegmentOf(0, o.frame, o.segment_m);
    const int64_t segments =
        SegmentOf(static_cast<double>(W - 1), o.frame, o.segment_m) - first_segment + 1;
    std::vector<double> max_density(static_cast<size_t>(segments), 0.0);
    std::mutex max_mutex;

    const int64_t ttx = (W + T - 1) / T, tty = (H + T - 1) / T;
    const int halo = MaskHalo(o);
    const int reach = SegmentReach(static_cast<float>(o.detect.features.max_width_px));
    Progress progress("cracks: maps", ttx * tty, "tiles");
    int64_t next = 0;
    tbb::parallel_pipeline(
        static_cast<size_t>(o.tokens),
        tbb::make_filter<void, int64_t>(tbb::filter_mode::serial_in_order,
                                        [&](tbb::flow_control& fc) -> int64_t {
                                          if (next >= ttx * tty) {
                                            fc.stop();
                                            return 0;
                                          }
                                          if (next % ttx == 0) {
                                            for (PyramidBuilder* pb :
                                                 {mask_builder.get(), density_builder.get(),
                                                  heatmap_builder.get()}) {
                                              if (pb != nullptr) ThrowIf(pb->WaitForSinks(pending));
                                            }
                                          }
                                          return next++;
                                        }) &
            tbb::make_filter<int64_t, void>(tbb::filter_mode::parallel, [&](int64_t index) {
              const int64_t tx = index % ttx, ty = index / ttx;
              const int64_t x0 = tx * T, y0 = ty * T;
              const int tw = static_cast<int>(std::min<int64_t>(T, W - x0));
              const int th = static_cast<int>(std::min<int64_t>(T, H - y0));
              const int64_t wx0 = std::max<int64_t>(0, x0 - halo);
              const int64_t wy0 = std::max<int64_t>(0, y0 - halo);
              const int64_t wx1 = std::min(W, x0 + tw + halo), wy1 = std::min(H, y0 + th + halo);
              const int ww = static_cast<int>(wx1 - wx0), wh = static_cast<int>(wy1 - wy0);
              // The blocks whose segments can reach the window.
              const int64_t bxa = std::max<int64_t>(0, (wx0 - reach) / b);
              const int64_t bya = std::max<int64_t>(0, (wy0 - reach) / b);
              const int64_t bxb = std::min(grid.blocks_x, (wx1 + reach + b - 1) / b);
              const int64_t byb = std::min(grid.blocks_y, (wy1 + reach + b - 1) / b);
              const int64_t nbx = bxb - bxa, nby = byb - bya;
              std::vector<float> seg(static_cast<size_t>(nbx * nby) * 4);
              std::vector<float> attr(seg.size()), crack(static_cast<size_t>(nbx * nby));
              ThrowIf(seg_canvas->Read(bxa, bya, nbx, nby, seg.data()));
              ThrowIf(attr_canvas->Read(bxa, bya, nbx, nby, attr.data()));
              ThrowIf(crack_canvas->Read(bxa, bya, nbx, nby, crack.data()));

              std::vector<uint8_t> win(static_cast<size_t>(ww) * wh, 0);
              for (int64_t k = 0; k < nbx * nby; ++k) {
                if (crack[k] < 0.5f) continue;
                const float* s = &seg[k * 4];
                DrawCrackSegment(CrackSegment{s[0], s[1], s[2], s[3]}, attr[k * 4 + kAttrWidth],
                                 (bxa + k % nbx) * b, (bya + k / nbx) * b, wx0, wy0, win.data(), ww,
                                 wh, ww);
              }
              CleanCrackMask(win.data(), ww, wh, ww, o.detect.mask,
                             WindowEdges{wx0 == 0, wy0 == 0, wx1 == W, wy1 == H});
              const int cx = static_cast<int>(x0 - wx0), cy = static_cast<int>(y0 - wy0);
              if (mask_builder != nullptr) {
                ThrowIf(mask_builder->AddTile(tx, ty, win.data() + cy * ww + cx, ww));
              }

              // Skeleton pieces of the core, with widths from the distance to background.
              {
                cv::Mat m(wh, ww, CV_8U, win.data());
                if (cv::countNonZero(m(cv::Rect(cx, cy, tw, th))) > 0) {
                  cv::Mat dist;
                  cv::distanceTransform(m, dist, cv::DIST_L2, 3);
                  dist = dist * 2.0 - 1.0;
                  std::vector<uint8_t> sk = win;
                  ThinZhangSuen(sk.data(), ww, wh, ww);
                  collector.Add(TraceSkeleton(sk.data(), dist.ptr<float>(), ww, wh, ww, wx0, wy0,
                                              cx, cy, cx + tw, cy + th));
                }
              }

              {
                std::vector<float> dens(static_cast<size_t>(tw) * th);
                ThrowIf(DensityTile(*crack_table, *valid_table, dopt, x0, y0, tw, th, dens.data()));
                // No-data pixels: those whose own block is not valid.
                std::vector<uint8_t> rgba(static_cast<size_t>(tw) * th * 4);
                std::vector<double> local_max(static_cast<size_t>(segments), 0.0);
                std::vector<int64_t> seg_of(tw);
                for (int i = 0; i < tw; ++i) {
                  seg_of[i] = std::clamp<int64_t>(
                      SegmentOf(static_cast<double>(x0 + i), o.frame, o.segment_m) - first_segment,
                      0, segments - 1);
                }
                for (int j = 0; j < th; ++j) {
                  const int64_t by = std::clamp<int64_t>((y0 + j) / b, bya, byb - 1);
                  for (int i = 0; i < tw; ++i) {
                    const int64_t bx = std::clamp<int64_t>((x0 + i) / b, bxa, bxb - 1);
                    const bool ok = attr[((by - bya) * nbx + (bx - bxa)) * 4 + kAttrValid] > 0.5f;
                    float& d = dens[static_cast<size_t>(j) * tw + i];
                    if (!ok) d = 0.f;
                    local_max[seg_of[i]] = std::max<double>(local_max[seg_of[i]], d);
                    const std::array<uint8_t, 4> c = HeatmapColour(ok ? d : -1.f, o.density_max);
                    std::copy(c.begin(), c.end(), &rgba[(static_cast<size_t>(j) * tw + i) * 4]);
                  }
                }
                {
                  std::lock_guard lock(max_mutex);
                  for (int64_t k = 0; k < segments; ++k) {
                    max_density[k] = std::max(max_density[k], local_max[k]);
                  }
                }
                if (density_builder != nullptr)
                  ThrowIf(density_builder->AddTile(tx, ty, dens.data()));
                if (heatmap_builder != nullptr)
                  ThrowIf(heatmap_builder->AddTile(tx, ty, rgba.data()));
              }
              progress.Advance();
            }));
    for (PyramidBuilder* pb : {mask_builder.get(), density_builder.get(), heatmap_builder.get()}) {
      if (pb != nullptr) ThrowIf(pb->Finish());
    }
    progress.Finish();
    summary.polylines = collector.Finish(1.0, o.min_polyline_px);
    summary.regions = ComputeRegionStats(W, b, o.frame, o.segment_m, *crack_table, *valid_table,
                                         summary.polylines, max_density);
    summary.seconds_maps = Seconds(start);
    summary.cache_peak_bytes = cache->peak_bytes();
  } catch (const StatusError& e) {
    return e.status();
  }
  return summary;
}

}  // namespace soffit
