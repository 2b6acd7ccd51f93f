// Small vector math for the renderer: 3-vectors in float, axis-aligned boxes, affine transforms.
#pragma once
#include <algorithm>
#include <cmath>
#include <cstdint>
#include <limits>

namespace restir {

constexpr float kPi = 3.14159265358979323846f;
constexpr float kInvPi = 1.0f / kPi;
constexpr float kInf = std::numeric_limits<float>::infinity();

struct Vec2 {
  float x = 0, y = 0;
};

struct Vec3 {
  float x = 0, y = 0, z = 0;
  constexpr Vec3() = default;
  constexpr Vec3(float x_, float y_, float z_) : x(x_), y(y_), z(z_) {}
  constexpr explicit Vec3(float s) : x(s), y(s), z(s) {}
  float operator[](int i) const { return i == 0 ? x : (i == 1 ? y : z); }
  float& operator[](int i) { return i == 0 ? x : (i == 1 ? y : z); }
};

inline Vec3 operator+(Vec3 a, Vec3 b) { return {a.x + b.x, a.y + b.y, a.z + b.z}; }
inline Vec3 operator-(Vec3 a, Vec3 b) { return {a.x - b.x, a.y - b.y, a.z - b.z}; }
inline Vec3 operator-(Vec3 a) { return {-a.x, -a.y, -a.z}; }
inline Vec3 operator*(Vec3 a, Vec3 b) { return {a.x * b.x, a.y * b.y, a.z * b.z}; }
inline Vec3 operator*(Vec3 a, float s) { return {a.x * s, a.y * s, a.z * s}; }
inline Vec3 operator*(float s, Vec3 a) { return a * s; }
inline Vec3 operator/(Vec3 a, float s) { return a * (1.0f / s); }
inline Vec3& operator+=(Vec3& a, Vec3 b) { return a = a + b; }
inline Vec3& operator*=(Vec3& a, float s) { return a = a * s; }
inline float dot(Vec3 a, Vec3 b) { return a.x * b.x + a.y * b.y + a.z * b.z; }
inline Vec3 cross(Vec3 a, Vec3 b) { return {a.y * b.z - a.z * b.y, a.z * b.x - a.x * b.z, a.x * b.y - a.y * b.x}; }
inline float length(Vec3 a) { return std::sqrt(dot(a, a)); }
inline Vec3 normalize(Vec3 a) { return a / length(a); }
inline Vec3 vmin(Vec3 a, Vec3 b) { return {std::min(a.x, b.x), std::min(a.y, b.y), std::min(a.z, b.z)}; }
inline Vec3 vmax(Vec3 a, Vec3 b) { return {std::max(a.x, b.x), std::max(a.y, b.y), std::max(a.z, b.z)}; }
inline float maxComponent(Vec3 a) { return std::max(a.x, std::max(a.y, a.z)); }
inline bool isFinite(Vec3 a) { return std::isfinite(a.x) && std::isfinite(a.y) && std::isfinite(a.z); }
/// Rec. 709 luminance of a linear RGB value.
inline float luminance(Vec3 c) { return 0.2126f * c.x + 0.7152f * c.y + 0.0722f * c.z; }

/// Axis-aligned box; empty when lo > hi on any axis.
struct Box {
  Vec3 lo{kInf, kInf, kInf};
  Vec3 hi{-kInf, -kInf, -kInf};
  void extend(Vec3 p) {
    lo = vmin(lo, p);
    hi = vmax(hi, p);
  }
  void extend(const Box& b) {
    lo = vmin(lo, b.lo);
    hi = vmax(hi, b.hi);
  }
  bool empty() const { return lo.x > hi.x || lo.y > hi.y || lo.z > hi.z; }
  bool contains(Vec3 p) const {
    return p.x >= lo.x && p.x <= hi.x && p.y >= lo.y && p.y <= hi.y && p.z >= lo.z && p.z <= hi.z;
  }
  /// Closed boxes: touching counts as overlapping.
  bool overlaps(const Box& b) const {
    return b.lo.x <= hi.x && b.hi.x >= lo.x && b.lo.y <= hi.y && b.hi.y >= lo.y && b.lo.z <= hi.z && b.hi.z >= lo.z;
  }
  Vec3 center() const { return (lo + hi) * 0.5f; }
  Vec3 diagonal() const { return hi - lo; }
};

/// Orthonormal basis around a unit normal (Duff et al. 2017).
struct Frame {
  Vec3 s, t, n;
  explicit Frame(Vec3 n_) : n(n_) {
    float sign = std::copysign(1.0f, n.z);
    float a = -1.0f / (sign + n.z);
    float b = n.x * n.y * a;
    s = {1.0f + sign * n.x * n.x * a, sign * b, -sign * n.x};
    t = {b, sign + n.y * n.y * a, -n.y};
  }
  Vec3 toWorld(Vec3 v) const { return s * v.x + t * v.y + n * v.z; }
};

/// A stack array of N T left uninitialised (for scratch arrays whose elements are all written
/// before they are read, where zeroing them would cost more than the work that uses them).
template <class T, int N>
struct Uninitialized {
  union {
    T v[N];
  };
  Uninitialized() {}
  T& operator[](int i) { return v[i]; }
  const T& operator[](int i) const { return v[i]; }
  operator T*() { return v; }
};

/// The cell of coordinate v in a grid of side `cell`: floor(v / cell), clamped to +-1e9 (a
/// NaN goes to the low end).
inline int32_t clampedCell(double t) { return int32_t(t >= -1e9 && t <= 1e9 ? t : (t > 0 ? 1e9 : -1e9)); }
inline int32_t gridCell(float v, double cell) { return clampedCell(std::floor(double(v) / cell)); }
/// gridCell by a multiply with invCell = 1 / cell instead of a division: the same cell but
/// where v lies within rounding of a boundary, where it may give the neighbour (for caches
/// that check the cell's bounds before they use it).
inline int32_t gridCellNear(float v, double invCell) { return clampedCell(std::floor(double(v) * invCell)); }
/// gridCell for one side, by a multiply with 1 / side: the same cell, bit for bit. The product
/// is within 2^-51 of the quotient relatively, so where it lies more than 2^-48 (relatively)
/// from both integers around it, its floor is the quotient's; elsewhere (and for NaN or
/// infinite v) the division decides.
struct GridCells {
  double side = 1, inv = 1;
  GridCells() = default;
  explicit GridCells(double s) : side(s), inv(1.0 / s) {}
  int32_t operator()(float v) const {
    const double t = double(v) * inv, f = std::floor(t), margin = std::abs(t) * 0x1p-48;
    if (t - f > margin && f + 1.0 - t > margin) return clampedCell(f);
    return gridCell(v, side);
  }
};
/// A spatial hash of grid cell (i, j, k) and a tag, for direct-mapped caches.
inline uint32_t gridHash(int32_t i, int32_t j, int32_t k, uint32_t tag = 0) {
  return uint32_t(i) * 73856093u ^ uint32_t(j) * 19349663u ^ uint32_t(k) * 83492791u ^ tag * 2654435761u;
}

/// Row-major affine transform (3x4): p' = A p + b.
struct Affine {
  float m[3][4] = {{1, 0, 0, 0}, {0, 1, 0, 0}, {0, 0, 1, 0}};
  Vec3 point(Vec3 p) const {
    return {m[0][0] * p.x + m[0][1] * p.y + m[0][2] * p.z + m[0][3],
            m[1][0] * p.x + m[1][1] * p.y + m[1][2] * p.z + m[1][3],
            m[2][0] * p.x + m[2][1] * p.y + m[2][2] * p.z + m[2][3]};
  }
  Vec3 vector(Vec3 v) const {
    return {m[0][0] * v.x + m[0][1] * v.y + m[0][2] * v.z, m[1][0] * v.x + m[1][1] * v.y + m[1][2] * v.z,
            m[2][0] * v.x + m[2][1] * v.y + m[2][2] * v.z};
  }
  /// this * o (apply o first).
  Affine operator*(const Affine& o) const {
    Affine r;
    for (int i = 0; i < 3; ++i)
      for (int j = 0; j < 4; ++j) {
        float v = (j == 3) ? m[i][3] : 0.0f;
        for (int k = 0; k < 3; ++k) v += m[i][k] * o.m[k][j];
        r.m[i][j] = v;
      }
    return r;
  }
  float determinant() const {
    return m[0][0] * (m[1][1] * m[2][2] - m[1][2] * m[2][1]) - m[0][1] * (m[1][0] * m[2][2] - m[1][2] * m[2][0]) +
           m[0][2] * (m[1][0] * m[2][1] - m[1][1] * m[2][0]);
  }
  static Affine translate(Vec3 t) {
    Affine a;
    a.m[0][3] = t.x;
    a.m[1][3] = t.y;
    a.m[2][3] = t.z;
    return a;
  }
  static Affine scale(Vec3 s) {
    Affine a;
    a.m[0][0] = s.x;
    a.m[1][1] = s.y;
    a.m[2][2] = s.z;
    return a;
  }
  /// Rotation by `deg` degrees about a unit axis (right-handed).
  static Affine rotate(Vec3 axis, float deg) {
    float r = deg * kPi / 180.0f, c = std::cos(r), s = std::sin(r), t = 1 - c;
    Vec3 u = normalize(axis);
    Affine a;
    a.m[0][0] = t * u.x * u.x + c;
    a.m[0][1] = t * u.x * u.y - s * u.z;
    a.m[0][2] = t * u.x * u.z + s * u.y;
    a.m[1][0] = t * u.x * u.y + s * u.z;
    a.m[1][1] = t * u.y * u.y + c;
    a.m[1][2] = t * u.y * u.z - s * u.x;
    a.m[2][0] = t * u.x * u.z - s * u.y;
    a.m[2][1] = t * u.y * u.z + s * u.x;
    a.m[2][2] = t * u.z * u.z + c;
    return a;
  }
};

}  // namespace restir
