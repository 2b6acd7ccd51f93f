// glTF 2.0 loader (.gltf and .glb, via tinygltf).
//
// Reads the default scene (or scene 0, or every root node when the file has no scenes): triangle
// primitives (mode 4; other modes are skipped with a warning), indices of any unsigned integer
// type or none, POSITION and TEXCOORD_0, node transforms (matrix or TRS), and materials:
// baseColorFactor (rgb) -> albedo, baseColorTexture -> albedo texture (sRGB -> linear),
// emissiveFactor * KHR_materials_emissive_strength.emissiveStrength -> emission, times the
// emissiveTexture (read exactly: triangles are cut along its texels, scene/texel_split.h, each
// piece emitting factor x its texel; nearest lookup, repeat), doubleSided -> two-sided emitter.
// Primitives without a material get a grey 0.8 material.
// The first camera (lowest camera index referenced by a node) becomes the scene camera: it
// looks down its node's -Z with +Y up; the image is round(360 * aspectRatio) x 360, or 640x360.
// Every accessor, buffer view and index is range-checked; errors name the file and the
// mesh/primitive/accessor. Sparse accessors are read (materialized); KHR_mesh_quantization
// allows integer and normalized POSITION and TEXCOORD; KHR_texture_transform and the texCoord
// set apply to the base colour and emissive textures; KHR_draco_mesh_compression and
// EXT_meshopt_compression are decoded first (scene/gltf_decompress.h); a required extension not
// implemented is an error, an optional one a warning; only the images of base colour and
// emissive textures are decoded.
// Animation: the first animation's translation, rotation and scale channels (LINEAR or STEP,
// float output) move their nodes' meshes (scene/animation.h: keys at the union of the
// channels' times, exact for LINEAR); CUBICSPLINE, a node whose channels mix interpolations,
// and an animated node under another are refused with a message; morph-target weights are
// ignored with a warning, and so are animations after the first.
#include <algorithm>
#include <array>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <map>
#include <memory>
#include <tuple>

#include <tiny_gltf.h>

#include "core/error.h"
#include "scene/gltf_decompress.h"
#include "scene/scene.h"
#include "scene/texel_split.h"

namespace restir {

namespace fs = std::filesystem;

namespace {

// Column-major 4x4 in double (glTF convention).
struct Mat4 {
  double m[16] = {1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1};
  double& at(int r, int c) { return m[c * 4 + r]; }
  double at(int r, int c) const { return m[c * 4 + r]; }
  Mat4 operator*(const Mat4& o) const {
    Mat4 r;
    for (int i = 0; i < 4; ++i)
      for (int j = 0; j < 4; ++j) {
        double v = 0;
        for (int k = 0; k < 4; ++k) v += at(i, k) * o.at(k, j);
        r.at(i, j) = v;
      }
    return r;
  }
  Vec3 point(const double p[3]) const {
    double o[3];
    for (int i = 0; i < 3; ++i) o[i] = at(i, 0) * p[0] + at(i, 1) * p[1] + at(i, 2) * p[2] + at(i, 3);
    return {float(o[0]), float(o[1]), float(o[2])};
  }
  Vec3 vector(double x, double y, double z) const {
    return {float(at(0, 0) * x + at(0, 1) * y + at(0, 2) * z), float(at(1, 0) * x + at(1, 1) * y + at(1, 2) * z),
            float(at(2, 0) * x + at(2, 1) * y + at(2, 2) * z)};
  }
  double det3() const {
    return at(0, 0) * (at(1, 1) * at(2, 2) - at(1, 2) * at(2, 1)) -
           at(0, 1) * (at(1, 0) * at(2, 2) - at(1, 2) * at(2, 0)) +
           at(0, 2) * (at(1, 0) * at(2, 1) - at(1, 1) * at(2, 0));
  }
};

class GltfReader {
 public:
  GltfReader(const std::string& path, const tinygltf::Model& model,
             const std::map<int, std::vector<unsigned char>>& encoded)
      : path_(path), model_(model), encoded_(encoded) {}

  Scene read() {
    scene_.source = path_;
    scene_.name = fs::path(path_).stem().string();
    std::vector<int> roots;
    int si = model_.defaultScene >= 0 ? model_.defaultScene : (model_.scenes.empty() ? -1 : 0);
    if (si >= int(model_.scenes.size())) fail("default scene " + std::to_string(si) + " does not exist");
    if (si >= 0) {
      roots = model_.scenes[size_t(si)].nodes;
    } else {  // no scenes: every node that is nobody's child
      std::vector<bool> child(model_.nodes.size(), false);
      for (const auto& n : model_.nodes)
        for (int c : n.children)
          if (c >= 0 && size_t(c) < child.size()) child[size_t(c)] = true;
      for (size_t i = 0; i < child.size(); ++i)
        if (!child[i]) roots.push_back(int(i));
    }
    checkExtensions();
    readAnimation();
    std::vector<int> stack;
    for (int r : roots) visit(r, Mat4(), stack, Motion{});
    if (bestCamera_ >= 0) {
      scene_.camera = camera_;
      scene_.hasCamera = true;
    }
    if (!anyUv_) scene_.uvs.clear();
    if (scene_.triangles.empty()) fail("no triangle primitives in the scene");
    poseScene(scene_, 0.0f);
    return std::move(scene_);
  }

 private:
  [[noreturn]] void fail(const std::string& what) const { throw InputError(path_ + ": " + what); }

  // ---- Extensions ----
  /// The extensions this loader implements.
  static bool supported(const std::string& e) {
    return e == "KHR_materials_emissive_strength" || e == "KHR_mesh_quantization" || e == "KHR_texture_transform" ||
           isGltfCompressionExtension(e);
  }
  bool uses(const std::string& e) const {
    return std::find(model_.extensionsUsed.begin(), model_.extensionsUsed.end(), e) != model_.extensionsUsed.end() ||
           std::find(model_.extensionsRequired.begin(), model_.extensionsRequired.end(), e) !=
               model_.extensionsRequired.end();
  }
  /// A required extension the loader does not implement is an error naming it; unimplemented
  /// optional ones are one warning.
  void checkExtensions() const {
    for (const std::string& e : model_.extensionsRequired)
      if (!supported(e))
        fail("requires the extension " + e +
             ", which this loader does not implement (it implements KHR_draco_mesh_compression, "
             "EXT_meshopt_compression, KHR_materials_emissive_strength, KHR_mesh_quantization, "
             "KHR_texture_transform)");
    std::string ignored;
    for (const std::string& e : model_.extensionsUsed)
      if (!supported(e)) ignored += (ignored.empty() ? "" : ", ") + e;
    if (!ignored.empty()) warn(path_ + ": optional extensions not implemented, ignored: " + ignored);
  }

