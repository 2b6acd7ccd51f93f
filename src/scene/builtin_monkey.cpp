// Monkey (simple, few lights): Suzanne (scenes/suzanne.obj, CC0) resting on a ground plane
// in front of a back wall, lit by 1 to 4 square area lights (2 triangles each) that face her.
// The lights are, in order: key (upper left, warm), fill (right, cool), rim (behind, above),
// top. Units: Suzanne is about 1.9 m across, y up, she faces +z.
// Keys: seed (default 1; jitters the light positions by up to 0.15 m), emitters (number of
// area lights, default 3, range 1..4; emissive triangles = 2 x emitters), radiance (scale,
// default 1), light_size (edge length of each light in metres, default 1, range 0.05..4).
// The mesh is found at RESTIR_SOURCE_DIR/scenes/suzanne.obj, else at
// $RESTIR_SCENES_DIR/suzanne.obj; a missing file is an InputError naming the paths tried.
#include <charconv>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>

#include "core/error.h"
#include "scene/builtin.h"
#include "scene/builtin_shapes.h"

namespace restir {

namespace {

std::string suzannePath() {
  namespace fs = std::filesystem;
  std::string tried;
#ifdef RESTIR_SOURCE_DIR
  {
    std::string path = std::string(RESTIR_SOURCE_DIR) + "/scenes/suzanne.obj";
    if (fs::exists(path)) return path;
    tried = path;
  }
#endif
  if (const char* dir = std::getenv("RESTIR_SCENES_DIR")) {
    std::string path = std::string(dir) + "/suzanne.obj";
    if (fs::exists(path)) return path;
    tried += (tried.empty() ? "" : ", ") + path;
  }
  throw InputError("builtin:monkey: suzanne.obj not found (tried " + (tried.empty() ? std::string("nothing") : tried) +
                   "; set RESTIR_SCENES_DIR to the folder that holds it)");
}

/// Minimal OBJ reader for our own committed mesh: `v x y z` and `f a b c ...` lines
/// (indices may be negative or carry /vt/vn parts, polygons are fanned); the rest is ignored.
Scene readPositionsAndFaces(const std::string& path, uint32_t material) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw InputError(path + ": cannot open");
  std::stringstream buf;
  buf << in.rdbuf();
  const std::string text = buf.str();
  Scene m;
  std::vector<uint32_t> poly;
  size_t lineNo = 0, pos = 0;
  auto fail = [&](const std::string& what) { throw InputError(path + ":" + std::to_string(lineNo) + ": " + what); };
  while (pos < text.size()) {
    size_t end = text.find('\n', pos);
    if (end == std::string::npos) end = text.size();
    ++lineNo;
    const char* p = text.data() + pos;
    const char* e = text.data() + end;
    pos = end + 1;
    auto skipSpace = [&] {
      while (p < e && (*p == ' ' || *p == '\t' || *p == '\r')) ++p;
    };
    skipSpace();
    if (e - p < 2 || p[1] != ' ' || (p[0] != 'v' && p[0] != 'f')) continue;
    char kind = p[0];
    p += 2;
    if (kind == 'v') {
      float xyz[3];
      for (float& c : xyz) {
        skipSpace();
        auto r = std::from_chars(p, e, c);
        if (r.ec != std::errc()) fail("bad vertex coordinate");
        p = r.ptr;
      }
      m.positions.push_back({xyz[0], xyz[1], xyz[2]});
    } else {
      poly.clear();
      for (;;) {
        skipSpace();
        if (p >= e) break;
        long idx = 0;
        auto r = std::from_chars(p, e, idx);
        if (r.ec != std::errc()) fail("bad face index");
        p = r.ptr;
        while (p < e && *p != ' ' && *p != '\t' && *p != '\r') ++p;  // skip /vt/vn
        long n = long(m.positions.size());
        long i = idx > 0 ? idx - 1 : n + idx;
        if (idx == 0 || i < 0 || i >= n) fail("face index " + std::to_string(idx) + " out of range");
        poly.push_back(uint32_t(i));
      }
      if (poly.size() < 3) fail("face with fewer than 3 vertices");
      for (size_t k = 1; k + 1 < poly.size(); ++k) m.triangles.push_back({{poly[0], poly[k], poly[k + 1]}, material});
    }
  }
  if (m.triangles.empty()) throw InputError(path + ": no faces");
  return m;
}

}  // namespace

