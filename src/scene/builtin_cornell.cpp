// Cornell box: a 2x2x2 room open towards the camera, red left wall, green right wall,
// two blocks, and one one-sided ceiling emitter facing down.
// Keys: scene.emission (radiance scale, default 1), scene.seed (unused geometry seed, recorded).
#include "scene/builtin.h"
#include "scene/mesh_builder.h"

namespace restir {

Scene makeCornell(Params& p) {
  float emissionScale = float(p.getFloat("emission", 1.0, 0.0, 1e12));
  p.getInt("seed", 0);
  Scene s;
  uint32_t white = addMaterial(s, "white", {0.73f, 0.73f, 0.73f});
  uint32_t red = addMaterial(s, "red", {0.63f, 0.065f, 0.05f});
  uint32_t green = addMaterial(s, "green", {0.14f, 0.45f, 0.091f});
  uint32_t light = addMaterial(s, "light", {0.78f, 0.78f, 0.78f}, Vec3(17.0f, 12.0f, 4.0f) * emissionScale);

  addQuad(s, {-1, -1, 1}, {1, -1, 1}, {1, -1, -1}, {-1, -1, -1}, white);  // floor, +y
  addQuad(s, {-1, 1, -1}, {1, 1, -1}, {1, 1, 1}, {-1, 1, 1}, white);      // ceiling, -y
  addQuad(s, {-1, -1, -1}, {1, -1, -1}, {1, 1, -1}, {-1, 1, -1}, white);  // back, +z
  addQuad(s, {-1, -1, 1}, {-1, -1, -1}, {-1, 1, -1}, {-1, 1, 1}, red);    // left, +x
  addQuad(s, {1, -1, -1}, {1, -1, 1}, {1, 1, 1}, {1, 1, -1}, green);      // right, -x
  addQuad(s, {-0.25f, 0.98f, -0.2f}, {0.25f, 0.98f, -0.2f}, {0.25f, 0.98f, 0.2f}, {-0.25f, 0.98f, 0.2f}, light);

  Scene block;
  addBox(block, Box{{-0.3f, -1.0f, -0.3f}, {0.3f, -0.4f, 0.3f}}, white, false);
  appendTransformed(s, block, Affine::translate({0.35f, 0, 0.3f}) * Affine::rotate({0, 1, 0}, -17));
  Scene tall;
  addBox(tall, Box{{-0.3f, -1.0f, -0.3f}, {0.3f, 0.2f, 0.3f}}, white, false);
  appendTransformed(s, tall, Affine::translate({-0.35f, 0, -0.35f}) * Affine::rotate({0, 1, 0}, 20));

  s.camera.position = {0, 0, 3.9f};
  s.camera.target = {0, 0, 0};
  s.camera.up = {0, 1, 0};
  s.camera.fovYDeg = 39.3f;
  s.camera.width = 256;
  s.camera.height = 256;
  return s;
}

}  // namespace restir