  // ---- Animation ----
  /// One node's channels: times and values per path (translation, rotation, scale).
  struct Track {
    std::vector<float> time[3];
    std::vector<std::array<double, 4>> value[3];
    int interpolation = -1;  // 0 linear, 1 step; -1 none yet
  };
  /// Where a visit stands in an animated node's subtree: the animated node (-1: none), the
  /// world transform above it and the static chain below it.
  struct Motion {
    int node = -1;
    Mat4 above, below;
  };

  void readAnimation() {
    if (model_.animations.empty()) return;
    if (model_.animations.size() > 1)
      warn(path_ + ": " + std::to_string(model_.animations.size()) + " animations; only the first (animation 0) plays");
    const tinygltf::Animation& an = model_.animations[0];
    for (size_t ci = 0; ci < an.channels.size(); ++ci) {
      const tinygltf::AnimationChannel& ch = an.channels[ci];
      const std::string where = "animation 0 channel " + std::to_string(ci);
      const int path = ch.target_path == "translation" ? 0
                       : ch.target_path == "rotation"  ? 1
                       : ch.target_path == "scale"     ? 2
                                                       : -1;
      if (path < 0) {
        warn(path_ + ": " + where + ": path '" + ch.target_path + "' is not supported; ignored");
        continue;
      }
      if (ch.target_node < 0 || size_t(ch.target_node) >= model_.nodes.size())
        fail(where + ": target node " + std::to_string(ch.target_node) + " out of range");
      if (ch.sampler < 0 || size_t(ch.sampler) >= an.samplers.size())
        fail(where + ": sampler " + std::to_string(ch.sampler) + " out of range");
      const tinygltf::AnimationSampler& sm = an.samplers[size_t(ch.sampler)];
      const std::string interp = sm.interpolation.empty() ? "LINEAR" : sm.interpolation;
      if (interp == "CUBICSPLINE")
        fail(where + ": CUBICSPLINE interpolation is not supported (re-export with LINEAR or STEP)");
      if (interp != "LINEAR" && interp != "STEP") fail(where + ": unknown interpolation '" + interp + "'");
      Track& tr = tracks_[ch.target_node];
      const int mode = interp == "STEP" ? 1 : 0;
      if (tr.interpolation >= 0 && tr.interpolation != mode)
        fail(where + ": node " + std::to_string(ch.target_node) + "'s channels mix LINEAR and STEP (not supported)");
      tr.interpolation = mode;
      if (!tr.time[path].empty())
        fail(where + ": node " + std::to_string(ch.target_node) + " has two " + ch.target_path + " channels");
      const View in = accessor(sm.input, TINYGLTF_TYPE_SCALAR, where + " input");
      const View out = accessor(sm.output, path == 1 ? TINYGLTF_TYPE_VEC4 : TINYGLTF_TYPE_VEC3, where + " output");
      if (in.componentType != TINYGLTF_COMPONENT_TYPE_FLOAT) fail(where + ": input times must be float");
      if (out.componentType != TINYGLTF_COMPONENT_TYPE_FLOAT)
        fail(where + ": output must be float (quantized animation data is not supported)");
      if (in.count == 0 || out.count != in.count)
        fail(where + ": " + std::to_string(in.count) + " times but " + std::to_string(out.count) + " values");
      for (size_t k = 0; k < in.count; ++k) {
        const float t = float(component(in, k, 0));
        if (!std::isfinite(t) || (k > 0 && !(t > tr.time[path].back())))
          fail(where + ": input time " + std::to_string(k) + " is not finite or does not increase");
        tr.time[path].push_back(t);
        std::array<double, 4> v{};
        for (int c = 0; c < out.components; ++c) v[size_t(c)] = component(out, k, c);
        for (double x : v)
          if (!std::isfinite(x)) fail(where + ": output value " + std::to_string(k) + " is not finite");
        tr.value[path].push_back(v);
      }
    }
  }

  /// The node's static TRS (the defaults for paths without a channel).
  void nodeTrs(const tinygltf::Node& n, Vec3& t, Quat& r, Vec3& s) const {
    t = Vec3(0.0f), r = Quat(), s = Vec3(1.0f);
    if (n.translation.size() == 3) t = {float(n.translation[0]), float(n.translation[1]), float(n.translation[2])};
    if (n.rotation.size() == 4)
      r = {float(n.rotation[3]), float(n.rotation[0]), float(n.rotation[1]), float(n.rotation[2])};
    if (n.scale.size() == 3) s = {float(n.scale[0]), float(n.scale[1]), float(n.scale[2])};
  }

  /// Keyframes of node ni at the union of its channels' times; each path interpolated as its
  /// channel says (rotations by slerp), the node's own value where it has no channel.
  Animation animationOf(int ni, const std::string& where) const {
    const Track& tr = tracks_.at(ni);
    const tinygltf::Node& n = model_.nodes[size_t(ni)];
    if (n.matrix.size() == 16) fail(where + ": an animated node must use TRS, not a matrix");
    Animation a;
    a.name = where;
    a.interpolation = tr.interpolation == 1 ? Interpolation::Step : Interpolation::Linear;
    std::vector<float> times;
    for (const auto& ts : tr.time) times.insert(times.end(), ts.begin(), ts.end());
    std::sort(times.begin(), times.end());
    times.erase(std::unique(times.begin(), times.end()), times.end());
    Vec3 t0, s0;
    Quat r0;
    nodeTrs(n, t0, r0, s0);
    auto sample = [&](int path, float time, std::array<double, 4>& out) {
      const auto& ts = tr.time[path];
      const auto& vs = tr.value[path];
      size_t hi = size_t(std::upper_bound(ts.begin(), ts.end(), time) - ts.begin());
      if (hi == 0) return out = vs.front(), void();
      if (hi == ts.size() || tr.interpolation == 1) return out = vs[hi - 1], void();
      const double u = (double(time) - ts[hi - 1]) / (double(ts[hi]) - ts[hi - 1]);
      if (path == 1) {
        const auto &p = vs[hi - 1], &q = vs[hi];
        const Quat x = slerp({float(p[3]), float(p[0]), float(p[1]), float(p[2])},
                             {float(q[3]), float(q[0]), float(q[1]), float(q[2])}, float(u));
        out = {x.x, x.y, x.z, x.w};
        return;
      }
      for (int c = 0; c < 3; ++c)
        out[size_t(c)] = vs[hi - 1][size_t(c)] + u * (vs[hi][size_t(c)] - vs[hi - 1][size_t(c)]);
    };
    for (float time : times) {
      Keyframe k;
      k.time = time;
      k.translation = t0, k.rotation = r0, k.scale = s0;
      std::array<double, 4> v;
      if (!tr.time[0].empty()) sample(0, time, v), k.translation = {float(v[0]), float(v[1]), float(v[2])};
      if (!tr.time[1].empty()) {
        sample(1, time, v);
        const double len = std::sqrt(v[0] * v[0] + v[1] * v[1] + v[2] * v[2] + v[3] * v[3]);
        if (!(len > 0)) fail(where + ": a rotation key is the zero quaternion");
        k.rotation = {float(v[3] / len), float(v[0] / len), float(v[1] / len), float(v[2] / len)};
      }
      if (!tr.time[2].empty()) sample(2, time, v), k.scale = {float(v[0]), float(v[1]), float(v[2])};
      a.keys.push_back(k);
    }
    validateKeyframes(a.keys, path_ + ": " + where + ": keyframes");
    return a;
  }

