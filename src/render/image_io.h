// Image files: linear float RGB OpenEXR, sRGB PNG previews. Writes are atomic (a temporary
// name, then rename), so an interrupted run never leaves a half-written image.
#pragma once
#include <string>
#include <vector>

#include "core/math.h"

namespace restir {

struct Image {
  int width = 0, height = 0;
  std::vector<Vec3> pixels;  // row-major, row 0 at the top
};

void writeExr(const std::string& path, const Image& img);
/// Throws InputError when the file is missing or not an RGB EXR.
Image readExr(const std::string& path);
/// sRGB-encoded 8-bit PNG of img * 2^exposure.
void writePng(const std::string& path, const Image& img, float exposure = 0.0f);
/// Linear radiance to an 8-bit sRGB value (clamped to [0, 1]; non-finite values 0), as the PNG
/// previews encode it.
unsigned char srgb8(float linear);
/// Writes `text` to path atomically.
void writeTextAtomic(const std::string& path, const std::string& text);

/// Root-mean-square error over all pixels and the three channels. Sizes must match.
double rmse(const Image& a, const Image& b);
/// Relative MSE of a against the reference ref, as ReSTIR papers report it: the mean over
/// pixels and channels of (a - ref)^2 / (ref^2 + 0.01).
double relMse(const Image& a, const Image& ref);

}  // namespace restir
