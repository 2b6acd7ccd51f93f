// Rigid and scaled motion of whole meshes over time: keyframes of scale, rotation and
// translation, interpolated linearly (rotations by slerp) or held (step). A mesh's pose at time
// t is  parent * T(t) * R(t) * S(t)  applied to its own vertices (Animation::local).
#pragma once
#include <cstdint>
#include <string>
#include <vector>

#include "core/math.h"

namespace restir {

/// Unit quaternion w + (x, y, z).
struct Quat {
  float w = 1, x = 0, y = 0, z = 0;
  /// Rotation by `deg` degrees about `axis` (not zero), right-handed.
  static Quat axisAngle(Vec3 axis, float deg);
  /// The rotation as a 3 x 3 matrix (translation zero).
  Affine matrix() const;
  /// this * o: o first, then this.
  Quat operator*(const Quat& o) const {
    return {w * o.w - x * o.x - y * o.y - z * o.z, w * o.x + x * o.w + y * o.z - z * o.y,
            w * o.y - x * o.z + y * o.w + z * o.x, w * o.z + x * o.y - y * o.x + z * o.w};
  }
};
/// Spherical linear interpolation along the shorter arc, a at s = 0, b at s = 1.
Quat slerp(Quat a, Quat b, float s);

struct Keyframe {
  float time = 0;  // seconds
  Vec3 scale{1, 1, 1};
  Quat rotation;
  Vec3 translation{0, 0, 0};
};

enum class Interpolation { Linear, Step };

/// The motion of one mesh: vertices [firstVertex, +vertexCount) and triangles [firstTriangle,
/// +triangleCount) of the scene, whose triangles index only those vertices.
struct Animation {
  std::string name;  // for messages, e.g. "meshes[2]"
  uint32_t firstVertex = 0, vertexCount = 0, firstTriangle = 0, triangleCount = 0;
  std::vector<Keyframe> keys;  // times strictly increasing, at least one
  Interpolation interpolation = Interpolation::Linear;
  bool loop = false;        // repeat: time wraps over [first key, last key)
  Affine parent;            // applied after the keyframes' transform (an enclosing entry's)
  std::vector<Vec3> local;  // the mesh's vertices before the animation (vertexCount)
  Affine current;           // the pose at the scene's current time (poseScene)

  /// parent * T * R * S at `time`; before the first key the first pose, after the last the last.
  Affine at(float time) const;
  /// Bounds lo <= sigma <= hi of the singular values of the pose's linear part at every time
  /// (conservative: for culling boxes in the mesh's own space).
  void stretchBounds(float& lo, float& hi) const;
};

/// Throws InputError (naming `where`) for keyframes that are not finite, whose times do not
/// increase, or whose scale is not positive.
void validateKeyframes(const std::vector<Keyframe>& keys, const std::string& where);

struct Scene;
/// Sets every animation's `current` to its pose at `time` and moves its vertices there.
void poseScene(Scene& scene, float time);

/// For generated scenes: animates the triangles with group[t] = k >= 0 by motions[k] about
/// pivots[k] (the animation's parent is a translation to the pivot, its vertices relative to
/// it). Reorders the scene so that each group's triangles and vertices are contiguous (static
/// ones first, in their order); a vertex must not be shared between groups. Poses time 0.
void animateGroups(Scene& scene, const std::vector<int32_t>& group, std::vector<Animation> motions,
                   const std::vector<Vec3>& pivots);

}  // namespace restir