  static Affine affineOf(const Mat4& m) {
    Affine a;
    for (int r = 0; r < 3; ++r)
      for (int c = 0; c < 4; ++c) a.m[r][c] = float(m.at(r, c));
    return a;
  }

  void visit(int ni, const Mat4& parent, std::vector<int>& stack, Motion motion) {
    if (ni < 0 || size_t(ni) >= model_.nodes.size()) fail("node index " + std::to_string(ni) + " out of range");
    for (int s : stack)
      if (s == ni) fail("node " + std::to_string(ni) + " is its own ancestor (cycle in the node hierarchy)");
    const tinygltf::Node& n = model_.nodes[size_t(ni)];
    std::string where = "node " + std::to_string(ni) + (n.name.empty() ? "" : " ('" + n.name + "')");
    Mat4 local;
    if (n.matrix.size() == 16) {
      for (int i = 0; i < 16; ++i) local.m[i] = n.matrix[size_t(i)];
    } else {
      if (!n.matrix.empty()) fail(where + ": matrix must have 16 numbers");
      Mat4 t, r, s;
      if (!n.translation.empty()) {
        if (n.translation.size() != 3) fail(where + ": translation must have 3 numbers");
        for (int i = 0; i < 3; ++i) t.at(i, 3) = n.translation[size_t(i)];
      }
      if (!n.rotation.empty()) {
        if (n.rotation.size() != 4) fail(where + ": rotation must be a quaternion (4 numbers)");
        double x = n.rotation[0], y = n.rotation[1], z = n.rotation[2], w = n.rotation[3];
        double len = std::sqrt(x * x + y * y + z * z + w * w);
        if (!(len > 0) || !std::isfinite(len)) fail(where + ": rotation quaternion is zero or not finite");
        x /= len;
        y /= len;
        z /= len;
        w /= len;
        r.at(0, 0) = 1 - 2 * (y * y + z * z);
        r.at(0, 1) = 2 * (x * y - z * w);
        r.at(0, 2) = 2 * (x * z + y * w);
        r.at(1, 0) = 2 * (x * y + z * w);
        r.at(1, 1) = 1 - 2 * (x * x + z * z);
        r.at(1, 2) = 2 * (y * z - x * w);
        r.at(2, 0) = 2 * (x * z - y * w);
        r.at(2, 1) = 2 * (y * z + x * w);
        r.at(2, 2) = 1 - 2 * (x * x + y * y);
      }
      if (!n.scale.empty()) {
        if (n.scale.size() != 3) fail(where + ": scale must have 3 numbers");
        for (int i = 0; i < 3; ++i) s.at(i, i) = n.scale[size_t(i)];
      }
      local = t * r * s;
    }
    for (double v : local.m)
      if (!std::isfinite(v)) fail(where + ": transform is not finite");
    Mat4 world = parent * local;
    // An animated node starts a moving subtree: its meshes move by above * TRS(t) * below.
    if (tracks_.count(ni)) {
      if (motion.node >= 0)
        fail(where + ": an animated node under the animated node " + std::to_string(motion.node) +
             " (nested animated nodes are not supported)");
      motion.node = ni, motion.above = parent, motion.below = Mat4();
    } else if (motion.node >= 0 && motion.node != ni) {
      motion.below = motion.below * local;
    }
    if (n.mesh >= 0) {
      const uint32_t v0 = uint32_t(scene_.positions.size()), t0 = uint32_t(scene_.triangles.size());
      addMesh(n.mesh, world, where);
      if (motion.node >= 0 && scene_.triangles.size() > t0) {
        const std::string animated = "node " + std::to_string(motion.node);
        Animation a = animationOf(motion.node, animated);
        a.parent = affineOf(motion.above);
        a.firstVertex = v0, a.vertexCount = uint32_t(scene_.positions.size()) - v0;
        a.firstTriangle = t0, a.triangleCount = uint32_t(scene_.triangles.size()) - t0;
        // The winding addMesh chose for the static pose must hold at every pose (whose scale
        // keys are positive): the animated node's own static transform must not mirror.
        if ((motion.above.det3() * motion.below.det3() < 0) != (world.det3() < 0))
          fail(animated + ": a mirroring static transform on an animated node is not supported");
        // The vertices in the animated node's space: the static chain below it applied.
        for (const Vec3& p : meshLocal_) {
          const double q[3] = {p.x, p.y, p.z};
          a.local.push_back(motion.below.point(q));
        }
        scene_.animations.push_back(std::move(a));
      }
    }
    if (n.camera >= 0) addCamera(n.camera, world, where);
    stack.push_back(ni);
    for (int c : n.children) visit(c, world, stack, motion);
    stack.pop_back();
  }

  void addCamera(int ci, const Mat4& world, const std::string& where) {
    if (size_t(ci) >= model_.cameras.size()) fail(where + ": camera " + std::to_string(ci) + " out of range");
    if (bestCamera_ >= 0 && ci >= bestCamera_) return;
    const tinygltf::Camera& c = model_.cameras[size_t(ci)];
    if (c.type != "perspective") {
      warn(path_ + ": camera " + std::to_string(ci) + " is not perspective; ignored");
      return;
    }
    Camera cam;
    double p0[3] = {0, 0, 0};
    cam.position = world.point(p0);
    Vec3 fwd = world.vector(0, 0, -1), up = world.vector(0, 1, 0);
    if (!(length(fwd) > 0) || !(length(up) > 0)) fail(where + ": camera transform is degenerate");
    cam.target = cam.position + normalize(fwd);
    cam.up = normalize(up);
    double yfov = c.perspective.yfov;
    if (!(yfov > 0 && yfov < kPi)) fail("camera " + std::to_string(ci) + ": yfov must be in (0, pi) radians");
    cam.fovYDeg = float(yfov * 180.0 / 3.14159265358979323846);
    if (c.perspective.aspectRatio > 0) {
      if (!std::isfinite(c.perspective.aspectRatio) || c.perspective.aspectRatio > 100)
        fail("camera " + std::to_string(ci) + ": aspectRatio is out of range");
      cam.width = std::max(1, int(std::lround(360.0 * c.perspective.aspectRatio)));
      cam.height = 360;
    } else {
      cam.width = 640;
      cam.height = 360;
    }
    camera_ = cam;
    bestCamera_ = ci;
  }

