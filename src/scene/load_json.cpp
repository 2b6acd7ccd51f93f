// The project's own scene format (.json): a list of meshes (files or built-in scenes) with
// transforms and material overrides, plus an optional camera and per-frame camera path.
//
// {
//   "meshes": [                                   required, at least one entry
//     { "file": "room.obj",                       .obj, .gltf, .glb or .json (nested scene),
//                                                 relative to this file's directory, or absolute
//       -- or --
//       "builtin": "cornell",                     a built-in scene (default parameters)
//       "transform": {                            optional; applied as scale, then rotate, then translate
//         "scale": 2.0 | [sx, sy, sz],
//         "rotate": {"axis": [x, y, z], "deg": d} | [ {"axis": .., "deg": ..}, ... ]  (first applied first),
//         "translate": [x, y, z] },
//       "material": {                             optional; overrides these fields of every material of the mesh
//         "albedo": [r, g, b],                    (also drops the albedo texture)
//         "emission": [r, g, b],                  radiance, >= 0
//         "two_sided": true | false },
//       "emission_scale": s,                      optional, >= 0, multiplies this mesh's emission
//       "animation": {                            optional; the mesh moves (after its transform)
//         "interpolation": "linear" | "step",     optional, default linear (rotations by slerp)
//         "loop": true | false,                   optional, default false (hold the last pose)
//         "keyframes": [ {"time": t,              seconds, increasing
//                         "scale": s | [sx, sy, sz], "rotate": {..} | [..], "translate": [x, y, z]},
//                        ... ] }                  each optional (identity), scale > 0
//     }, ... ],
//   "emission_scale": s,                          optional, >= 0, multiplies all emission
//   "camera": { "position": [x, y, z], "target": [x, y, z],   required in a camera
//               "up": [0, 1, 0], "fov_y_deg": 40, "width": 640, "height": 360 },   optional, defaults shown
//   "camera_path": [ {camera}, ... ]              optional per-frame cameras (frame i uses entry min(i, n-1))
// }
//
// Without "camera" the scene uses "camera_path"[0], else the camera (and camera path) of the first
// mesh entry that has one (a glTF camera, a built-in scene, a nested .json), moved by that
// entry's transform; else loadScene frames the bounds. Unknown keys, wrong types, non-finite
// numbers, missing files and cyclic includes are InputErrors "FILE: PLACE: what", e.g.
// "scene.json: unknown key 'colour' in meshes[2].material"; syntax errors give FILE:LINE:COLUMN.
#include <cmath>
#include <filesystem>
#include <fstream>
#include <set>
#include <sstream>

#include <nlohmann/json.hpp>

#include "core/error.h"
#include "scene/mesh_builder.h"
#include "scene/scene.h"

namespace restir {

namespace fs = std::filesystem;
using nlohmann::json;

namespace {

const char* typeName(const json& j) { return j.type_name(); }

class JsonSceneReader {
 public:
  /// Reads the file `path`, or with `text` that text (`path` then names it in messages; its
  /// folder, empty for the working directory, resolves relative mesh paths).
  JsonSceneReader(const std::string& path, std::vector<std::string>& stack, const std::string* text = nullptr)
      : path_(path), stack_(stack), text_(text) {}