Scene makeMonkey(Params& p) {
  uint64_t seed = uint64_t(p.getInt("seed", 1));
  int lights = int(p.getInt("emitters", 3, 1, 4));
  float radiance = float(p.getFloat("radiance", 1.0, 0.0, 1e6));
  float lightSize = float(p.getFloat("light_size", 1.0, 0.05, 4.0));

  Scene s;
  uint32_t ground = addMaterial(s, "ground", {0.5f, 0.5f, 0.5f});
  uint32_t wall = addMaterial(s, "wall", {0.6f, 0.58f, 0.55f});
  uint32_t skin = addMaterial(s, "suzanne", {0.8f, 0.55f, 0.3f});

  // Suzanne: her lowest point rests on the ground (y = 0), centred at the origin.
  Scene mesh = readPositionsAndFaces(suzannePath(), skin);
  Box mb = mesh.bounds();
  float lift = -mb.lo.y;
  s.positions.reserve(mesh.positions.size() + 64);
  s.triangles.reserve(mesh.triangles.size() + 64);
  s.append(mesh);
  for (Vec3& v : s.positions) v.y += lift;
  // (s.append copied no materials: the mesh's triangles already use index `skin`.)

  Vec3 centre{0, lift, 0};
  addQuad(s, {-6, 0, 6}, {6, 0, 6}, {6, 0, -4}, {-6, 0, -4}, ground);  // front +y
  addQuad(s, {-6, 0, -4}, {6, 0, -4}, {6, 6, -4}, {-6, 6, -4}, wall);  // front +z

  struct LightSpec {
    Vec3 pos;
    Vec3 colour;
    float power;
  };
  const LightSpec specs[4] = {
      {{-2.2f, 3.0f, 2.4f}, {1.0f, 0.85f, 0.65f}, 12.0f},  // key
      {{2.8f, 1.6f, 2.0f}, {0.65f, 0.8f, 1.0f}, 5.0f},     // fill
      {{0.6f, 3.2f, -2.6f}, {1.0f, 1.0f, 1.0f}, 10.0f},    // rim
      {{0.0f, 4.5f, 0.3f}, {1.0f, 0.95f, 0.9f}, 6.0f},     // top
  };
  shapes::Rng rng(seed, 0x40BE7);
  for (int i = 0; i < lights; ++i) {
    Vec3 c = specs[i].pos + Vec3(rng.uniform(-0.15f, 0.15f), rng.uniform(-0.15f, 0.15f), rng.uniform(-0.15f, 0.15f));
    uint32_t m =
        addMaterial(s, "light_" + std::to_string(i), {0.8f, 0.8f, 0.8f}, specs[i].colour * (specs[i].power * radiance));
    Vec3 n = normalize(centre - c);  // face Suzanne
    Vec3 u = normalize(cross(std::fabs(n.y) > 0.99f ? Vec3(1, 0, 0) : Vec3(0, 1, 0), n));
    Vec3 v = cross(n, u);  // cross(u, v) = n
    shapes::addRect(s, c, u * (0.5f * lightSize), v * (0.5f * lightSize), m);
  }

  s.camera.position = {0.0f, 1.4f, 3.7f};
  s.camera.target = {0.0f, 0.7f, 0.0f};
  s.camera.up = {0, 1, 0};
  s.camera.fovYDeg = 35.0f;
  s.camera.width = 640;
  s.camera.height = 360;
  return s;
}

}  // namespace restir