  // Returns a pointer to element i's bytes, with `elemSize` bytes guaranteed readable.
  struct View {
    const unsigned char* base = nullptr;  // nullptr: accessor without buffer view (all zeros)
    size_t stride = 0;
    size_t count = 0;
    int componentType = 0;
    int components = 0;
    bool normalized = false;
    std::shared_ptr<const std::vector<double>> dense;  // a sparse accessor's elements, materialized
  };

  View accessor(int ai, int wantType, const std::string& where) {
    std::string aw = where + ": accessor " + std::to_string(ai);
    if (ai < 0 || size_t(ai) >= model_.accessors.size()) fail(aw + " out of range");
    const tinygltf::Accessor& a = model_.accessors[size_t(ai)];
    if (a.type != wantType) fail(aw + ": unexpected element type " + std::to_string(a.type));
    View v;
    v.count = size_t(a.count);
    v.componentType = a.componentType;
    v.components = tinygltf::GetNumComponentsInType(uint32_t(a.type));
    v.normalized = a.normalized;
    viewBytes(v, a.bufferView, a.byteOffset, aw);
    if (a.sparse.isSparse) densify(v, a, aw);
    return v;
  }

  /// Points v (count, componentType, components set) at its elements in buffer view `bvi` from
  /// byteOffset, range-checked; no buffer view (-1): all zeros.
  void viewBytes(View& v, int bvi, size_t byteOffset, const std::string& aw) const {
    int csize = tinygltf::GetComponentSizeInBytes(uint32_t(v.componentType));
    if (csize <= 0 || v.components <= 0) fail(aw + ": invalid component type " + std::to_string(v.componentType));
    size_t elem = size_t(csize) * size_t(v.components);
    if (bvi < 0) return;
    if (size_t(bvi) >= model_.bufferViews.size()) fail(aw + ": buffer view " + std::to_string(bvi) + " out of range");
    const tinygltf::BufferView& bv = model_.bufferViews[size_t(bvi)];
    if (bv.buffer < 0 || size_t(bv.buffer) >= model_.buffers.size())
      fail(aw + ": buffer " + std::to_string(bv.buffer) + " out of range");
    const tinygltf::Buffer& b = model_.buffers[size_t(bv.buffer)];
    if (bv.byteOffset > b.data.size() || bv.byteLength > b.data.size() - bv.byteOffset)
      fail(aw + ": buffer view " + std::to_string(bvi) + " lies outside buffer " + std::to_string(bv.buffer) + " (" +
           std::to_string(b.data.size()) + " bytes)");
    v.stride = bv.byteStride ? bv.byteStride : elem;
    if (v.stride < elem) fail(aw + ": byteStride is smaller than an element");
    if (v.count > 0) {
      size_t need = byteOffset + v.stride * (v.count - 1) + elem;
      if (byteOffset > bv.byteLength || need > bv.byteLength || v.count > bv.byteLength)
        fail(aw + ": " + std::to_string(v.count) + " elements do not fit in buffer view " + std::to_string(bvi) + " (" +
             std::to_string(bv.byteLength) + " bytes)");
    }
    v.base = b.data.data() + bv.byteOffset + byteOffset;
  }

  /// A sparse accessor's elements: the base (its buffer view, or zeros) with the sparse values
  /// written at the sparse indices, as doubles (View::dense).
  void densify(View& v, const tinygltf::Accessor& a, const std::string& aw) const {
    const std::string sw = aw + " (sparse)";
    auto dense = std::make_shared<std::vector<double>>(v.count * size_t(v.components));
    for (size_t i = 0; i < v.count; ++i)
      for (int c = 0; c < v.components; ++c) (*dense)[i * size_t(v.components) + size_t(c)] = component(v, i, c);
    const size_t n = size_t(a.sparse.count);
    if (n > v.count) fail(sw + ": " + std::to_string(n) + " sparse elements for " + std::to_string(v.count));
    View iv, vv;
    iv.count = vv.count = n;
    iv.componentType = a.sparse.indices.componentType;
    iv.components = 1;
    if (iv.componentType != TINYGLTF_COMPONENT_TYPE_UNSIGNED_BYTE &&
        iv.componentType != TINYGLTF_COMPONENT_TYPE_UNSIGNED_SHORT &&
        iv.componentType != TINYGLTF_COMPONENT_TYPE_UNSIGNED_INT)
      fail(sw + ": indices must be unsigned integers");
    if (a.sparse.indices.bufferView < 0 || a.sparse.values.bufferView < 0)
      fail(sw + ": indices and values need buffer views");
    viewBytes(iv, a.sparse.indices.bufferView, size_t(a.sparse.indices.byteOffset), sw + " indices");
    vv.componentType = v.componentType, vv.components = v.components, vv.normalized = v.normalized;
    viewBytes(vv, a.sparse.values.bufferView, size_t(a.sparse.values.byteOffset), sw + " values");
    for (size_t k = 0; k < n; ++k) {
      const uint64_t i = index(iv, k);
      if (i >= v.count)
        fail(sw + ": index " + std::to_string(k) + " = " + std::to_string(i) + " is out of range (" +
             std::to_string(v.count) + " elements)");
      for (int c = 0; c < v.components; ++c) (*dense)[i * size_t(v.components) + size_t(c)] = component(vv, k, c);
    }
    v.dense = std::move(dense);
  }

  static double component(const View& v, size_t i, int c) {
    if (v.dense) return (*v.dense)[i * size_t(v.components) + size_t(c)];
    if (!v.base) return 0.0;
    const unsigned char* p = v.base + v.stride * i;
    switch (v.componentType) {
      case TINYGLTF_COMPONENT_TYPE_FLOAT: {
        float f;
        std::memcpy(&f, p + 4 * c, 4);
        return f;
      }
      case TINYGLTF_COMPONENT_TYPE_UNSIGNED_BYTE: {
        uint8_t x = p[c];
        return v.normalized ? x / 255.0 : x;
      }
      case TINYGLTF_COMPONENT_TYPE_BYTE: {
        int8_t x;
        std::memcpy(&x, p + c, 1);
        return v.normalized ? std::max(x / 127.0, -1.0) : x;
      }
      case TINYGLTF_COMPONENT_TYPE_UNSIGNED_SHORT: {
        uint16_t x;
        std::memcpy(&x, p + 2 * c, 2);
        return v.normalized ? x / 65535.0 : x;
      }
      case TINYGLTF_COMPONENT_TYPE_SHORT: {
        int16_t x;
        std::memcpy(&x, p + 2 * c, 2);
        return v.normalized ? std::max(x / 32767.0, -1.0) : x;
      }
      case TINYGLTF_COMPONENT_TYPE_UNSIGNED_INT: {
        uint32_t x;
        std::memcpy(&x, p + 4 * c, 4);
        return x;
      }
      case TINYGLTF_COMPONENT_TYPE_INT: {
        int32_t x;
        std::memcpy(&x, p + 4 * c, 4);
        return x;
      }
      case TINYGLTF_COMPONENT_TYPE_DOUBLE: {
        double d;
        std::memcpy(&d, p + 8 * c, 8);
        return d;
      }
    }
    return 0.0;
  }

