// Folders of labelled crack images for `soffit crack-train` and `soffit crack-eval`: an
// image folder and a mask folder whose files pair up by name stem (image/001.jpg with
// masks/001.png); a non-zero mask pixel is crack (see ReadMaskImage for "uncertain"). Images
// without a mask are skipped (and counted), so a folder with extra unlabelled images works as it
// is.
//
// Selection by fold: "i/N" keeps the images whose position in name order is i modulo N, so
// `crack-train --exclude-fold 0/2` and `crack-eval --fold 0/2` split one folder into disjoint
// training and test halves.
//
// Thread safety: free functions without shared state.
#pragma once

#include <cstdint>
#include <filesystem>
#include <string>
#include <vector>

#include "io/status.h"

namespace soffit {

struct LabelledImage {
  std::string name;  // the shared stem
  std::filesystem::path image;
  std::filesystem::path mask;
};

struct LabelledFolder {
  std::vector<LabelledImage> images;  // sorted by name
  int unlabelled = 0;                 // images with no mask
};

Result<LabelledFolder> FindLabelledImages(const std::filesystem::path& images,
                                          const std::filesystem::path& masks);

struct FoldSelection {
  int index = -1;  // -1: no selection
  int count = 0;
  bool exclude = false;  // keep the other folds instead
};
// Parses "i/N" (0 <= i < N, N >= 2); `flag` names the option in errors.
Result<FoldSelection> ParseFold(const std::string& text, const std::string& flag, bool exclude);
std::vector<LabelledImage> SelectFold(const std::vector<LabelledImage>& images,
                                      const FoldSelection& fold);

struct GreyImage8 {
  int width = 0;
  int height = 0;
  std::vector<uint8_t> pixels;  // packed rows
};

// An image as 8-bit grey (Rec. 601 luma of RGB; the first channel of anything else).
Result<GreyImage8> ReadGreyImage(const std::filesystem::path& path);
// A mask, which must be `width` x `height`, as 0 background / 255 crack; in a mask that uses
// 255, other non-zero values are kept as 128, "uncertain" (crack_detector.h LabelBlocks; the
// synthetic patches mark faint cracks so), while in a mask without 255 every non-zero value
// is crack (0/1 masks).
Result<GreyImage8> ReadMaskImage(const std::filesystem::path& path, int width, int height);
// Writes 8-bit grey pixels as PNG (or JPEG by extension).
Status WriteGreyImage(const std::filesystem::path& path, const GreyImage8& image);

}  // namespace soffit
