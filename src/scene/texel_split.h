// A triangle cut along a texture's texel grid, for emissive textures read exactly: every piece
// lies inside one texel, so with nearest-texel lookup its emission is one constant and the
// renderer's emitters (constant radiance per triangle) hold the texture without approximation.
#pragma once
#include <array>
#include <cstddef>
#include <vector>

namespace restir {

/// Barycentrics (of corners 1 and 2) of a point of the original triangle.
using Bary = std::array<double, 2>;

struct TexelPiece {
  std::array<Bary, 3> corners;  // counter-clockwise as the original triangle
  long long texelX, texelY;     // the texel the piece lies in (before wrapping)
};

/// Cuts the triangle whose corners are at texel coordinates `texel` (x to the right, y down; texel
/// (i, j) covers [i, i + 1) x [j, j + 1)) into triangles each inside one texel, in double
/// precision. A triangle of zero texture area comes back whole, in the texel of its centroid.
/// Returns false (and no pieces) when the triangle crosses more than `maxCells` texels.
bool splitAlongTexels(const std::array<std::array<double, 2>, 3>& texel, size_t maxCells,
                      std::vector<TexelPiece>& pieces);

}  // namespace restir