  Scene read() {
    json doc = parse();
    if (!doc.is_object()) fail("", std::string("the top level must be an object, got ") + typeName(doc));
    checkKeys(doc, {"meshes", "emission_scale", "camera", "camera_path"}, "");
    if (!doc.contains("meshes")) fail("", "missing required key 'meshes'");
    const json& meshes = doc["meshes"];
    if (!meshes.is_array()) fail("meshes", std::string("expected an array, got ") + typeName(meshes));
    if (meshes.empty()) fail("meshes", "needs at least one mesh");

    Scene s;
    s.source = path_;
    s.name = fs::path(path_).stem().string();
    bool haveCamera = false;
    Camera inheritedCamera;
    std::vector<Camera> inheritedPath;
    for (size_t i = 0; i < meshes.size(); ++i) {
      std::string place = "meshes[" + std::to_string(i) + "]";
      Scene part;
      Affine xf;
      readMesh(meshes[i], place, part, xf);
      const uint32_t firstVertex = uint32_t(s.positions.size()), firstTriangle = uint32_t(s.triangles.size());
      if (part.hasCamera && !haveCamera) {
        haveCamera = true;
        inheritedCamera = moveCamera(part.camera, xf);
        for (const Camera& c : part.cameraPath) inheritedPath.push_back(moveCamera(c, xf));
      }
      part.camera = Camera();
      part.cameraPath.clear();
      appendTransformed(s, part, xf);
      if (meshes[i].contains("animation")) {
        if (!part.animations.empty())
          fail(place + ".animation", "the mesh has animations of its own (nesting is not supported)");
        Animation a = animation(meshes[i]["animation"], place + ".animation");
        a.name = place;
        a.firstVertex = firstVertex, a.vertexCount = uint32_t(part.positions.size());
        a.firstTriangle = firstTriangle, a.triangleCount = uint32_t(part.triangles.size());
        a.local.assign(s.positions.begin() + firstVertex, s.positions.end());
        s.animations.push_back(std::move(a));
      }
    }
    poseScene(s, 0.0f);
    if (doc.contains("emission_scale")) {
      float k = number(doc["emission_scale"], "emission_scale", 0.0, 1e30);
      for (Material& m : s.materials) m.emission *= k;
    }
    if (doc.contains("camera_path")) {
      const json& cp = doc["camera_path"];
      if (!cp.is_array()) fail("camera_path", std::string("expected an array of cameras, got ") + typeName(cp));
      for (size_t i = 0; i < cp.size(); ++i)
        s.cameraPath.push_back(camera(cp[i], "camera_path[" + std::to_string(i) + "]"));
    }
    if (doc.contains("camera")) {
      s.camera = camera(doc["camera"], "camera");
      s.hasCamera = true;
    } else if (!s.cameraPath.empty()) {
      s.camera = s.cameraPath.front();
      s.hasCamera = true;
    } else if (haveCamera) {
      s.camera = inheritedCamera;
      s.cameraPath = inheritedPath;
      s.hasCamera = true;
    }
    return s;
  }

 private:
  [[noreturn]] void fail(const std::string& place, const std::string& what) const {
    throw InputError(path_ + ": " + (place.empty() ? "" : place + ": ") + what);
  }

  json parse() {
    std::string text;
    if (text_) {
      text = *text_;
    } else {
      std::ifstream in(path_, std::ios::binary);
      if (!in) throw InputError(path_ + ": cannot open file");
      std::stringstream ss;
      ss << in.rdbuf();
      text = ss.str();
    }
    try {
      return json::parse(text);
    } catch (const json::parse_error& e) {
      size_t byte = std::min<size_t>(e.byte == 0 ? 0 : e.byte - 1, text.size());
      size_t line = 1, col = 1;
      for (size_t i = 0; i < byte; ++i) {
        if (text[i] == '\n') {
          ++line;
          col = 1;
        } else {
          ++col;
        }
      }
      std::string msg = e.what();
      size_t p = msg.find("column");
      if (p != std::string::npos && (p = msg.find(": ", p)) != std::string::npos) msg = msg.substr(p + 2);
      throw InputError(path_ + ":" + std::to_string(line) + ":" + std::to_string(col) + ": JSON syntax error: " + msg);
    } catch (const json::exception& e) {  // e.g. out_of_range.406: a number literal overflows a double
      std::string msg = e.what();
      size_t p = msg.find("] ");
      throw InputError(path_ + ": JSON error: " + (p == std::string::npos ? msg : msg.substr(p + 2)));
    }
  }

  void checkKeys(const json& obj, std::initializer_list<const char*> allowed, const std::string& place) const {
    for (auto it = obj.begin(); it != obj.end(); ++it) {
      bool ok = false;
      for (const char* a : allowed) ok |= it.key() == a;
      if (!ok) {
        std::string list;
        for (const char* a : allowed) list += std::string(list.empty() ? "" : ", ") + a;
        throw InputError(path_ + ": unknown key '" + it.key() + "'" +
                         (place.empty() ? " at the top level" : " in " + place) + " (expected " + list + ")");
      }
    }
  }

