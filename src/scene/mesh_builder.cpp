#include "scene/mesh_builder.h"

namespace restir {

uint32_t addMaterial(Scene& s, const std::string& name, Vec3 albedo, Vec3 emission, bool twoSided) {
  Material m;
  m.name = name;
  m.albedo = albedo;
  m.emission = emission;
  m.twoSided = twoSided;
  s.materials.push_back(m);
  return uint32_t(s.materials.size() - 1);
}

void addTriangle(Scene& s, Vec3 p0, Vec3 p1, Vec3 p2, uint32_t material) {
  uint32_t b = uint32_t(s.positions.size());
  s.positions.insert(s.positions.end(), {p0, p1, p2});
  if (!s.uvs.empty()) s.uvs.insert(s.uvs.end(), {Vec2{0, 0}, Vec2{1, 0}, Vec2{0, 1}});
  s.triangles.push_back({{b, b + 1, b + 2}, material});
}

void addQuad(Scene& s, Vec3 p0, Vec3 p1, Vec3 p2, Vec3 p3, uint32_t material) {
  uint32_t b = uint32_t(s.positions.size());
  s.positions.insert(s.positions.end(), {p0, p1, p2, p3});
  if (!s.uvs.empty()) s.uvs.insert(s.uvs.end(), {Vec2{0, 0}, Vec2{1, 0}, Vec2{1, 1}, Vec2{0, 1}});
  s.triangles.push_back({{b, b + 1, b + 2}, material});
  s.triangles.push_back({{b, b + 2, b + 3}, material});
}

void addBox(Scene& s, const Box& bx, uint32_t m, bool bottom) {
  Vec3 l = bx.lo, h = bx.hi;
  addQuad(s, {l.x, l.y, h.z}, {h.x, l.y, h.z}, {h.x, h.y, h.z}, {l.x, h.y, h.z}, m);              // +z
  addQuad(s, {h.x, l.y, l.z}, {l.x, l.y, l.z}, {l.x, h.y, l.z}, {h.x, h.y, l.z}, m);              // -z
  addQuad(s, {h.x, l.y, h.z}, {h.x, l.y, l.z}, {h.x, h.y, l.z}, {h.x, h.y, h.z}, m);              // +x
  addQuad(s, {l.x, l.y, l.z}, {l.x, l.y, h.z}, {l.x, h.y, h.z}, {l.x, h.y, l.z}, m);              // -x
  addQuad(s, {l.x, h.y, h.z}, {h.x, h.y, h.z}, {h.x, h.y, l.z}, {l.x, h.y, l.z}, m);              // +y
  if (bottom) addQuad(s, {l.x, l.y, l.z}, {h.x, l.y, l.z}, {h.x, l.y, h.z}, {l.x, l.y, h.z}, m);  // -y
}

void appendTransformed(Scene& s, const Scene& mesh, const Affine& xf) {
  Scene t = mesh;
  for (Vec3& p : t.positions) p = xf.point(p);
  for (Animation& a : t.animations) a.parent = xf * a.parent;  // the animated vertices move with the entry
  if (xf.determinant() < 0)
    for (Triangle& tri : t.triangles) std::swap(tri.v[1], tri.v[2]);
  s.append(t);
}

}  // namespace restir