  static uint64_t index(const View& v, size_t i) {
    if (v.dense) {
      const double x = (*v.dense)[i];
      return x < 0 ? UINT64_MAX : uint64_t(x);
    }
    if (!v.base) return 0;
    const unsigned char* p = v.base + v.stride * i;
    switch (v.componentType) {
      case TINYGLTF_COMPONENT_TYPE_UNSIGNED_BYTE:
        return p[0];
      case TINYGLTF_COMPONENT_TYPE_UNSIGNED_SHORT: {
        uint16_t x;
        std::memcpy(&x, p, 2);
        return x;
      }
      case TINYGLTF_COMPONENT_TYPE_UNSIGNED_INT: {
        uint32_t x;
        std::memcpy(&x, p, 4);
        return x;
      }
      case TINYGLTF_COMPONENT_TYPE_BYTE: {
        int8_t x;
        std::memcpy(&x, p, 1);
        return x < 0 ? UINT64_MAX : uint64_t(x);
      }
      case TINYGLTF_COMPONENT_TYPE_SHORT: {
        int16_t x;
        std::memcpy(&x, p, 2);
        return x < 0 ? UINT64_MAX : uint64_t(x);
      }
      case TINYGLTF_COMPONENT_TYPE_INT: {
        int32_t x;
        std::memcpy(&x, p, 4);
        return x < 0 ? UINT64_MAX : uint64_t(x);
      }
    }
    return UINT64_MAX;
  }

  uint32_t material(int mi, const std::string& where) {
    if (mi < 0) {
      if (defaultMaterial_ < 0) {
        Material d;
        d.name = "default";
        defaultMaterial_ = int(scene_.materials.size());
        scene_.materials.push_back(d);
      }
      return uint32_t(defaultMaterial_);
    }
    if (size_t(mi) >= model_.materials.size()) fail(where + ": material " + std::to_string(mi) + " out of range");
    auto found = materialMap_.find(mi);
    if (found != materialMap_.end()) return found->second;
    const tinygltf::Material& gm = model_.materials[size_t(mi)];
    std::string mw = "material " + std::to_string(mi) + (gm.name.empty() ? "" : " ('" + gm.name + "')");
    Material m;
    m.name = gm.name.empty() ? "material" + std::to_string(mi) : gm.name;
    const auto& bc = gm.pbrMetallicRoughness.baseColorFactor;
    if (bc.size() != 4) fail(mw + ": baseColorFactor must have 4 numbers");
    m.albedo = {float(bc[0]), float(bc[1]), float(bc[2])};
    int texCoord = 0;
    if (gm.pbrMetallicRoughness.baseColorTexture.index >= 0) {
      const tinygltf::TextureInfo& ti = gm.pbrMetallicRoughness.baseColorTexture;
      texCoord = ti.texCoord;
      m.albedoTexture = texture(ti.index, mw);
      auto tt = ti.extensions.find("KHR_texture_transform");
      if (tt != ti.extensions.end()) textureTransform(tt->second, mw + ": baseColorTexture", m, texCoord);
    }
    if (texCoord < 0 || texCoord > 15) fail(mw + ": texCoord " + std::to_string(texCoord) + " is out of range");
    const auto& ef = gm.emissiveFactor;
    if (ef.size() != 3) fail(mw + ": emissiveFactor must have 3 numbers");
    double strength = 1.0;
    auto ext = gm.extensions.find("KHR_materials_emissive_strength");
    if (ext != gm.extensions.end() && ext->second.Has("emissiveStrength")) {
      const tinygltf::Value& v = ext->second.Get("emissiveStrength");
      if (!v.IsNumber()) fail(mw + ": KHR_materials_emissive_strength.emissiveStrength must be a number");
      strength = v.GetNumberAsDouble();
    }
    m.emission = Vec3(float(ef[0] * strength), float(ef[1] * strength), float(ef[2] * strength));
    if (!isFinite(m.albedo) || !isFinite(m.emission)) fail(mw + ": colour is not finite");
    if (m.emission.x < 0 || m.emission.y < 0 || m.emission.z < 0) fail(mw + ": negative emission");
    if (m.albedo.x < 0 || m.albedo.y < 0 || m.albedo.z < 0) fail(mw + ": negative baseColorFactor");
    m.twoSided = gm.doubleSided;
    uint32_t idx = uint32_t(scene_.materials.size());
    // An emissive texture (only where the factor emits): its image, coordinate set and transform;
    // the triangles are cut along its texels in addMesh.
    if (gm.emissiveTexture.index >= 0 && m.emissive()) {
      const tinygltf::TextureInfo& ti = gm.emissiveTexture;
      EmissionTexture et;
      et.texture = texture(ti.index, mw + ": emissiveTexture");
      et.texCoord = ti.texCoord;
      Material transform;
      auto tt = ti.extensions.find("KHR_texture_transform");
      if (tt != ti.extensions.end()) textureTransform(tt->second, mw + ": emissiveTexture", transform, et.texCoord);
      et.transform = transform;
      if (et.texCoord < 0 || et.texCoord > 15)
        fail(mw + ": emissiveTexture texCoord " + std::to_string(et.texCoord) + " is out of range");
      emissionTexture_[idx] = et;
    }
    scene_.materials.push_back(m);
    materialMap_[mi] = idx;
    if (texCoord != 0) texCoordOf_[idx] = texCoord;
    return idx;
  }

  // ---- Emissive textures ----
  struct EmissionTexture {
    int texture = -1;    // into scene_.textures
    int texCoord = 0;    // its TEXCOORD set
    Material transform;  // its KHR_texture_transform (uvTransform), none by default
  };
  /// The most texels the emissive triangles of one file may be cut into.
  static constexpr size_t kMaxEmissivePieces = size_t(4) << 20;

