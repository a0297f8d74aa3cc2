// The sRGB transfer curve as rendering needs it: 16-bit source codes to linear light through
// one table, and linear light back to 8-bit codes for the output.
//
// Rendering interpolates, corrects exposure and blends in linear light (a gain is a product
// there, and a filter's average is the average of the light); sources and outputs are
// sRGB-encoded. Integer sources are taken as sRGB (what cameras write); float sources as
// linear already (OpenEXR's convention).
//
// Thread safety: the tables are built once, thread-safely (function-local statics); the
// functions are pure.
#pragma once

#include <cstdint>

namespace soffit {

// 65536 floats: linear light of the 16-bit sRGB code i (i / 65535 decoded). An 8-bit code c
// read as 16-bit is c * 257, so 8-bit sources land exactly on their own decoded values.
const float* SrgbToLinear16Table();

// Linear light (clamped to [0, 1]) to the nearest 8-bit sRGB code, through a table fine
// enough (1/65536 in linear) that even the darkest codes are reached one by one.
uint8_t LinearToSrgb8(float linear);

double SrgbDecode(double encoded);  // [0, 1] -> [0, 1]
double SrgbEncode(double linear);   // [0, 1] -> [0, 1]

}  // namespace soffit
