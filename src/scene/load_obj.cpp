// Wavefront OBJ/MTL loader (tinyobjloader, triangulated).
//
// Before tinyobjloader parses the file, the loader scans the OBJ and every MTL it uses line by
// line, so that every problem tinyobjloader would skip silently or report without a line
// (non-finite or garbled numbers, out-of-range or zero face indices, faces with fewer than three
// corners, missing MTL or texture files, unknown material names, negative colours) becomes an
// InputError "FILE:LINE: what".
//
// Materials: Kd -> albedo (default 1 when map_Kd is present and Kd is absent, else 0.8),
// map_Kd -> albedo texture (8-bit sRGB converted to linear; .hdr images are taken as linear),
// Ke -> emission, and the extension `two_sided 1` -> two-sided emitter. Faces without a
// material get a default grey 0.8 material. Corners are deduplicated by (v, vt) pairs.
#include <cctype>
#include <cmath>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <map>
#include <sstream>
#include <unordered_map>

#include <stb_image.h>
#include <tiny_obj_loader.h>

#include "core/error.h"
#include "scene/scene.h"

namespace restir {

namespace fs = std::filesystem;

namespace {

std::vector<std::string> splitWs(const std::string& s) {
  std::vector<std::string> out;
  std::istringstream is(s);
  std::string t;
  while (is >> t) out.push_back(t);
  return out;
}

std::string trim(const std::string& s) {
  size_t a = s.find_first_not_of(" \t\r\n");
  if (a == std::string::npos) return "";
  size_t b = s.find_last_not_of(" \t\r\n");
  return s.substr(a, b - a + 1);
}

// Parses a whole token as a number; false when it is not one.
bool parseNumber(const std::string& tok, double& out) {
  if (tok.empty()) return false;
  char* end = nullptr;
  out = std::strtod(tok.c_str(), &end);
  return end && *end == '\0';
}

bool hasControlBytes(const std::string& line) {
  for (unsigned char c : line)
    if ((c < 0x20 && c != '\t' && c != '\r' && c != '\n') || c == 0x7f) return true;
  return false;
}

// Resolves `name` relative to `dir`, also trying '/' for '\' (files exported on Windows).
// Non-throwing exists(): a name the OS rejects (e.g. longer than NAME_MAX) is just not found.
std::string resolve(const fs::path& dir, const std::string& name) {
  std::error_code ec;
  fs::path p = fs::path(name).is_absolute() ? fs::path(name) : dir / name;
  if (fs::exists(p, ec)) return p.string();
  std::string alt = name;
  for (char& c : alt)
    if (c == '\\') c = '/';
  fs::path q = fs::path(alt).is_absolute() ? fs::path(alt) : dir / alt;
  if (fs::exists(q, ec)) return q.string();
  return "";
}

struct MtlInfo {
  std::string file;
  int line = 0;  // newmtl line
  bool hasKd = false;
  Vec3 kd{0.8f, 0.8f, 0.8f};
  Vec3 ke{0, 0, 0};
  bool twoSided = false;
  int mapKdLine = 0;
};

// Scans one MTL file, checking what tinyobjloader does not; records the values the loader uses.
void scanMtl(const std::string& file, std::map<std::string, MtlInfo>& infos) {
  std::ifstream in(file, std::ios::binary);
  if (!in) throw InputError(file + ": cannot open material library");
  std::string line;
  int lineNo = 0;
  MtlInfo* cur = nullptr;
  auto fail = [&](const std::string& what) { throw InputError(file + ":" + std::to_string(lineNo) + ": " + what); };
  while (std::getline(in, line)) {
    ++lineNo;
    if (hasControlBytes(line)) fail("garbled line (binary or control characters)");
    std::string t = trim(line);
    if (t.empty() || t[0] == '#') continue;
    std::vector<std::string> tok = splitWs(t);
    const std::string& key = tok[0];
    if (key == "newmtl") {
      if (tok.size() < 2) fail("newmtl without a material name");
      std::string name = trim(t.substr(6));
      MtlInfo info;
      info.file = file;
      info.line = lineNo;
      infos[name] = info;
      cur = &infos[name];
      continue;
    }
    if (!cur) fail("'" + key + "' before any newmtl");
    auto numbers = [&](size_t minCount, size_t maxCount) {
      std::vector<double> v;
      if (tok.size() - 1 < minCount || tok.size() - 1 > maxCount)
        fail("'" + key + "' expects " + std::to_string(minCount) +
             (maxCount != minCount ? " to " + std::to_string(maxCount) : "") + " numbers");
      for (size_t i = 1; i < tok.size(); ++i) {
        double d;
        if (!parseNumber(tok[i], d)) fail("'" + key + "': '" + tok[i] + "' is not a number");
        if (!std::isfinite(d) || !std::isfinite(float(d))) fail("'" + key + "' value is not finite (NaN or Inf)");
        v.push_back(d);
      }
      return v;
    };
    auto colour = [&]() {
      if (tok.size() >= 2 && (tok[1] == "spectral" || tok[1] == "xyz"))
        fail("'" + key + " " + tok[1] + "' colours are not supported");
      std::vector<double> v = numbers(1, 3);
      // Parsed with strtof semantics so a value written with 9 digits round-trips exactly.
      Vec3 c;
      for (int i = 0; i < 3; ++i) c[i] = std::strtof(tok[1 + std::min<size_t>(i, v.size() - 1)].c_str(), nullptr);
      return c;
    };
    if (key == "Kd") {
      cur->kd = colour();
      cur->hasKd = true;
      if (cur->kd.x < 0 || cur->kd.y < 0 || cur->kd.z < 0) fail("negative diffuse colour Kd");
    } else if (key == "Ke") {
      cur->ke = colour();
      if (cur->ke.x < 0 || cur->ke.y < 0 || cur->ke.z < 0) fail("negative emission Ke (radiance must be >= 0)");
    } else if (key == "Ka" || key == "Ks" || key == "Tf") {
      colour();
    } else if (key == "Ns" || key == "Ni" || key == "d" || key == "Tr" || key == "illum") {
      numbers(1, 1);
    } else if (key == "map_Kd") {
      if (tok.size() < 2) fail("map_Kd without a file name");
      cur->mapKdLine = lineNo;
    } else if (key == "two_sided") {
      if (tok.size() != 2 || (tok[1] != "0" && tok[1] != "1" && tok[1] != "true" && tok[1] != "false"))
        fail("two_sided expects 0 or 1");
      cur->twoSided = tok[1] == "1" || tok[1] == "true";
    }
    // Other statements (map_Ks, bump, PBR extensions, ...) are accepted and ignored.
  }
}

struct ObjScan {
  std::map<std::string, int> usemtlLine;  // first line using each material name
  std::map<std::string, MtlInfo> mtl;
  size_t faces = 0;
};

// Scans the OBJ file: numbers, indices, mtllib and usemtl statements.
ObjScan scanObj(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw InputError(path + ": cannot open file");
  ObjScan scan;
  fs::path dir = fs::path(path).parent_path();
  std::string line;
  int lineNo = 0;
  long nv = 0, nvt = 0, nvn = 0;
  auto fail = [&](const std::string& what) { throw InputError(path + ":" + std::to_string(lineNo) + ": " + what); };
  auto numbers = [&](const std::vector<std::string>& tok, size_t minCount, const char* what) {
    if (tok.size() - 1 < minCount)
      fail(std::string(what) + " has " + std::to_string(tok.size() - 1) + " values, expected at least " +
           std::to_string(minCount) + " (truncated line?)");
    for (size_t i = 1; i < tok.size(); ++i) {
      double d;
      if (!parseNumber(tok[i], d)) fail(std::string(what) + ": '" + tok[i] + "' is not a number");
      if (!std::isfinite(d) || !std::isfinite(float(d))) fail(std::string(what) + " is not finite (NaN or Inf)");
    }
  };
  while (std::getline(in, line)) {
    ++lineNo;
    if (hasControlBytes(line)) fail("garbled line (binary or control characters)");
    std::string t = trim(line);
    if (t.empty() || t[0] == '#') continue;
    std::vector<std::string> tok = splitWs(t);
    const std::string& key = tok[0];
    if (key == "v") {
      numbers(tok, 3, "vertex");
      ++nv;
    } else if (key == "vt") {
      numbers(tok, 1, "texture coordinate");
      ++nvt;
    } else if (key == "vn") {
      numbers(tok, 3, "normal");
      ++nvn;
    } else if (key == "f") {
      if (tok.size() < 4) fail("face has " + std::to_string(tok.size() - 1) + " corners, expected at least 3");
      for (size_t i = 1; i < tok.size(); ++i) {
        const std::string& c = tok[i];
        std::string part[3];
        int np = 0;
        for (char ch : c) {
          if (ch == '/') {
            if (++np > 2) fail("malformed face corner '" + c + "'");
          } else {
            part[np] += ch;
          }
        }
        const long counts[3] = {nv, nvt, nvn};
        const char* names[3] = {"vertex", "texture coordinate", "normal"};
        for (int k = 0; k <= np; ++k) {
          if (part[k].empty()) {
            if (k == 0 || (k == 1 && np == 1)) fail("malformed face corner '" + c + "'");
            continue;
          }
          char* end = nullptr;
          long idx = std::strtol(part[k].c_str(), &end, 10);
          if (*end != '\0') fail("malformed face corner '" + c + "'");
          if (idx == 0) fail("face index 0 in '" + c + "' (OBJ indices start at 1)");
          long abs = idx > 0 ? idx - 1 : counts[k] + idx;
          if (abs < 0 || abs >= counts[k])
            fail("face refers to " + std::string(names[k]) + " " + std::to_string(idx) + " but only " +
                 std::to_string(counts[k]) + (counts[k] == 1 ? " is" : " are") + " defined before this line");
        }
      }
      ++scan.faces;
    } else if (key == "mtllib") {
      if (tok.size() < 2) fail("mtllib without a file name");
      std::string found;
      for (size_t i = 1; i < tok.size() && found.empty(); ++i) found = resolve(dir, tok[i]);
      if (found.empty()) fail("material library '" + trim(t.substr(6)) + "' not found");
      try {
        scanMtl(found, scan.mtl);
      } catch (const InputError& e) {
        throw InputError(std::string(e.what()) + "\n  (material library of " + path + ":" + std::to_string(lineNo) +
                         ")");
      }
    } else if (key == "usemtl") {
      std::string name = tok.size() >= 2 ? trim(t.substr(6)) : "";
      scan.usemtlLine.emplace(name, lineNo);
    }
  }
  if (in.bad()) throw InputError(path + ": read error");
  return scan;
}

// sRGB 8-bit (or linear HDR) image file -> linear texture.
Texture loadTextureFile(const std::string& file, const std::string& where) {
  Texture tex;
  tex.source = file;
  int w = 0, h = 0, n = 0;
  if (stbi_is_hdr(file.c_str())) {
    float* data = stbi_loadf(file.c_str(), &w, &h, &n, 3);
    if (!data) throw InputError(where + ": cannot load texture '" + file + "': " + stbi_failure_reason());
    tex.texels.resize(size_t(w) * size_t(h));
    for (size_t i = 0; i < tex.texels.size(); ++i) tex.texels[i] = {data[3 * i], data[3 * i + 1], data[3 * i + 2]};
    stbi_image_free(data);
  } else {
    unsigned char* data = stbi_load(file.c_str(), &w, &h, &n, 3);
    if (!data) throw InputError(where + ": cannot load texture '" + file + "': " + stbi_failure_reason());
    float lut[256];
    for (int i = 0; i < 256; ++i) lut[i] = srgbToLinear(float(i) / 255.0f);
    tex.texels.resize(size_t(w) * size_t(h));
    for (size_t i = 0; i < tex.texels.size(); ++i)
      tex.texels[i] = {lut[data[3 * i]], lut[data[3 * i + 1]], lut[data[3 * i + 2]]};
    stbi_image_free(data);
  }
  tex.width = w;
  tex.height = h;
  return tex;
}

}  // namespace

Scene loadObj(const std::string& path) {
  if (!fs::exists(path)) throw InputError(path + ": no such file");
  if (fs::is_directory(path)) throw InputError(path + ": is a directory, not an OBJ file");
  ObjScan scan = scanObj(path);

  fs::path dir = fs::path(path).parent_path();
  std::string baseDir = dir.empty() ? std::string("./") : dir.string() + "/";
  tinyobj::attrib_t attrib;
  std::vector<tinyobj::shape_t> shapes;
  std::vector<tinyobj::material_t> mats;
  std::string warnText, errText;
  bool ok = tinyobj::LoadObj(&attrib, &shapes, &mats, &warnText, &errText, path.c_str(), baseDir.c_str(), true);
  if (!ok || !errText.empty())
    throw InputError(path + ": " + trim(errText.empty() ? std::string("tinyobjloader failed") : errText));
  if (!warnText.empty()) {
    std::istringstream ws(warnText);
    std::string w;
    while (std::getline(ws, w)) {
      w = trim(w);
      if (w.empty() || w == ".") continue;
      if (w.find("not found") != std::string::npos) {
        // "material [ 'NAME' ] not found in .mtl": point at the usemtl line.
        for (const auto& [name, ln] : scan.usemtlLine)
          if (w.find("'" + name + "'") != std::string::npos || w.find("[ " + name + " ]") != std::string::npos)
            throw InputError(path + ":" + std::to_string(ln) + ": material '" + name +
                             "' is not defined in any mtllib");
        throw InputError(path + ": " + w);
      }
      if (w.find("out of bounds") != std::string::npos || w.find("invalid vertex index") != std::string::npos)
        throw InputError(path + ": " + w);
      warn(path + ": " + w);
    }
  }

  Scene s;
  s.source = path;
  s.name = fs::path(path).stem().string();

  // Materials (same indices as tinyobjloader's).
  std::map<std::string, int> textureByFile;
  const std::string usedBy = "\n  (material library of " + path + ")";
  for (const tinyobj::material_t& m : mats) {
    Material mat;
    mat.name = m.name;
    auto it = scan.mtl.find(m.name);
    MtlInfo info;
    if (it != scan.mtl.end()) info = it->second;
    std::string where = info.file.empty() ? path : info.file + ":" + std::to_string(info.mapKdLine);
    if (!m.diffuse_texname.empty()) {
      std::string texPath = resolve(dir, m.diffuse_texname);
      if (texPath.empty()) {
        fs::path mtlDir = info.file.empty() ? dir : fs::path(info.file).parent_path();
        texPath = resolve(mtlDir, m.diffuse_texname);
      }
      if (texPath.empty()) throw InputError(where + ": texture '" + m.diffuse_texname + "' not found" + usedBy);
      auto [ti, inserted] = textureByFile.emplace(texPath, int(s.textures.size()));
      if (inserted) {
        try {
          s.textures.push_back(loadTextureFile(texPath, where));
        } catch (const InputError& e) {
          throw InputError(e.what() + usedBy);
        }
      }
      mat.albedoTexture = ti->second;
      mat.albedo = info.hasKd ? info.kd : Vec3(1.0f);
    } else {
      mat.albedo = info.hasKd ? info.kd : Vec3(0.8f);
    }
    mat.emission = info.ke;
    mat.twoSided = info.twoSided;
    s.materials.push_back(mat);
  }

  // Geometry: corners deduplicated by (v, vt).
  bool anyUv = false;
  for (const auto& sh : shapes)
    for (const auto& ix : sh.mesh.indices) anyUv |= ix.texcoord_index >= 0;
  std::unordered_map<uint64_t, uint32_t> corner;
  const size_t nv = attrib.vertices.size() / 3, nvt = attrib.texcoords.size() / 2;
  int defaultMat = -1;
  for (const auto& sh : shapes) {
    size_t off = 0;
    for (size_t f = 0; f < sh.mesh.num_face_vertices.size(); ++f) {
      size_t n = sh.mesh.num_face_vertices[f];
      if (n != 3)
        throw InputError(path + ": shape '" + sh.name + "': face " + std::to_string(f) + " was not triangulated");
      Triangle tri;
      for (int k = 0; k < 3; ++k) {
        const tinyobj::index_t& ix = sh.mesh.indices[off + size_t(k)];
        if (ix.vertex_index < 0 || size_t(ix.vertex_index) >= nv ||
            (ix.texcoord_index >= 0 && size_t(ix.texcoord_index) >= nvt))
          throw InputError(path + ": shape '" + sh.name + "': face index out of range");
        uint64_t key = (uint64_t(uint32_t(ix.vertex_index)) << 32) | uint32_t(ix.texcoord_index + 1);
        auto [it, inserted] = corner.emplace(key, uint32_t(s.positions.size()));
        if (inserted) {
          size_t v = size_t(ix.vertex_index);
          s.positions.push_back({attrib.vertices[3 * v], attrib.vertices[3 * v + 1], attrib.vertices[3 * v + 2]});
          if (anyUv) {
            Vec2 uv{};
            if (ix.texcoord_index >= 0) {
              size_t t = size_t(ix.texcoord_index);
              uv = {attrib.texcoords[2 * t], attrib.texcoords[2 * t + 1]};
            }
            s.uvs.push_back(uv);
          }
        }
        tri.v[k] = it->second;
      }
      off += n;
      int mid = f < sh.mesh.material_ids.size() ? sh.mesh.material_ids[f] : -1;
      if (mid < 0 || size_t(mid) >= mats.size()) {
        if (defaultMat < 0) {
          Material d;
          d.name = "default";
          d.albedo = Vec3(0.8f);
          defaultMat = int(s.materials.size());
          s.materials.push_back(d);
        }
        mid = defaultMat;
      }
      tri.material = uint32_t(mid);
      s.triangles.push_back(tri);
    }
  }
  for (size_t i = 0; i < s.positions.size(); ++i)
    if (!isFinite(s.positions[i])) throw InputError(path + ": vertex " + std::to_string(i) + " is not finite");
  if (s.triangles.empty()) throw InputError(path + ": no faces (an OBJ scene needs at least one triangle)");
  return s;
}

}  // namespace restir
