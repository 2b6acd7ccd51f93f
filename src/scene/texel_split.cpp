#include "scene/texel_split.h"

#include <algorithm>
#include <cmath>

namespace restir {

namespace {
/// A polygon corner: its texel coordinates and its barycentrics.
struct Corner {
  double x, y, b1, b2;
};
using Polygon = std::vector<Corner>;

Corner lerp(const Corner& a, const Corner& b, double t) {
  return {a.x + (b.x - a.x) * t, a.y + (b.y - a.y) * t, a.b1 + (b.b1 - a.b1) * t, a.b2 + (b.b2 - a.b2) * t};
}

/// Sutherland-Hodgman against one axis-aligned half-plane: keeps coord(axis) >= c (keepAbove)
/// or <= c.
Polygon clip(const Polygon& in, int axis, double c, bool keepAbove) {
  Polygon out;
  const size_t n = in.size();
  for (size_t i = 0; i < n; ++i) {
    const Corner& a = in[i];
    const Corner& b = in[(i + 1) % n];
    const double da = (axis == 0 ? a.x : a.y) - c, db = (axis == 0 ? b.x : b.y) - c;
    const bool ina = keepAbove ? da >= 0 : da <= 0, inb = keepAbove ? db >= 0 : db <= 0;
    if (ina) out.push_back(a);
    if (ina != inb) out.push_back(lerp(a, b, da / (da - db)));
  }
  return out;
}

double area2(const Polygon& p) {
  double s = 0;
  for (size_t i = 0; i < p.size(); ++i) {
    const Corner &a = p[i], &b = p[(i + 1) % p.size()];
    s += a.x * b.y - b.x * a.y;
  }
  return s;
}
}  // namespace

bool splitAlongTexels(const std::array<std::array<double, 2>, 3>& t, size_t maxCells, std::vector<TexelPiece>& pieces) {
  pieces.clear();
  const Polygon tri = {{t[0][0], t[0][1], 0, 0}, {t[1][0], t[1][1], 1, 0}, {t[2][0], t[2][1], 0, 1}};
  const double total = area2(tri);
  const double xmin = std::min({t[0][0], t[1][0], t[2][0]}), xmax = std::max({t[0][0], t[1][0], t[2][0]});
  const double ymin = std::min({t[0][1], t[1][1], t[2][1]}), ymax = std::max({t[0][1], t[1][1], t[2][1]});
  if (!std::isfinite(total)) return false;
  // No texture area: one piece, the centroid's texel.
  if (std::fabs(total) < 1e-12) {
    const double cx = (t[0][0] + t[1][0] + t[2][0]) / 3, cy = (t[0][1] + t[1][1] + t[2][1]) / 3;
    pieces.push_back({{Bary{0, 0}, Bary{1, 0}, Bary{0, 1}}, (long long)std::floor(cx), (long long)std::floor(cy)});
    return true;
  }
  const long long i0 = (long long)std::floor(xmin), i1 = (long long)std::ceil(xmax);
  const long long j0 = (long long)std::floor(ymin), j1 = (long long)std::ceil(ymax);
  if (double(i1 - i0) * double(j1 - j0) > double(maxCells)) return false;
  // Rows first, then the texels of each row; each cell's polygon fan-triangulated.
  for (long long j = j0; j < j1; ++j) {
    Polygon row = clip(clip(tri, 1, double(j), true), 1, double(j + 1), false);
    if (row.size() < 3) continue;
    for (long long i = i0; i < i1; ++i) {
      Polygon cell = clip(clip(row, 0, double(i), true), 0, double(i + 1), false);
      if (cell.size() < 3 || std::fabs(area2(cell)) <= std::fabs(total) * 1e-12) continue;
      // Clipping keeps the corners' order, so every piece keeps the triangle's winding.
      for (size_t k = 1; k + 1 < cell.size(); ++k) {
        if (std::fabs(area2({cell[0], cell[k], cell[k + 1]})) <= std::fabs(total) * 1e-12) continue;
        TexelPiece p;
        p.corners = {Bary{cell[0].b1, cell[0].b2}, Bary{cell[k].b1, cell[k].b2}, Bary{cell[k + 1].b1, cell[k + 1].b2}};
        p.texelX = i, p.texelY = j;
        pieces.push_back(p);
      }
    }
  }
  return true;
}

}  // namespace restir