  /// Cuts triangles [first, end) of a primitive with a textured emissive material along the
  /// texture's texels (scene/texel_split.h): each piece gets emission = factor x its texel
  /// (nearest lookup, repeat), exactly the texture's emission; a piece whose texel is black is
  /// not an emitter. `meshStart` is the mesh's first vertex (meshLocal_[0]).
  void cutEmissive(const tinygltf::Primitive& prim, const std::string& where, uint32_t mat, size_t first,
                   size_t meshStart, size_t primBase, size_t vertexCount) {
    const EmissionTexture& et = emissionTexture_.at(mat);
    const Texture& tex = scene_.textures[size_t(et.texture)];
    const std::string uvName = "TEXCOORD_" + std::to_string(et.texCoord);
    auto tc = prim.attributes.find(uvName);
    if (tc == prim.attributes.end()) fail(where + ": no " + uvName + " for its material's emissiveTexture");
    const View tv = accessor(tc->second, TINYGLTF_TYPE_VEC2, where);
    if (tv.componentType != TINYGLTF_COMPONENT_TYPE_FLOAT && !uses("KHR_mesh_quantization"))
      fail(where + ": " + uvName + " must be float (integer coordinates need KHR_mesh_quantization)");
    if (tv.count != vertexCount) fail(where + ": " + uvName + " count differs from POSITION count");
    // Each vertex's texel coordinates (x right, y down from the image's top).
    auto texel = [&](size_t globalVertex) {
      const size_t i = globalVertex - primBase;
      const Vec2 uv = et.transform.textureUv({float(component(tv, i, 0)), 1.0f - float(component(tv, i, 1))});
      if (!std::isfinite(uv.x) || !std::isfinite(uv.y))
        fail(where + ": " + uvName + " element " + std::to_string(i) + " is not finite");
      return std::array<double, 2>{double(uv.x) * tex.width, (1.0 - double(uv.y)) * tex.height};
    };
    const std::vector<Triangle> cut(scene_.triangles.begin() + long(first), scene_.triangles.end());
    scene_.triangles.resize(first);
    std::vector<TexelPiece> pieces;
    for (const Triangle& t : cut) {
      if (!splitAlongTexels({texel(t.v[0]), texel(t.v[1]), texel(t.v[2])}, kMaxEmissivePieces - emissivePieces_,
                            pieces) ||
          (emissivePieces_ += pieces.size()) > kMaxEmissivePieces)
        fail(where + ": its emissiveTexture (" + std::to_string(tex.width) + "x" + std::to_string(tex.height) +
             ") has its triangles cross more than " + std::to_string(kMaxEmissivePieces) +
             " texels (a very fine emissive image or coordinate scale); use a smaller emissive image");
      for (const TexelPiece& piece : pieces) {
        Triangle nt;
        nt.material = emissionVariant(mat, tex, piece.texelX, piece.texelY);
        for (int k = 0; k < 3; ++k) {
          // The corner's position, mesh-space position and coordinates from the triangle's.
          const float b1 = float(piece.corners[size_t(k)][0]), b2 = float(piece.corners[size_t(k)][1]);
          auto at = [&](Vec3 p0, Vec3 p1, Vec3 p2) { return p0 + (p1 - p0) * b1 + (p2 - p0) * b2; };
          auto local = [&](int c) { return meshLocal_[t.v[c] - meshStart]; };
          auto uv = [&](int c) { return Vec3(scene_.uvs[t.v[c]].x, scene_.uvs[t.v[c]].y, 0.0f); };
          nt.v[k] = uint32_t(scene_.positions.size());
          scene_.positions.push_back(at(scene_.positions[t.v[0]], scene_.positions[t.v[1]], scene_.positions[t.v[2]]));
          meshLocal_.push_back(at(local(0), local(1), local(2)));
          if (anyUv_) {
            const Vec3 u = at(uv(0), uv(1), uv(2));
            scene_.uvs.push_back({u.x, u.y});
          }
        }
        scene_.triangles.push_back(nt);
      }
    }
  }

  /// The material `mat` emitting factor x texel (x, y) (wrapped): one per distinct emission.
  uint32_t emissionVariant(uint32_t mat, const Texture& tex, long long x, long long y) {
    const long long w = tex.width, h = tex.height;
    const Vec3 texelValue = tex.texels[size_t(((y % h) + h) % h) * size_t(w) + size_t(((x % w) + w) % w)];
    const Vec3 e = scene_.materials[mat].emission * texelValue;
    const auto key = std::make_tuple(mat, e.x, e.y, e.z);
    auto found = variants_.find(key);
    if (found != variants_.end()) return found->second;
    Material m = scene_.materials[mat];
    m.emission = e;
    m.name += "@texel";
    const uint32_t idx = uint32_t(scene_.materials.size());
    scene_.materials.push_back(m);
    variants_[key] = idx;
    return idx;
  }

  /// KHR_texture_transform: uv' = T(offset) R(rotation) S(scale) uv in glTF's coordinates (v
  /// down), composed with the flips to and from the scene's (v up) into m.uvTransform; its
  /// texCoord replaces the texture's.
  void textureTransform(const tinygltf::Value& v, const std::string& where, Material& m, int& texCoord) const {
    auto numbers = [&](const char* key, int n, std::array<double, 2> def) {
      if (!v.Has(key)) return def;
      const tinygltf::Value& a = v.Get(key);
      if (n == 1) {
        if (!a.IsNumber()) fail(where + ": KHR_texture_transform." + key + " must be a number");
        return std::array<double, 2>{a.GetNumberAsDouble(), 0};
      }
      if (!a.IsArray() || a.ArrayLen() != 2 || !a.Get(0).IsNumber() || !a.Get(1).IsNumber())
        fail(where + ": KHR_texture_transform." + key + " must be an array of 2 numbers");
      return std::array<double, 2>{a.Get(0).GetNumberAsDouble(), a.Get(1).GetNumberAsDouble()};
    };
    const auto off = numbers("offset", 2, {0, 0}), sc = numbers("scale", 2, {1, 1});
    const double r = numbers("rotation", 1, {0, 0})[0], c = std::cos(r), sn = std::sin(r);
    for (double x : {off[0], off[1], sc[0], sc[1], r})
      if (!std::isfinite(x)) fail(where + ": KHR_texture_transform is not finite");
    if (v.Has("texCoord")) {
      if (!v.Get("texCoord").IsInt()) fail(where + ": KHR_texture_transform.texCoord must be an integer");
      texCoord = v.Get("texCoord").GetNumberAsInt();
    }
    // glTF: g' = A g + b with A = R S, R = [[c, -s], [s, c]] (the extension's column-major
    // mat3(c, s, 0, -s, c, 0, ...)), b = offset. The scene's uv is (g.x, 1 - g.y); so
    // uv' = F(A F(uv) + b), F(u, v) = (u, 1 - v).
    const double a00 = c * sc[0], a01 = -sn * sc[1], a10 = sn * sc[0], a11 = c * sc[1];
    m.hasUvTransform = true;
    m.uvTransform[0] = float(a00), m.uvTransform[1] = float(-a01), m.uvTransform[2] = float(a01 + off[0]);
    m.uvTransform[3] = float(-a10), m.uvTransform[4] = float(a11), m.uvTransform[5] = float(1 - a11 - off[1]);
  }

