// soffit_bench_texture OUT.tif WIDTH HEIGHT [SEED]: a real-looking concrete mosaic of any
// size, as a tiled (Big)TIFF, JPEG quality 90, for the pyramid benchmark.
//
// A swatch of the synthetic soffit (tools/synth/synth_surface.h: paste tone, aggregate, pores,
// stains, cracks, markers) is rendered once at 0.5 mm/px; the big image is then laid out of
// 2048-pixel blocks, each a randomly offset, flipped and re-toned view into the swatch, so a
// 4-gigapixel input takes minutes to make rather than the hours a full render would, yet is
// texture all the way through, not noise. Memory: the swatch (48 MiB) plus a row of tiles.
#include <tiffio.h>
#include <tbb/parallel_for.h>

#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <string>
#include <vector>

#include "tools/synth/srgb.h"
#include "tools/synth/synth_params.h"
#include "tools/synth/synth_surface.h"

namespace {

constexpr int kSwatch = 4096;
constexpr int kTile = 256;
constexpr int kBlock = 2048;

uint64_t Mix(uint64_t x) {
  x ^= x >> 33;
  x *= 0xff51afd7ed558ccdULL;
  x ^= x >> 33;
  x *= 0xc4ceb9fe1a85ec53ULL;
  return x ^ (x >> 33);
}

}  // namespace

int main(int argc, char** argv) {
  if (argc < 4) {
    std::fprintf(stderr, "usage: soffit_bench_texture OUT.tif WIDTH HEIGHT [SEED]\n");
    return 2;
  }
  const char* out = argv[1];
  const int64_t width = std::atoll(argv[2]), height = std::atoll(argv[3]);
  const uint64_t seed = argc > 4 ? std::strtoull(argv[4], nullptr, 10) : 7;
  if (width <= 0 || height <= 0) {
    std::fprintf(stderr, "soffit_bench_texture: WIDTH and HEIGHT must be positive\n");
    return 2;
  }

  soffit::SynthParams params;
  params.seed = seed;
  params.crack_density = 3.0;
  const double gsd = 0.0005;
  soffit::Plane plane;
  plane.u_max = plane.v_max = kSwatch * gsd;
  const soffit::SynthSurface surface(params, plane);
  std::vector<uint8_t> swatch(static_cast<size_t>(kSwatch) * kSwatch * 3);
  tbb::parallel_for(0, kSwatch, [&](int y) {
    for (int x = 0; x < kSwatch; ++x) {
      const Eigen::Vector3d a = surface.Albedo((x + 0.5) * gsd, (y + 0.5) * gsd, gsd);
      uint8_t* p = &swatch[(static_cast<size_t>(y) * kSwatch + x) * 3];
      for (int c = 0; c < 3; ++c) p[c] = soffit::EncodeSrgb8(a[c]);
    }
  });

  const bool big = width * height * 3 > (int64_t{3} << 30);
  TIFF* tif = TIFFOpen(out, big ? "w8" : "w");
  if (tif == nullptr) {
    std::fprintf(stderr, "soffit_bench_texture: %s: cannot create\n", out);
    return 1;
  }
  TIFFSetField(tif, TIFFTAG_IMAGEWIDTH, static_cast<uint32_t>(width));
  TIFFSetField(tif, TIFFTAG_IMAGELENGTH, static_cast<uint32_t>(height));
  TIFFSetField(tif, TIFFTAG_SAMPLESPERPIXEL, 3);
  TIFFSetField(tif, TIFFTAG_BITSPERSAMPLE, 8);
  TIFFSetField(tif, TIFFTAG_PLANARCONFIG, PLANARCONFIG_CONTIG);
  TIFFSetField(tif, TIFFTAG_TILEWIDTH, kTile);
  TIFFSetField(tif, TIFFTAG_TILELENGTH, kTile);
  TIFFSetField(tif, TIFFTAG_COMPRESSION, COMPRESSION_JPEG);
  TIFFSetField(tif, TIFFTAG_PHOTOMETRIC, PHOTOMETRIC_YCBCR);
  TIFFSetField(tif, TIFFTAG_YCBCRSUBSAMPLING, 2, 2);
  TIFFSetField(tif, TIFFTAG_JPEGQUALITY, 90);
  TIFFSetField(tif, TIFFTAG_JPEGCOLORMODE, JPEGCOLORMODE_RGB);

  const int64_t tiles_x = (width + kTile - 1) / kTile, tiles_y = (height + kTile - 1) / kTile;
  const size_t tile_bytes = static_cast<size_t>(kTile) * kTile * 3;
  std::vector<uint8_t> row(tile_bytes * tiles_x);
  for (int64_t ty = 0; ty < tiles_y; ++ty) {
    tbb::parallel_for(int64_t{0}, tiles_x, [&](int64_t tx) {
      uint8_t* tile = &row[tile_bytes * tx];
      for (int y = 0; y < kTile; ++y) {
        for (int x = 0; x < kTile; ++x) {
          const int64_t gx = tx * kTile + x, gy = ty * kTile + y;
          const uint64_t h = Mix(seed * 0x9e3779b97f4a7c15ULL ^
                                 (static_cast<uint64_t>(gx / kBlock) << 32 | (gy / kBlock)));
          int64_t sx = (gx % kBlock + static_cast<int64_t>(h % kSwatch)) % kSwatch;
          int64_t sy = (gy % kBlock + static_cast<int64_t>((h >> 16) % kSwatch)) % kSwatch;
          if (h & (1ull << 40)) sx = kSwatch - 1 - sx;
          if (h & (1ull << 41)) sy = kSwatch - 1 - sy;
          const int gain = 224 + static_cast<int>((h >> 44) % 64);  // 0.875 .. 1.12 in /256
          const uint8_t* s = &swatch[(static_cast<size_t>(sy) * kSwatch + sx) * 3];
          uint8_t* d = &tile[(static_cast<size_t>(y) * kTile + x) * 3];
          for (int c = 0; c < 3; ++c) d[c] = static_cast<uint8_t>(std::min(255, s[c] * gain / 256));
        }
      }
    });
    for (int64_t tx = 0; tx < tiles_x; ++tx) {
      const uint32_t index = TIFFComputeTile(tif, static_cast<uint32_t>(tx * kTile),
                                             static_cast<uint32_t>(ty * kTile), 0, 0);
      if (TIFFWriteEncodedTile(tif, index, &row[tile_bytes * tx], tile_bytes) < 0) {
        std::fprintf(stderr, "soffit_bench_texture: %s: write failed\n", out);
        TIFFClose(tif);
        return 1;
      }
    }
  }
  TIFFClose(tif);
  return 0;
}