  float number(const json& j, const std::string& place, double lo = -1e30, double hi = 1e30) const {
    if (!j.is_number()) fail(place, std::string("expected a number, got ") + typeName(j));
    double d = j.get<double>();
    if (!std::isfinite(d) || !std::isfinite(float(d))) fail(place, "number is not finite");
    if (d < lo || d > hi) {
      std::ostringstream os;
      os << "value " << d << " is out of range [" << lo << ", " << hi << "]";
      fail(place, os.str());
    }
    return float(d);
  }

  Vec3 vec3(const json& j, const std::string& place, double lo = -1e30) const {
    if (!j.is_array() || j.size() != 3)
      fail(place, std::string("expected an array of 3 numbers, got ") +
                      (j.is_array() ? "an array of " + std::to_string(j.size()) : typeName(j)));
    Vec3 v;
    for (int i = 0; i < 3; ++i) v[i] = number(j[size_t(i)], place + "[" + std::to_string(i) + "]", lo);
    return v;
  }

  int integer(const json& j, const std::string& place, int lo, int hi) const {
    if (!j.is_number_integer()) fail(place, std::string("expected an integer, got ") + typeName(j));
    long long v = j.get<long long>();
    if (v < lo || v > hi)
      fail(place,
           "value " + std::to_string(v) + " is out of range [" + std::to_string(lo) + ", " + std::to_string(hi) + "]");
    return int(v);
  }

  Camera camera(const json& j, const std::string& place) const {
    if (!j.is_object()) fail(place, std::string("expected a camera object, got ") + typeName(j));
    checkKeys(j, {"position", "target", "up", "fov_y_deg", "width", "height"}, place);
    Camera c;
    if (!j.contains("position")) fail(place, "missing required key 'position'");
    if (!j.contains("target")) fail(place, "missing required key 'target'");
    c.position = vec3(j["position"], place + ".position");
    c.target = vec3(j["target"], place + ".target");
    if (j.contains("up")) c.up = vec3(j["up"], place + ".up");
    if (j.contains("fov_y_deg")) {
      c.fovYDeg = number(j["fov_y_deg"], place + ".fov_y_deg");
      if (!(c.fovYDeg > 0 && c.fovYDeg < 180)) fail(place + ".fov_y_deg", "must be in (0, 180)");
    }
    if (j.contains("width")) c.width = integer(j["width"], place + ".width", 1, 16384);
    if (j.contains("height")) c.height = integer(j["height"], place + ".height", 1, 16384);
    Vec3 d = c.target - c.position;
    if (!(length(d) > 0)) fail(place, "target equals position");
    if (!(length(cross(d, c.up)) > 1e-12f * length(d) * length(c.up)))
      fail(place, "up is zero or parallel to the view direction");
    return c;
  }

  static Camera moveCamera(Camera c, const Affine& xf) {
    c.position = xf.point(c.position);
    c.target = xf.point(c.target);
    Vec3 up = xf.vector(c.up);
    if (length(up) > 0) c.up = normalize(up);
    return c;
  }

  /// Calls f(axis, deg) for {"axis": [x, y, z], "deg": d}, or for each of a list of them in order.
  template <class F>
  void forEachRotation(const json& r, const std::string& place, F&& f) const {
    auto one = [&](const json& o, const std::string& p) {
      if (!o.is_object()) fail(p, std::string("expected {\"axis\": [x, y, z], \"deg\": d}, got ") + typeName(o));
      checkKeys(o, {"axis", "deg"}, p);
      if (!o.contains("axis")) fail(p, "missing required key 'axis'");
      if (!o.contains("deg")) fail(p, "missing required key 'deg'");
      Vec3 axis = vec3(o["axis"], p + ".axis");
      if (!(length(axis) > 0)) fail(p + ".axis", "axis must not be zero");
      f(axis, number(o["deg"], p + ".deg"));
    };
    if (r.is_array()) {
      for (size_t i = 0; i < r.size(); ++i) one(r[i], place + "[" + std::to_string(i) + "]");
    } else {
      one(r, place);
    }
  }