  int texture(int ti, const std::string& where) {
    if (size_t(ti) >= model_.textures.size()) fail(where + ": texture " + std::to_string(ti) + " out of range");
    int src = model_.textures[size_t(ti)].source;
    if (src < 0 || size_t(src) >= model_.images.size())
      fail(where + ": texture " + std::to_string(ti) + " has no image (source " + std::to_string(src) + ")");
    auto found = textureMap_.find(src);
    if (found != textureMap_.end()) return found->second;
    // Decoded here, for the textures the renderer reads only (the loader kept the bytes).
    tinygltf::Image img = model_.images[size_t(src)];
    std::string iw = "image " + std::to_string(src) +
                     (img.uri.empty() || img.uri.rfind("data:", 0) == 0 ? "" : " ('" + img.uri + "')");
    auto enc = encoded_.find(src);
    std::string err, wrn;
    if (enc == encoded_.end() || enc->second.empty() ||
        !tinygltf::LoadImageData(&img, src, &err, &wrn, 0, 0, enc->second.data(), int(enc->second.size()), nullptr)) {
      while (!err.empty() && (err.back() == '\n' || err.back() == ' ' || err.back() == '.')) err.pop_back();
      fail(iw + ": image cannot be decoded (missing or unsupported file" + (err.empty() ? "" : ": " + err) + ")");
    }
    if (img.width <= 0 || img.height <= 0 || img.image.empty())
      fail(iw + ": image was not decoded (missing or unsupported file)");
    int bytes = img.bits == 16 ? 2 : (img.bits == 8 || img.bits <= 0 ? 1 : 0);
    if (bytes == 0 || img.component < 1 || img.component > 4) fail(iw + ": unsupported pixel format");
    size_t n = size_t(img.width) * size_t(img.height);
    if (img.image.size() < n * size_t(img.component) * size_t(bytes)) fail(iw + ": pixel data is truncated");
    Texture t;
    t.source = path_ + " " + iw;
    t.width = img.width;
    t.height = img.height;
    t.texels.resize(n);
    float lut[256];
    for (int i = 0; i < 256; ++i) lut[i] = srgbToLinear(float(i) / 255.0f);
    for (size_t i = 0; i < n; ++i) {
      float c[3];
      for (int k = 0; k < 3; ++k) {
        int ch = img.component >= 3 ? k : 0;  // grey (+alpha) replicates the first channel
        size_t o = (i * size_t(img.component) + size_t(ch)) * size_t(bytes);
        if (bytes == 1) {
          c[k] = lut[img.image[o]];
        } else {
          uint16_t x;
          std::memcpy(&x, &img.image[o], 2);
          c[k] = srgbToLinear(float(x) / 65535.0f);
        }
      }
      t.texels[i] = {c[0], c[1], c[2]};
    }
    int idx = int(scene_.textures.size());
    scene_.textures.push_back(std::move(t));
    textureMap_[src] = idx;
    return idx;
  }

  void addMesh(int mi, const Mat4& world, const std::string& nodeWhere) {
    if (size_t(mi) >= model_.meshes.size()) fail(nodeWhere + ": mesh " + std::to_string(mi) + " out of range");
    const tinygltf::Mesh& mesh = model_.meshes[size_t(mi)];
    meshLocal_.clear();
    const size_t meshStart = scene_.positions.size();
    bool flip = world.det3() < 0;
    for (size_t pi = 0; pi < mesh.primitives.size(); ++pi) {
      const tinygltf::Primitive& prim = mesh.primitives[pi];
      std::string where = "mesh " + std::to_string(mi) + (mesh.name.empty() ? "" : " ('" + mesh.name + "')") +
                          " primitive " + std::to_string(pi);
      int mode = prim.mode < 0 ? TINYGLTF_MODE_TRIANGLES : prim.mode;
      if (mode != TINYGLTF_MODE_TRIANGLES) {
        warn(path_ + ": " + where + ": mode " + std::to_string(mode) + " is not triangles; skipped");
        continue;
      }
      auto pos = prim.attributes.find("POSITION");
      if (pos == prim.attributes.end()) fail(where + ": no POSITION attribute");
      View pv = accessor(pos->second, TINYGLTF_TYPE_VEC3, where);
      // KHR_mesh_quantization: integer and normalized POSITION and TEXCOORD components.
      const bool quantized = uses("KHR_mesh_quantization");
      if (pv.componentType != TINYGLTF_COMPONENT_TYPE_FLOAT && !quantized)
        fail(where + ": POSITION must be float (integer positions need KHR_mesh_quantization)");
      uint32_t mat = material(prim.material, where);
      const int set = texCoordOf_.count(mat) ? texCoordOf_[mat] : 0;  // the texture's TEXCOORD set
      const std::string uvName = "TEXCOORD_" + std::to_string(set);
      View tv;
      bool hasUv = false;
      auto tc = prim.attributes.find(uvName);
      if (tc == prim.attributes.end() && set != 0)
        warn(path_ + ": " + where + ": no " + uvName + " for its material's texture; the texture is not applied");
      if (tc != prim.attributes.end()) {
        tv = accessor(tc->second, TINYGLTF_TYPE_VEC2, where);
        if (tv.componentType != TINYGLTF_COMPONENT_TYPE_FLOAT && !quantized)
          fail(where + ": " + uvName + " must be float (integer coordinates need KHR_mesh_quantization)");
        if (tv.count != pv.count) fail(where + ": " + uvName + " count differs from POSITION count");
        hasUv = true;
        if (!anyUv_) {
          scene_.uvs.assign(scene_.positions.size(), Vec2{});
          anyUv_ = true;
        }
      }
      size_t base = scene_.positions.size();
      for (size_t i = 0; i < pv.count; ++i) {
        double p[3] = {component(pv, i, 0), component(pv, i, 1), component(pv, i, 2)};
        if (!std::isfinite(p[0]) || !std::isfinite(p[1]) || !std::isfinite(p[2]))
          fail(where + ": POSITION accessor " + std::to_string(pos->second) + " element " + std::to_string(i) +
               " is not finite");
        scene_.positions.push_back(world.point(p));
        meshLocal_.push_back({float(p[0]), float(p[1]), float(p[2])});
        if (anyUv_) {
          Vec2 uv{};
          if (hasUv) {
            uv.x = float(component(tv, i, 0));
            uv.y = 1.0f - float(component(tv, i, 1));  // glTF v runs downwards
            if (!std::isfinite(uv.x) || !std::isfinite(uv.y))
              fail(where + ": " + uvName + " element " + std::to_string(i) + " is not finite");
          }
          scene_.uvs.push_back(uv);
        }
      }
      size_t nIdx = pv.count;
      View iv;
      bool indexed = prim.indices >= 0;
      if (indexed) {
        iv = accessor(prim.indices, TINYGLTF_TYPE_SCALAR, where);
        if (iv.componentType == TINYGLTF_COMPONENT_TYPE_FLOAT || iv.componentType == TINYGLTF_COMPONENT_TYPE_DOUBLE)
          fail(where + ": indices accessor " + std::to_string(prim.indices) + " is not an integer type");
        nIdx = iv.count;
      }
      if (nIdx % 3 != 0)
        warn(path_ + ": " + where + ": " + std::to_string(nIdx) +
             " indices is not a multiple of 3; the rest is ignored");
      const size_t firstTriangle = scene_.triangles.size();
      for (size_t t = 0; t + 3 <= nIdx; t += 3) {
        Triangle tri;
        for (int k = 0; k < 3; ++k) {
          uint64_t ix = indexed ? index(iv, t + size_t(k)) : t + size_t(k);
          if (ix >= pv.count)
            fail(where + ": indices accessor " + std::to_string(prim.indices) + " element " +
                 std::to_string(t + size_t(k)) + " = " +
                 (ix == UINT64_MAX ? std::string("negative") : std::to_string(ix)) + " is out of range (" +
                 std::to_string(pv.count) + " vertices)");
          tri.v[k] = uint32_t(base + ix);
        }
        if (flip) std::swap(tri.v[1], tri.v[2]);
        tri.material = mat;
        scene_.triangles.push_back(tri);
      }
      if (emissionTexture_.count(mat)) cutEmissive(prim, where, mat, firstTriangle, meshStart, base, pv.count);
    }
  }

