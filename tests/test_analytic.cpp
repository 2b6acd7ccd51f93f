// A diffuse plane under one rectangular emitter: the image must match the closed-form
// irradiance (Lambert's polygon formula) per pixel within the statistical error. The same with
// the emitter's emission from a glTF emissive texture (four quadrants, two lit): the sum of the
// lit quadrants' Lambert irradiance times their texels.
#include <gtest/gtest.h>

#include <array>
#include <cmath>
#include <string>
#include <vector>

#include "lights/emitters.h"
#include "render/camera_model.h"
#include "render_helpers.h"
#include "scene/mesh_builder.h"
#include "scene/scene.h"
#include "stats.h"

using namespace restir;
using namespace restir::test;

namespace {
const Vec3 kLe(2.0f, 1.5f, 1.0f);
const Vec3 kAlbedo(0.5f, 0.6f, 0.7f);
const Vec3 kEmitter[4] = {{-0.5f, -0.5f, 1.0f}, {-0.5f, 0.5f, 1.0f}, {0.5f, 0.5f, 1.0f}, {0.5f, -0.5f, 1.0f}};

Scene planeUnderEmitter() {
  Scene s;
  uint32_t floor = addMaterial(s, "floor", kAlbedo);
  uint32_t light = addMaterial(s, "light", Vec3(0.0f), kLe);
  addQuad(s, {-50, -50, 0}, {50, -50, 0}, {50, 50, 0}, {-50, 50, 0}, floor);  // normal +z
  addQuad(s, kEmitter[0], kEmitter[1], kEmitter[2], kEmitter[3], light);      // normal -z
  s.camera.position = {0, -2.5f, 0.6f};
  s.camera.target = {0, 0.5f, -0.6f};  // the emitter and the plane's edges stay out of view
  s.camera.up = {0, 0, 1};
  s.camera.fovYDeg = 40;
  s.camera.width = 24;
  s.camera.height = 16;
  s.source = "analytic";
  return s;
}

/// Lambert: E(x) = L/2 * |sum_i angle(v_i, v_i+1) * n . normalize(v_i x v_i+1)| (in double),
/// over the rectangle `q` (default: the emitter).
double irradianceFactor(Vec3 xf, Vec3 nf,
                        const std::array<Vec3, 4>& q = {kEmitter[0], kEmitter[1], kEmitter[2], kEmitter[3]}) {
  using D3 = std::array<double, 3>;
  auto sub = [](Vec3 a, Vec3 b) { return D3{double(a.x) - b.x, double(a.y) - b.y, double(a.z) - b.z}; };
  auto dot3 = [](D3 a, D3 b) { return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]; };
  auto unit = [&](D3 a) {
    double l = std::sqrt(dot3(a, a));
    return D3{a[0] / l, a[1] / l, a[2] / l};
  };
  auto cross3 = [](D3 a, D3 b) {
    return D3{a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]};
  };
  D3 n{nf.x, nf.y, nf.z};
  double sum = 0;
  for (int i = 0; i < 4; ++i) {
    D3 a = unit(sub(q[size_t(i)], xf)), b = unit(sub(q[size_t(i + 1) % 4], xf));
    D3 c = cross3(a, b);
    double angle = std::atan2(std::sqrt(dot3(c, c)), dot3(a, b));
    sum += angle * dot3(n, unit(c));
  }
  return 0.5 * std::fabs(sum);
}

/// A part of the emitter (the rectangle x0..x1, y0..y1 at z = 1) with its radiance.
struct Patch {
  float x0, x1, y0, y1;
  Vec3 Le;
};
const std::vector<Patch> kWhole = {{-0.5f, 0.5f, -0.5f, 0.5f, kLe}};

/// Exact pixel value, averaged over the pixel (16x16 midpoints): the emitter (z = 1, facing
/// down) where the camera sees it from below, else the plane's albedo/pi * E.
Image analyticImage(const Scene& s, const std::vector<Patch>& patches = kWhole) {
  CameraModel cam(s.camera);
  Image img{s.camera.width, s.camera.height, std::vector<Vec3>(size_t(s.camera.width) * s.camera.height)};
  const int Q = 16;
  const Vec3 o = s.camera.position;
  for (int py = 0; py < img.height; ++py)
    for (int px = 0; px < img.width; ++px) {
      Vec3 value(0.0f);
      for (int i = 0; i < Q; ++i)
        for (int j = 0; j < Q; ++j) {
          Vec3 d = cam.direction(px + (i + 0.5f) / Q, py + (j + 0.5f) / Q);
          if (d.z > 0) {
            Vec3 xe = o + d * ((1.0f - o.z) / d.z);
            for (const Patch& p : patches)
              if (xe.x >= p.x0 && xe.x <= p.x1 && xe.y >= p.y0 && xe.y <= p.y1) value += p.Le * (1.0f / (Q * Q));
          } else if (d.z < 0) {
            Vec3 x = o + d * (-o.z / d.z);
            if (std::fabs(x.x) > 50 || std::fabs(x.y) > 50) continue;
            for (const Patch& p : patches) {
              const std::array<Vec3, 4> q = {Vec3{p.x0, p.y0, 1}, Vec3{p.x0, p.y1, 1}, Vec3{p.x1, p.y1, 1},
                                             Vec3{p.x1, p.y0, 1}};
              value += kAlbedo * p.Le * float(irradianceFactor(x, {0, 0, 1}, q) / M_PI / (Q * Q));
            }
          }
        }
      img.pixels[size_t(py) * img.width + px] = value;
    }
  return img;
}

