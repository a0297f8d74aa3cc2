// Opening a TIFF with libtiff without letting it print: libtiff reports errors and warnings
// through handlers that write to stderr by default, and a library's failures come back as a
// Status instead. Warnings (unknown tags, odd but readable files) are dropped; the first error
// message is kept for the one-line error that names the file.
//
// Thread safety: as libtiff's (one TIFF* per thread at a time). Ownership: the caller closes
// the TIFF* (TIFFClose). `first_error` (may be null: errors dropped too) must outlive the TIFF*,
// because libtiff reports read errors through it long after the open.
#pragma once

#include <tiffio.h>

#include <filesystem>
#include <string>

namespace soffit {

// TIFFOpenExt(file, mode) with the quiet handlers; null when libtiff cannot open it, with
// its first message in *first_error when given (left as it was if it said nothing).
TIFF* OpenTiffQuietly(const std::filesystem::path& file, const char* mode,
                      std::string* first_error);

}  // namespace soffit