  std::string path_;
  const tinygltf::Model& model_;
  Scene scene_;
  bool anyUv_ = false;
  int defaultMaterial_ = -1;
  std::map<int, uint32_t> materialMap_;
  std::map<int, int> textureMap_;
  int bestCamera_ = -1;
  Camera camera_;
  const std::map<int, std::vector<unsigned char>>& encoded_;                // images' encoded bytes
  std::map<uint32_t, int> texCoordOf_;                                      // scene material -> its TEXCOORD set
  std::map<uint32_t, EmissionTexture> emissionTexture_;                     // scene material -> its emissive texture
  std::map<std::tuple<uint32_t, float, float, float>, uint32_t> variants_;  // (material, emission) -> material
  size_t emissivePieces_ = 0;
  std::map<int, Track> tracks_;  // animated nodes
  std::vector<Vec3> meshLocal_;  // the last addMesh's vertices in the mesh's own space
};

/// tinygltf's image loader behind a range check. tinygltf 2.7 hands the loader an image's
/// buffer view without checking that the view ends inside its buffer (a fuzzed GLB made
/// stb_image read past the buffer). The view and buffer indices are checked by tinygltf before
/// the call; images from URIs (bufferView -1) come from tinygltf's own decoded bytes. `user`:
/// the model being loaded. The image is then decoded by tinygltf's own loader with its
/// default options (user data null).
/// What the image loader keeps: the model (for its range check) and each image's encoded bytes,
/// decoded only when a material the renderer reads uses the image (GltfReader::texture).
struct EncodedImages {
  const tinygltf::Model* model;
  std::map<int, std::vector<unsigned char>> bytes;
};

bool loadImageInRange(tinygltf::Image* image, const int index, std::string* err, std::string* warn, int width,
                      int height, const unsigned char* bytes, int size, void* user) {
  (void)warn, (void)width, (void)height;
  auto& images = *static_cast<EncodedImages*>(user);
  const auto& model = *images.model;
  if (image->bufferView >= 0) {
    const tinygltf::BufferView& view = model.bufferViews[size_t(image->bufferView)];
    const size_t have = model.buffers[size_t(view.buffer)].data.size();
    if (view.byteOffset > have || view.byteLength > have - view.byteOffset || size < 0) {
      if (err)
        *err += "image " + std::to_string(index) + ": buffer view " + std::to_string(image->bufferView) + " (bytes " +
                std::to_string(view.byteOffset) + " + " + std::to_string(view.byteLength) +
                ") runs past its buffer of " + std::to_string(have) + " bytes";
      return false;
    }
  }
  images.bytes[index].assign(bytes, bytes + std::max(size, 0));
  return true;
}

}  // namespace

Scene loadGltf(const std::string& path) {
  if (!fs::exists(path)) throw InputError(path + ": no such file");
  if (fs::is_directory(path)) throw InputError(path + ": is a directory, not a glTF file");
  char magic[4] = {0, 0, 0, 0};
  {
    std::ifstream in(path, std::ios::binary);
    if (!in) throw InputError(path + ": cannot open file");
    in.read(magic, 4);
  }
  bool binary = std::memcmp(magic, "glTF", 4) == 0;
  std::string ext = fs::path(path).extension().string();
  for (char& c : ext) c = char(std::tolower(c));
  if (ext == ".glb" && !binary) throw InputError(path + ": not a binary glTF file (no 'glTF' magic)");
  tinygltf::TinyGLTF loader;
  tinygltf::Model model;
  EncodedImages images{&model, {}};
  loader.SetImageLoader(loadImageInRange, &images);
  std::string err, wrn;
  bool ok = false;
  try {
    // Compressed geometry is decoded first, into a GLB in memory (scene/gltf_decompress.h).
    if (const auto decoded = decodeCompressedGltf(path, binary))
      ok = loader.LoadBinaryFromMemory(&model, &err, &wrn, decoded->data(), unsigned(decoded->size()),
                                       fs::path(path).parent_path().string());
    else
      ok = binary ? loader.LoadBinaryFromFile(&model, &err, &wrn, path)
                  : loader.LoadASCIIFromFile(&model, &err, &wrn, path);
  } catch (const InputError&) {  // the decoder's own message
    throw;
  } catch (const std::exception& e) {  // e.g. a vector's at() on an index tinygltf did not check
    throw InputError(path + ": tinygltf failed on the file (" + e.what() + ")");
  }
  auto trimmed = [](std::string s) {
    while (!s.empty() && (s.back() == '\n' || s.back() == '\r' || s.back() == ' ')) s.pop_back();
    return s;
  };
  if (!ok || !err.empty())
    throw InputError(path + ": " + (err.empty() ? std::string("tinygltf failed to load the file") : trimmed(err)));
  if (!wrn.empty()) warn(path + ": " + trimmed(wrn));
  GltfReader reader(path, model, images.bytes);
  return reader.read();
}

}  // namespace restir