  Vec3 scaleOf(const json& s, const std::string& place) const {
    Vec3 k;
    if (s.is_number())
      k = Vec3(number(s, place));
    else if (s.is_array())
      k = vec3(s, place);
    else
      fail(place, std::string("expected a number or an array of 3 numbers, got ") + typeName(s));
    return k;
  }

  Animation animation(const json& j, const std::string& place) const {
    if (!j.is_object()) fail(place, std::string("expected an object, got ") + typeName(j));
    checkKeys(j, {"interpolation", "loop", "keyframes"}, place);
    Animation a;
    if (j.contains("loop")) {
      if (!j["loop"].is_boolean())
        fail(place + ".loop", std::string("expected true or false, got ") + typeName(j["loop"]));
      a.loop = j["loop"].get<bool>();
    }
    if (j.contains("interpolation")) {
      const json& i = j["interpolation"];
      if (!i.is_string() || (i != "linear" && i != "step"))
        fail(place + ".interpolation", "expected \"linear\" or \"step\", got " + i.dump());
      a.interpolation = i == "step" ? Interpolation::Step : Interpolation::Linear;
    }
    if (!j.contains("keyframes")) fail(place, "missing required key 'keyframes'");
    const json& ks = j["keyframes"];
    if (!ks.is_array() || ks.empty()) fail(place + ".keyframes", "expected a non-empty array of keyframes");
    for (size_t i = 0; i < ks.size(); ++i) {
      const std::string kp = place + ".keyframes[" + std::to_string(i) + "]";
      const json& k = ks[i];
      if (!k.is_object()) fail(kp, std::string("expected an object, got ") + typeName(k));
      checkKeys(k, {"time", "scale", "rotate", "translate"}, kp);
      if (!k.contains("time")) fail(kp, "missing required key 'time'");
      Keyframe key;
      key.time = number(k["time"], kp + ".time");
      if (k.contains("scale")) key.scale = scaleOf(k["scale"], kp + ".scale");
      if (k.contains("rotate"))
        forEachRotation(k["rotate"], kp + ".rotate",
                        [&](Vec3 axis, float deg) { key.rotation = Quat::axisAngle(axis, deg) * key.rotation; });
      if (k.contains("translate")) key.translation = vec3(k["translate"], kp + ".translate");
      a.keys.push_back(key);
    }
    validateKeyframes(a.keys, path_ + ": " + place + ".keyframes");
    return a;
  }

  Affine transform(const json& j, const std::string& place) const {
    if (!j.is_object()) fail(place, std::string("expected an object, got ") + typeName(j));
    checkKeys(j, {"translate", "rotate", "scale"}, place);
    Affine xf;
    if (j.contains("scale")) {
      const Vec3 k = scaleOf(j["scale"], place + ".scale");
      if (k.x == 0 || k.y == 0 || k.z == 0) fail(place + ".scale", "scale must not be zero");
      xf = Affine::scale(k);
    }
    if (j.contains("rotate"))
      forEachRotation(j["rotate"], place + ".rotate",
                      [&](Vec3 axis, float deg) { xf = Affine::rotate(axis, deg) * xf; });
    if (j.contains("translate")) xf = Affine::translate(vec3(j["translate"], place + ".translate")) * xf;
    return xf;
  }

