// The scene model: plain data that every loader produces and every renderer part reads.
// Flattened triangles in world space, Lambertian materials, emissive triangles, one camera.
#pragma once
#include <cmath>
#include <cstdint>
#include <string>
#include <vector>

#include "core/math.h"
#include "core/params.h"
#include "scene/animation.h"

namespace restir {

/// Linear-RGB texture, wrapped (repeat) and bilinearly filtered; v = 0 is the image's bottom row.
struct Texture {
  std::string source;  // file it came from, for messages
  int width = 0, height = 0;
  std::vector<Vec3> texels;  // row-major, row 0 = top of the image
  Vec3 lookup(Vec2 uv) const;
};

/// An sRGB-encoded value in [0, 1] as linear (the sRGB transfer curve), for 8- and 16-bit
/// texture files (loaders).
inline float srgbToLinear(float c) { return c <= 0.04045f ? c / 12.92f : std::pow((c + 0.055f) / 1.055f, 2.4f); }

struct Material {
  std::string name;
  Vec3 albedo{0.8f, 0.8f, 0.8f};  // Lambertian reflectance, multiplied by the texture if any
  int albedoTexture = -1;         // index into Scene::textures, -1 for none
  Vec3 emission{0, 0, 0};         // emitted radiance (linear RGB) on the front side
  bool twoSided = false;          // emits on both sides when true
  /// The albedo texture's coordinate transform (glTF KHR_texture_transform): the texture is
  /// looked up at (m[0] u + m[1] v + m[2], m[3] u + m[4] v + m[5]); none when !hasUvTransform.
  bool hasUvTransform = false;
  float uvTransform[6] = {1, 0, 0, 0, 1, 0};
  Vec2 textureUv(Vec2 uv) const {
    if (!hasUvTransform) return uv;
    const float* m = uvTransform;
    return {m[0] * uv.x + m[1] * uv.y + m[2], m[3] * uv.x + m[4] * uv.y + m[5]};
  }
  bool emissive() const { return emission.x > 0 || emission.y > 0 || emission.z > 0; }
};

/// Pinhole camera. The image plane's vertical field of view is fovYDeg.
struct Camera {
  Vec3 position{0, 0, 5};
  Vec3 target{0, 0, 0};
  Vec3 up{0, 1, 0};
  float fovYDeg = 40.0f;
  int width = 640;
  int height = 360;
};

/// Front side of a triangle = the side cross(v1 - v0, v2 - v0) points to (counter-clockwise).
struct Triangle {
  uint32_t v[3];
  uint32_t material;
};

struct Scene {
  std::string name;    // built-in name or file stem
  std::string source;  // "builtin:NAME" or the file path
  std::vector<Vec3> positions;
  std::vector<Vec2> uvs;  // empty, or one per position
  std::vector<Triangle> triangles;
  std::vector<Material> materials;
  std::vector<Texture> textures;
  Camera camera;
  bool hasCamera = false;
  /// Optional per-frame cameras (frame i uses cameraPath[min(i, size-1)]); empty = static.
  std::vector<Camera> cameraPath;
  /// Moving meshes (scene/animation.h), disjoint vertex and triangle ranges; positions hold
  /// the pose of the scene's current time (poseScene). Empty: a static scene.
  std::vector<Animation> animations;
  bool animated() const { return !animations.empty(); }

  Box bounds() const;
  /// Hash of everything that changes the image (geometry, materials, textures, camera).
  uint64_t contentHash() const;
  /// Throws InputError (naming `source`) on out-of-range indices or non-finite values.
  void validate() const;
  /// Appends another scene's geometry, materials (textures re-indexed) and animations. When `other` has
  /// no materials, its triangles' material indices refer to this scene's materials.
  void append(const Scene& other);
  size_t emissiveTriangleCount() const;
};

/// A camera that frames `bounds` from the front (+z side, slightly above), 16:9.
Camera frameBounds(const Box& bounds);

/// Loads a built-in scene by name, a file by extension (.obj, .gltf, .glb, .json), or JSON scene
/// text (a string that starts with '{'; relative mesh paths are taken from the working folder).
/// `sceneParams` holds the `scene.*` keys with the prefix removed. Validates the result.
Scene loadScene(const std::string& nameOrPath, Params& sceneParams);

// Loaders, one per format (scene/load_*.cpp). All throw InputError naming file and line/key.
Scene loadObj(const std::string& path);
Scene loadGltf(const std::string& path);
Scene loadSceneJson(const std::string& path, Params& sceneParams);
/// The JSON scene format given as text; messages name it "<scene text>".
Scene loadSceneJsonText(const std::string& text, Params& sceneParams);

/// Built-in scenes (scene/builtin_*.cpp); returns false when `name` is not a built-in.
bool makeBuiltinScene(const std::string& name, Params& sceneParams, Scene& out);
std::vector<std::string> builtinSceneNames();

/// Writes DIR/scene.obj, DIR/scene.mtl, DIR/camera.json and DIR/scene.json (docs/usage.md).
void exportScene(const Scene& scene, const std::string& dir);

}  // namespace restir
