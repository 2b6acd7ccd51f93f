#include "scene/scene.h"

#include <cstdio>
#include <cstring>
#include <filesystem>

#include "core/error.h"
#include "core/rng.h"

namespace restir {

void warn(const std::string& message) { std::fprintf(stderr, "warning: %s\n", message.c_str()); }

Vec3 Texture::lookup(Vec2 uv) const {
  if (width <= 0 || height <= 0) return Vec3(1.0f);
  float fx = (uv.x - std::floor(uv.x)) * float(width) - 0.5f;
  float fy = (1.0f - (uv.y - std::floor(uv.y))) * float(height) - 0.5f;
  int x0 = int(std::floor(fx)), y0 = int(std::floor(fy));
  float tx = fx - float(x0), ty = fy - float(y0);
  auto at = [&](int x, int y) {
    x = ((x % width) + width) % width;
    y = ((y % height) + height) % height;
    return texels[size_t(y) * size_t(width) + size_t(x)];
  };
  return (at(x0, y0) * (1 - tx) + at(x0 + 1, y0) * tx) * (1 - ty) +
         (at(x0, y0 + 1) * (1 - tx) + at(x0 + 1, y0 + 1) * tx) * ty;
}

Box Scene::bounds() const {
  Box b;
  for (const Triangle& t : triangles)
    for (uint32_t i : t.v) b.extend(positions[i]);
  return b;
}

namespace {
struct Hasher {
  uint64_t h = 0x5eed5eed5eedull;
  void bytes(const void* p, size_t n) {
    const unsigned char* c = static_cast<const unsigned char*>(p);
    uint64_t word = 0;
    size_t k = 0;
    for (size_t i = 0; i < n; ++i) {
      word |= uint64_t(c[i]) << (8 * k);
      if (++k == 8) {
        h = mix64(h ^ word);
        word = 0;
        k = 0;
      }
    }
    h = mix64(h ^ word ^ (uint64_t(n) << 56));
  }
  template <class T>
  void pod(const T& v) {
    bytes(&v, sizeof(T));
  }
  template <class T>
  void vec(const std::vector<T>& v) {
    pod(v.size());
    if (!v.empty()) bytes(v.data(), v.size() * sizeof(T));
  }
  void camera(const Camera& c) {
    pod(c.position);
    pod(c.target);
    pod(c.up);
    pod(c.fovYDeg);
    pod(c.width);
    pod(c.height);
  }
};
}  // namespace

uint64_t Scene::contentHash() const {
  Hasher h;
  h.vec(positions);
  h.vec(uvs);
  h.vec(triangles);
  h.pod(materials.size());
  for (const Material& m : materials) {
    h.pod(m.albedo);
    h.pod(m.albedoTexture);
    h.pod(m.emission);
    h.pod(m.twoSided);
    if (m.hasUvTransform) h.pod(m.uvTransform);  // (static scenes without one keep their hash)
  }
  h.pod(textures.size());
  for (const Texture& t : textures) {
    h.pod(t.width);
    h.pod(t.height);
    h.vec(t.texels);
  }
  h.camera(camera);
  h.pod(cameraPath.size());
  for (const Camera& c : cameraPath) h.camera(c);
  for (const Animation& a : animations) {
    h.pod(a.firstVertex), h.pod(a.vertexCount), h.pod(a.firstTriangle), h.pod(a.triangleCount);
    h.vec(a.keys), h.pod(a.interpolation), h.pod(a.loop), h.pod(a.parent), h.vec(a.local);
  }
  return h.h;
}

void Scene::validate() const {
  auto where = [&](const std::string& what) { return source + ": " + what; };
  for (size_t i = 0; i < positions.size(); ++i)
    if (!isFinite(positions[i])) throw InputError(where("vertex " + std::to_string(i) + " is not finite (NaN or Inf)"));
  if (!uvs.empty() && uvs.size() != positions.size())
    throw InputError(where("texture coordinates do not match the vertex count"));
  for (size_t i = 0; i < triangles.size(); ++i) {
    const Triangle& t = triangles[i];
    for (uint32_t v : t.v)
      if (v >= positions.size())
        throw InputError(where("triangle " + std::to_string(i) + " refers to vertex " + std::to_string(v) + " of " +
                               std::to_string(positions.size())));
    if (t.material >= materials.size())
      throw InputError(where("triangle " + std::to_string(i) + " refers to material " + std::to_string(t.material) +
                             " of " + std::to_string(materials.size())));
  }
  for (const Material& m : materials) {
    if (!isFinite(m.albedo) || !isFinite(m.emission))
      throw InputError(where("material '" + m.name + "' has a non-finite colour"));
    if (m.emission.x < 0 || m.emission.y < 0 || m.emission.z < 0)
      throw InputError(where("material '" + m.name + "' has negative emission"));
    if (m.albedo.x < 0 || m.albedo.y < 0 || m.albedo.z < 0)
      throw InputError(where("material '" + m.name + "' has a negative albedo"));
    if (m.albedoTexture >= int(textures.size()))
      throw InputError(where("material '" + m.name + "' refers to a missing texture"));
  }
  auto checkCamera = [&](const Camera& c) {
    if (!isFinite(c.position) || !isFinite(c.target) || !isFinite(c.up) || !std::isfinite(c.fovYDeg))
      throw InputError(where("camera has non-finite values"));
    if (!(c.fovYDeg > 0 && c.fovYDeg < 180)) throw InputError(where("camera fov_y_deg must be in (0, 180)"));
    Vec3 d = c.target - c.position;
    if (length(d) <= 0 || length(cross(d, c.up)) <= 1e-12f * length(d) * length(c.up))
      throw InputError(where("camera target equals its position or is parallel to up"));
  };
  checkCamera(camera);
  for (const Camera& c : cameraPath) checkCamera(c);
  // Animations: disjoint ranges, each mesh's triangles on its own vertices.
  std::vector<int32_t> owner(positions.size(), -1);
  std::vector<char> moving(triangles.size(), 0);
  for (size_t k = 0; k < animations.size(); ++k) {
    const Animation& a = animations[k];
    const std::string at = "animation of " + a.name;
    validateKeyframes(a.keys, where(at + ": keyframes"));
    if (size_t(a.firstVertex) + a.vertexCount > positions.size() || a.local.size() != a.vertexCount ||
        size_t(a.firstTriangle) + a.triangleCount > triangles.size())
      throw InputError(where(at + ": its vertex or triangle range is out of bounds"));
    for (uint32_t v = a.firstVertex; v < a.firstVertex + a.vertexCount; ++v) {
      if (owner[v] >= 0) throw InputError(where(at + ": its vertices overlap another animation's"));
      owner[v] = int32_t(k);
    }
    for (uint32_t t = a.firstTriangle; t < a.firstTriangle + a.triangleCount; ++t) {
      moving[t] = 1;
      for (uint32_t v : triangles[t].v)
        if (owner[v] != int32_t(k))
          throw InputError(where(at + ": triangle " + std::to_string(t) + " uses a vertex outside the mesh"));
    }
  }
  if (animated())
    for (size_t t = 0; t < triangles.size(); ++t)
      for (uint32_t v : triangles[t].v)
        if (!moving[t] && owner[v] >= 0)
          throw InputError(where("static triangle " + std::to_string(t) + " uses a vertex of the animated " +
                                 animations[size_t(owner[v])].name));
}

void Scene::append(const Scene& o) {
  uint32_t v0 = uint32_t(positions.size());
  uint32_t m0 = o.materials.empty() ? 0 : uint32_t(materials.size());
  int t0 = int(textures.size());
  if (uvs.empty() && !o.uvs.empty()) uvs.assign(positions.size(), Vec2{});
  positions.insert(positions.end(), o.positions.begin(), o.positions.end());
  if (!o.uvs.empty())
    uvs.insert(uvs.end(), o.uvs.begin(), o.uvs.end());
  else if (!uvs.empty())
    uvs.resize(positions.size(), Vec2{});
  const uint32_t tri0 = uint32_t(triangles.size());
  for (Animation a : o.animations) {
    a.firstVertex += v0, a.firstTriangle += tri0;
    animations.push_back(std::move(a));
  }
  for (Triangle t : o.triangles) {
    for (uint32_t& v : t.v) v += v0;
    t.material += m0;
    triangles.push_back(t);
  }
  for (Material m : o.materials) {
    if (m.albedoTexture >= 0) m.albedoTexture += t0;
    materials.push_back(m);
  }
  textures.insert(textures.end(), o.textures.begin(), o.textures.end());
}

size_t Scene::emissiveTriangleCount() const {
  size_t n = 0;
  for (const Triangle& t : triangles) n += materials[t.material].emissive() ? 1 : 0;
  return n;
}

Camera frameBounds(const Box& b) {
  Camera c;
  Vec3 center = b.empty() ? Vec3(0.0f) : b.center();
  float radius = b.empty() ? 1.0f : std::max(1e-3f, 0.5f * length(b.diagonal()));
  c.fovYDeg = 40.0f;
  float dist = radius / std::sin(0.5f * c.fovYDeg * kPi / 180.0f) * 1.1f;
  Vec3 dir = normalize(Vec3(0.0f, 0.3f, 1.0f));
  c.position = center + dir * dist;
  c.target = center;
  c.up = {0, 1, 0};
  c.width = 640;
  c.height = 360;
  return c;
}

Scene loadScene(const std::string& nameOrPath, Params& sceneParams) {
  Scene s;
  const size_t first = nameOrPath.find_first_not_of(" \t\r\n");
  if (first != std::string::npos && nameOrPath[first] == '{') {
    s = loadSceneJsonText(nameOrPath, sceneParams);
    s.source = "<scene text>";
  } else if (!makeBuiltinScene(nameOrPath, sceneParams, s)) {
    namespace fs = std::filesystem;
    std::string ext = fs::path(nameOrPath).extension().string();
    for (char& ch : ext) ch = char(std::tolower(ch));
    if (!fs::exists(nameOrPath)) {
      std::string names;
      for (const auto& n : builtinSceneNames()) names += (names.empty() ? "" : ", ") + n;
      throw InputError(nameOrPath + ": no such file, and not a built-in scene (" + names + ")");
    }
    if (ext == ".obj")
      s = loadObj(nameOrPath);
    else if (ext == ".gltf" || ext == ".glb")
      s = loadGltf(nameOrPath);
    else if (ext == ".json")
      s = loadSceneJson(nameOrPath, sceneParams);
    else
      throw InputError(nameOrPath + ": unknown scene format '" + ext + "' (expected .obj, .gltf, .glb or .json)");
    if (s.name.empty()) s.name = fs::path(nameOrPath).stem().string();
    if (s.source.empty()) s.source = nameOrPath;
  }
  if (!s.hasCamera) {
    s.camera = frameBounds(s.bounds());
    s.hasCamera = true;
  }
  s.validate();
  return s;
}

}  // namespace restir
