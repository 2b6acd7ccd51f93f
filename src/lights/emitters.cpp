#include "lights/emitters.h"

#include "core/error.h"
#include "scene/scene.h"

namespace restir {

EmitterSet::EmitterSet(const Scene& s) {
  ofTriangle.assign(s.triangles.size(), -1);
  for (size_t i = 0; i < s.triangles.size(); ++i) {
    const Triangle& t = s.triangles[i];
    const Material& m = s.materials[t.material];
    if (!m.emissive()) continue;
    Emitter e;
    e.p0 = s.positions[t.v[0]];
    e.e1 = s.positions[t.v[1]] - e.p0;
    e.e2 = s.positions[t.v[2]] - e.p0;
    Vec3 c = cross(e.e1, e.e2);
    float area = 0.5f * length(c);
    if (!(area > 0) || !std::isfinite(area)) {
      ++skippedZeroArea;
      continue;
    }
    e.n = c / (2.0f * area);
    e.Le = m.emission;
    e.setArea(area, m.twoSided);
    ofTriangle[i] = int32_t(emitters.size());
    emitters.push_back(e);
  }
  if (skippedZeroArea > 0)
    warn(s.source + ": skipped " + std::to_string(skippedZeroArea) + " zero-area emissive triangle(s)");
  if (emitters.empty()) warn(s.source + ": the scene has no emitters; the image will be black");
}

EmitterSelector::EmitterSelector(const EmitterSet& set, Kind kind) : kind_(kind), n_(uint32_t(set.size())) {
  if (kind == Kind::Power && n_ > 0) {
    std::vector<double> w(n_);
    for (uint32_t i = 0; i < n_; ++i) w[i] = set.emitters[i].power();
    alias_ = AliasTable(w);
  }
}

EmitterSelector::Kind EmitterSelector::parse(const std::string& name) {
  if (name == "uniform") return Kind::Uniform;
  if (name == "power") return Kind::Power;
  throw InputError("unknown emitter selection '" + name + "' (expected uniform or power)");
}

}  // namespace restir