void expectMatchesAnalytic(const std::string& method, uint32_t spp, const Scene& s = planeUnderEmitter(),
                           const std::vector<Patch>& patches = kWhole) {
  Image expected = analyticImage(s, patches);
  Rendered r = renderWith(s, method, 1, spp, 42);
  const int m = int(expected.pixels.size()) * 3;
  const double zMax = zThreshold(1e-3, m);
  double sumE = 0, sumR = 0, sumVar = 0;
  for (size_t i = 0; i < expected.pixels.size(); ++i)
    for (int c = 0; c < 3; ++c) {
      double e = expected.pixels[i][c], v = r.mean.pixels[i][c], var = r.varianceOfMean.pixels[i][c];
      sumE += e;
      sumR += v;
      sumVar += var;
      if (e == 0 && v == 0) continue;
      ASSERT_GT(var, 0) << method << " pixel " << i;
      double z = (v - e) / std::sqrt(var);
      EXPECT_LT(std::fabs(z), zMax) << method << " pixel " << i << " channel " << c << ": " << v << " vs " << e;
    }
  // The image mean, a single test with a much smaller error.
  EXPECT_LT(std::fabs(sumR - sumE) / std::sqrt(sumVar), zThreshold(1e-3, 1))
      << method << ": " << sumR << " vs " << sumE;
  EXPECT_GT(sumE, 0);
}

/// tests/data/loaders/emissive_texture.gltf with the analytic scene's camera, and its lit
/// quadrants: factor (1, 0.75, 0.5) x strength 2 = kLe, times texel (0, 0) white and texel
/// (1, 1) orange (sRGB 255, 128, 0).
Scene texturedEmitterScene() {
  Scene s = loadGltf(std::string(RESTIR_SOURCE_DIR) + "/tests/data/loaders/emissive_texture.gltf");
  s.camera = planeUnderEmitter().camera;
  return s;
}
float srgbByte(int v) {
  const float c = float(v) / 255.0f;
  return c <= 0.04045f ? c / 12.92f : std::pow((c + 0.055f) / 1.055f, 2.4f);
}
const std::vector<Patch> kLitQuadrants = {{-0.5f, 0.0f, -0.5f, 0.0f, kLe},
                                          {0.0f, 0.5f, 0.0f, 0.5f, kLe* Vec3(1.0f, srgbByte(128), 0.0f)}};
}  // namespace

TEST(Analytic, UniformMatchesLambert) { expectMatchesAnalytic("uniform", 2048); }
TEST(Analytic, PowerMatchesLambert) { expectMatchesAnalytic("power", 2048); }
TEST(Analytic, ReferenceMatchesLambert) { expectMatchesAnalytic("reference", 1024); }

TEST(Analytic, FormulaSanity) {
  // Directly under a large emitter the factor approaches pi (E = pi L); far away it vanishes.
  EXPECT_GT(irradianceFactor({0, 0, 0.999f}, {0, 0, 1}), 0.99 * M_PI);
  EXPECT_LT(irradianceFactor({0, 0, 0}, {0, 0, 1}), M_PI);
  EXPECT_NEAR(irradianceFactor({100, 0, 0}, {0, 0, 1}), 0.0, 1e-6);
}

TEST(Analytic, PowerMatchesLambertUnderAnEmissiveTexture) {
  expectMatchesAnalytic("power", 2048, texturedEmitterScene(), kLitQuadrants);
}
TEST(Analytic, ReferenceMatchesLambertUnderAnEmissiveTexture) {
  expectMatchesAnalytic("reference", 1024, texturedEmitterScene(), kLitQuadrants);
}

// The textured emitter's pieces: only lit texels emit, and the emitters' power is the integral
// of the emission over the emitter (the lit quadrants' area x their radiance x pi).
TEST(Analytic, EmissiveTextureEmittersHoldTheTexture) {
  const Scene s = texturedEmitterScene();
  const EmitterSet set(s);
  double power = 0, area = 0;
  for (const Emitter& e : set.emitters) power += e.power(), area += e.area();
  EXPECT_NEAR(area, 0.5, 1e-6);  // two of the four quadrants
  double want = 0;
  for (const Patch& p : kLitQuadrants) want += double(luminance(p.Le)) * (p.x1 - p.x0) * (p.y1 - p.y0) * M_PI;
  EXPECT_NEAR(power, want, 1e-5 * want);
}