  void readMesh(const json& m, const std::string& place, Scene& part, Affine& xf) {
    if (!m.is_object()) fail(place, std::string("expected a mesh object, got ") + typeName(m));
    checkKeys(m, {"file", "builtin", "transform", "material", "emission_scale", "animation"}, place);
    bool hasFile = m.contains("file"), hasBuiltin = m.contains("builtin");
    if (hasFile == hasBuiltin) fail(place, "needs exactly one of 'file' or 'builtin'");
    if (hasBuiltin) {
      const json& b = m["builtin"];
      if (!b.is_string()) fail(place + ".builtin", std::string("expected a string, got ") + typeName(b));
      Params empty;
      if (!makeBuiltinScene(b.get<std::string>(), empty, part)) {
        std::string names;
        for (const auto& n : builtinSceneNames()) names += (names.empty() ? "" : ", ") + n;
        fail(place + ".builtin", "unknown built-in scene '" + b.get<std::string>() + "' (known: " + names + ")");
      }
    } else {
      const json& f = m["file"];
      if (!f.is_string()) fail(place + ".file", std::string("expected a string, got ") + typeName(f));
      std::string name = f.get<std::string>();
      if (name.empty()) fail(place + ".file", "empty file name");
      fs::path p = fs::path(name).is_absolute() ? fs::path(name) : fs::path(path_).parent_path() / name;
      std::string file = p.lexically_normal().string();
      std::error_code ec;  // non-throwing: a name the OS rejects (too long, ...) is just not found
      if (!fs::exists(p, ec)) fail(place + ".file", "'" + name + "' not found (looked for " + file + ")");
      if (fs::is_directory(p, ec)) fail(place + ".file", "'" + name + "' is a directory");
      std::string ext = p.extension().string();
      for (char& c : ext) c = char(std::tolower(c));
      try {
        if (ext == ".obj") {
          part = loadObj(file);
        } else if (ext == ".gltf" || ext == ".glb") {
          part = loadGltf(file);
        } else if (ext == ".json") {
          std::string canon = fs::weakly_canonical(p).string();
          for (const std::string& s : stack_)
            if (s == canon) {
              std::string chain;
              for (const std::string& c : stack_) chain += c + " -> ";
              fail(place + ".file", "cyclic include of '" + name + "' (" + chain + canon + ")");
            }
          stack_.push_back(canon);
          JsonSceneReader nested(file, stack_);
          part = nested.read();
          stack_.pop_back();
        } else {
          fail(place + ".file", "unknown scene format '" + ext + "' (expected .obj, .gltf, .glb or .json)");
        }
      } catch (const InputError& e) {
        std::string msg = e.what();
        if (msg.rfind(path_ + ": " + place, 0) == 0) throw;  // our own message
        throw InputError(msg + "\n  (included from " + path_ + ": " + place + ".file)");
      }
    }
    if (m.contains("transform")) xf = transform(m["transform"], place + ".transform");
    if (m.contains("material")) {
      const json& o = m["material"];
      std::string mp = place + ".material";
      if (!o.is_object()) fail(mp, std::string("expected an object, got ") + typeName(o));
      checkKeys(o, {"albedo", "emission", "two_sided"}, mp);
      if (o.contains("albedo")) {
        Vec3 a = vec3(o["albedo"], mp + ".albedo", 0.0);
        for (Material& mat : part.materials) {
          mat.albedo = a;
          mat.albedoTexture = -1;
        }
      }
      if (o.contains("emission")) {
        Vec3 e = vec3(o["emission"], mp + ".emission", 0.0);
        for (Material& mat : part.materials) mat.emission = e;
      }
      if (o.contains("two_sided")) {
        if (!o["two_sided"].is_boolean())
          fail(mp + ".two_sided", std::string("expected true or false, got ") + typeName(o["two_sided"]));
        for (Material& mat : part.materials) mat.twoSided = o["two_sided"].get<bool>();
      }
    }
    if (m.contains("emission_scale")) {
      float k = number(m["emission_scale"], place + ".emission_scale", 0.0, 1e30);
      for (Material& mat : part.materials) mat.emission *= k;
    }
  }

  std::string path_;
  std::vector<std::string>& stack_;
  const std::string* text_;
};

}  // namespace

Scene loadSceneJson(const std::string& path, Params& sceneParams) {
  if (!fs::exists(path)) throw InputError(path + ": no such file");
  std::vector<std::string> stack{fs::weakly_canonical(path).string()};
  JsonSceneReader reader(path, stack);
  return reader.read();
}

Scene loadSceneJsonText(const std::string& text, Params& sceneParams) {
  std::vector<std::string> stack{"<scene text>"};
  JsonSceneReader reader("<scene text>", stack, &text);
  Scene s = reader.read();
  s.name = "scene_text";
  return s;
}

}  // namespace restir
