// Scene export: DIR/scene.obj + DIR/scene.mtl (+ DIR/texture_N.png), DIR/camera.json and
// DIR/scene.json (the format of load_json.cpp) that loads scene.obj with the same camera and
// camera path. Triangles keep their order (a `usemtl` line wherever the material changes);
// materials keep their order (names made unique and space-free); numbers are written with
// %.9g so that floats round-trip exactly. Every file is written to a temporary name and renamed.
#include <algorithm>
#include <atomic>
#include <cctype>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <set>
#include <sstream>

#include <stb_image_write.h>

#include "core/error.h"
#include "scene/scene.h"

namespace restir {

namespace fs = std::filesystem;

namespace {

std::string g(double v) {
  char buf[64];
  std::snprintf(buf, sizeof buf, "%.9g", v);
  return buf;
}

std::string vec(Vec3 v, const char* sep = " ") { return g(v.x) + sep + g(v.y) + sep + g(v.z); }

std::string jsonVec(Vec3 v) {
  std::string s(1, '[');
  s.append(vec(v, ", "));
  s.push_back(']');
  return s;
}

std::string jsonCamera(const Camera& c, const std::string& indent) {
  return "{\n" + indent + "  \"position\": " + jsonVec(c.position) + ",\n" + indent +
         "  \"target\": " + jsonVec(c.target) + ",\n" + indent + "  \"up\": " + jsonVec(c.up) + ",\n" + indent +
         "  \"fov_y_deg\": " + g(c.fovYDeg) + ",\n" + indent + "  \"width\": " + std::to_string(c.width) + ",\n" +
         indent + "  \"height\": " + std::to_string(c.height) + "\n" + indent + "}";
}

fs::path tempName(const fs::path& p) {
  static std::atomic<int> counter{0};
  std::string name(1, '.');
  name.append(p.filename().string()).append(".tmp").append(std::to_string(++counter));
  return p.parent_path() / name;
}

void commit(const fs::path& tmp, const fs::path& final) {
  std::error_code ec;
  fs::rename(tmp, final, ec);
  if (ec) {
    fs::remove(tmp, ec);
    throw InputError(final.string() + ": cannot write file: " + ec.message());
  }
}

void writeText(const fs::path& p, const std::string& text) {
  fs::path tmp = tempName(p);
  {
    std::ofstream out(tmp, std::ios::binary | std::ios::trunc);
    if (!out) throw InputError(p.string() + ": cannot create file");
    out << text;
    out.flush();
    if (!out) {
      out.close();
      std::error_code ec;
      fs::remove(tmp, ec);
      throw InputError(p.string() + ": write failed");
    }
  }
  commit(tmp, p);
}

unsigned char linearToSrgb8(float c) {
  if (!(c > 0)) return 0;
  if (c >= 1) return 255;
  float s = c <= 0.0031308f ? 12.92f * c : 1.055f * std::pow(c, 1.0f / 2.4f) - 0.055f;
  return (unsigned char)std::lround(std::clamp(s, 0.0f, 1.0f) * 255.0f);
}

void writePng(const fs::path& p, const Texture& t) {
  std::vector<unsigned char> px(size_t(t.width) * size_t(t.height) * 3);
  for (size_t i = 0; i < t.texels.size() && 3 * i + 2 < px.size(); ++i) {
    px[3 * i] = linearToSrgb8(t.texels[i].x);
    px[3 * i + 1] = linearToSrgb8(t.texels[i].y);
    px[3 * i + 2] = linearToSrgb8(t.texels[i].z);
  }
  fs::path tmp = tempName(p);
  if (!stbi_write_png(tmp.c_str(), t.width, t.height, 3, px.data(), t.width * 3)) {
    std::error_code ec;
    fs::remove(tmp, ec);
    throw InputError(p.string() + ": cannot write PNG");
  }
  commit(tmp, p);
}

std::string safeName(const std::string& name, size_t index, std::set<std::string>& used) {
  std::string s;
  for (unsigned char c : name) s += (std::isalnum(c) || c == '_' || c == '-' || c == '.') ? char(c) : '_';
  if (s.empty()) s = "material" + std::to_string(index);
  std::string base = s;
  for (int k = 2; used.count(s); ++k) s = base + "_" + std::to_string(k);
  used.insert(s);
  return s;
}

}  // namespace

void exportScene(const Scene& scene, const std::string& dirName) {
  fs::path dir(dirName);
  std::error_code ec;
  fs::create_directories(dir, ec);
  if (ec || !fs::is_directory(dir))
    throw InputError(dirName + ": cannot create directory" + (ec ? ": " + ec.message() : ""));

  // Textures.
  std::vector<std::string> texFile(scene.textures.size());
  for (size_t i = 0; i < scene.textures.size(); ++i) {
    const Texture& t = scene.textures[i];
    if (t.width <= 0 || t.height <= 0 || t.texels.size() != size_t(t.width) * size_t(t.height))
      throw InputError(scene.source + ": texture " + std::to_string(i) + " (" + t.source + ") is empty or malformed");
    texFile[i] = "texture_" + std::to_string(i) + ".png";
    writePng(dir / texFile[i], t);
  }

  // Materials.
  std::set<std::string> used;
  std::vector<std::string> matName(scene.materials.size());
  std::ostringstream mtl;
  mtl << "# exported by restir (" << scene.source << ")\n";
  for (size_t i = 0; i < scene.materials.size(); ++i) {
    const Material& m = scene.materials[i];
    matName[i] = safeName(m.name, i, used);
    mtl << "\nnewmtl " << matName[i] << "\n";
    mtl << "Kd " << vec(m.albedo) << "\n";
    if (m.emissive()) mtl << "Ke " << vec(m.emission) << "\n";
    if (m.albedoTexture >= 0 && size_t(m.albedoTexture) < texFile.size())
      mtl << "map_Kd " << texFile[size_t(m.albedoTexture)] << "\n";
    if (m.twoSided) mtl << "two_sided 1\n";
  }

  // Geometry.
  std::ostringstream obj;
  obj << "# exported by restir (" << scene.source << ")\n";
  obj << "mtllib scene.mtl\n";
  for (const Vec3& p : scene.positions) obj << "v " << vec(p) << "\n";
  bool uv = !scene.uvs.empty() && scene.uvs.size() == scene.positions.size();
  if (uv) {
    // Texture transforms (glTF KHR_texture_transform) go into the coordinates: each vertex takes
    // its material's, which must be the only one it is used with.
    std::vector<int64_t> materialOf(scene.positions.size(), -1);
    for (const Triangle& t : scene.triangles)
      for (uint32_t v : t.v) {
        const int64_t m = int64_t(t.material);
        if (materialOf[v] >= 0 && materialOf[v] != m &&
            (scene.materials[size_t(materialOf[v])].hasUvTransform || scene.materials[size_t(m)].hasUvTransform))
          throw InputError(scene.source + ": vertex " + std::to_string(v) +
                           " is shared by materials with different texture transforms; OBJ cannot hold that");
        materialOf[v] = m;
      }
    for (size_t v = 0; v < scene.uvs.size(); ++v) {
      const Vec2 t = materialOf[v] >= 0 ? scene.materials[size_t(materialOf[v])].textureUv(scene.uvs[v]) : scene.uvs[v];
      obj << "vt " << g(t.x) << " " << g(t.y) << "\n";
    }
  }
  int64_t current = -1;
  for (const Triangle& t : scene.triangles) {
    if (int64_t(t.material) != current) {
      if (t.material >= scene.materials.size())
        throw InputError(scene.source + ": triangle refers to material " + std::to_string(t.material) + " of " +
                         std::to_string(scene.materials.size()));
      current = t.material;
      obj << "usemtl " << matName[t.material] << "\n";
    }
    obj << "f";
    for (uint32_t v : t.v) {
      obj << " " << (v + 1);
      if (uv) obj << "/" << (v + 1);
    }
    obj << "\n";
  }

  std::string json = "{\n  \"meshes\": [ {\"file\": \"scene.obj\"} ],\n  \"camera\": " + jsonCamera(scene.camera, "  ");
  if (!scene.cameraPath.empty()) {
    json += ",\n  \"camera_path\": [\n";
    for (size_t i = 0; i < scene.cameraPath.size(); ++i)
      json += "    " + jsonCamera(scene.cameraPath[i], "    ") + (i + 1 < scene.cameraPath.size() ? ",\n" : "\n");
    json += "  ]";
  }
  json += "\n}\n";

  writeText(dir / "scene.mtl", mtl.str());
  writeText(dir / "scene.obj", obj.str());
  writeText(dir / "camera.json", jsonCamera(scene.camera, "") + "\n");
  writeText(dir / "scene.json", json);
}

}  // namespace restir
