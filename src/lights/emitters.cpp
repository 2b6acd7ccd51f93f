#include "lights/emitters.h"

#include "core/error.h"
#include "core/params.h"
#include "scene/scene.h"

namespace restir {

namespace {
/// The emitter of emissive triangle t at vertices `positions` (index less `first`); false for
/// zero area.
bool emitterOf(const Scene& s, const Triangle& t, Emitter& e, const Vec3* positions = nullptr, uint32_t first = 0) {
  const Material& m = s.materials[t.material];
  if (!positions) positions = s.positions.data();
  e.p0 = positions[t.v[0] - first];
  e.e1 = positions[t.v[1] - first] - e.p0;
  e.e2 = positions[t.v[2] - first] - e.p0;
  Vec3 c = cross(e.e1, e.e2);
  float area = 0.5f * length(c);
  if (!(area > 0) || !std::isfinite(area)) return false;
  e.n = c / (2.0f * area);
  e.Le = m.emission;
  e.setArea(area, m.twoSided);
  return true;
}
}  // namespace

EmitterSet::EmitterSet(const Scene& s) {
  ofTriangle.assign(s.triangles.size(), -1);
  std::vector<int32_t> animationOfTriangle;
  if (s.animated()) {
    animationOfTriangle.assign(s.triangles.size(), -1);
    for (size_t k = 0; k < s.animations.size(); ++k)
      for (uint32_t t = 0; t < s.animations[k].triangleCount; ++t)
        animationOfTriangle[s.animations[k].firstTriangle + t] = int32_t(k);
  }
  for (size_t i = 0; i < s.triangles.size(); ++i) {
    const Triangle& t = s.triangles[i];
    if (!s.materials[t.material].emissive()) continue;
    Emitter e;
    if (!emitterOf(s, t, e)) {
      if (s.animated() && animationOfTriangle[i] >= 0)
        throw InputError(s.source + ": emissive triangle " + std::to_string(i) + " of the animated " +
                         s.animations[size_t(animationOfTriangle[i])].name + " has zero area");
      ++skippedZeroArea;
      continue;
    }
    ofTriangle[i] = int32_t(emitters.size());
    triangle.push_back(uint32_t(i));
    if (s.animated()) {
      const int32_t k = animationOfTriangle[i];
      animationOf.push_back(k);
      Emitter l = e;
      if (k >= 0) {
        const Animation& a = s.animations[size_t(k)];
        if (!emitterOf(s, t, l, a.local.data(), a.firstVertex))
          throw InputError(s.source + ": emissive triangle " + std::to_string(i) + " of the animated " + a.name +
                           " has zero area in the mesh's own space");
      }
      local.push_back(l);
    }
    emitters.push_back(e);
  }
  for (const Animation& a : s.animations) {
    float lo, hi;
    a.stretchBounds(lo, hi);
    stretchLo.push_back(lo), stretchHi.push_back(hi), animationPose.push_back(a.current);
  }
  if (skippedZeroArea > 0)
    warn(s.source + ": skipped " + std::to_string(skippedZeroArea) + " zero-area emissive triangle(s)");
  if (emitters.empty()) warn(s.source + ": the scene has no emitters; the image will be black");
}

void EmitterSet::refresh(const Scene& s) {
  for (size_t k = 0; k < s.animations.size(); ++k) animationPose[k] = s.animations[k].current;
  for (size_t i = 0; i < animationOf.size(); ++i) {
    if (animationOf[i] < 0) continue;
    if (!emitterOf(s, s.triangles[triangle[i]], emitters[i]))
      throw InputError(s.source + ": emitter " + std::to_string(i) + " of the animated " +
                       s.animations[size_t(animationOf[i])].name + " has zero area in this frame's pose");
  }
}

EmitterSelector::EmitterSelector(const EmitterSet& set, Kind kind) : kind_(kind) {
  if (set.size() > kUnits)
    throw InputError("uniform and power emitter selection take at most 16,777,216 emitters (the scene has " +
                     std::to_string(set.size()) + ")");
  const uint32_t n = uint32_t(set.size());
  if (n > 0) uniform_ = UniformIndex(n);
  if (kind == Kind::Power && n > 0) {
    std::vector<double> w(n);
    for (uint32_t i = 0; i < n; ++i) w[i] = set.emitters[i].power();
    alias_ = AliasTable(w);
  }
}

EmitterSelector::Kind EmitterSelector::parse(const std::string& name) {
  if (name == "uniform") return Kind::Uniform;
  if (name == "power") return Kind::Power;
  throw InputError("unknown emitter selection '" + name + "' (expected uniform or power)");
}

TargetChannels targetChannels(Params& params) {
  return params.getString("target.channels", "luminance", {"luminance", "norm"}) == "norm" ? TargetChannels::Norm
                                                                                           : TargetChannels::Luminance;
}

}  // namespace restir
