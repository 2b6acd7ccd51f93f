// Helpers that append simple shapes to a Scene (used by the built-in scenes and tests).
#pragma once
#include "scene/scene.h"

namespace restir {

/// Adds a material and returns its index.
uint32_t addMaterial(Scene& s, const std::string& name, Vec3 albedo, Vec3 emission = Vec3(0.0f), bool twoSided = false);
/// Quad p0,p1,p2,p3 (counter-clockwise seen from the front) as two triangles.
void addQuad(Scene& s, Vec3 p0, Vec3 p1, Vec3 p2, Vec3 p3, uint32_t material);
/// Axis-aligned box with outward-facing sides (no bottom when `bottom` is false).
void addBox(Scene& s, const Box& b, uint32_t material, bool bottom = true);
/// Single triangle.
void addTriangle(Scene& s, Vec3 p0, Vec3 p1, Vec3 p2, uint32_t material);
/// Appends `mesh` transformed by `xf` (winding flipped when the transform mirrors).
void appendTransformed(Scene& s, const Scene& mesh, const Affine& xf);

}  // namespace restir
