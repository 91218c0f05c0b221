#pragma once
// Cameras and the ray for each pixel: the one ray convention every renderer follows.
#include <string>

#include "renderer/core/math.h"

namespace lensroom {

enum class Projection { Perspective, Orthographic };

// A look-at camera. View space is right-handed: x right, y up, the camera looks along -z.
struct Camera {
  Projection projection = Projection::Perspective;
  glm::dvec3 eye{0.0, -400.0, 0.0};
  glm::dvec3 target{0.0};
  glm::dvec3 up{0.0, 0.0, 1.0};
  double fovYDegrees = 30.0;     // perspective: full vertical field of view
  double orthoHeightMm = 250.0;  // orthographic: full height of the view in mm

  glm::dmat4 viewFromWorld() const;
  glm::dmat4 worldFromView() const;
  glm::dvec3 forward() const;  // unit world direction the camera looks along
  bool operator==(const Camera&) const = default;
};

// The ray through pixel (x, y) of a width x height image (x right, y DOWN: row 0 is the top row).
// Pixel centres: u = 2 (x + 0.5) / width - 1, v = 1 - 2 (y + 0.5) / height; aspect = width/height.
// Perspective: origin = eye, direction = normalize(worldFromView * (u tan(fov/2) aspect,
//   v tan(fov/2), -1)). Orthographic: origin = worldFromView * (u h/2 aspect, v h/2, 0),
//   direction = forward(). In both, the ray starts at t = 0 (no near plane beyond the eye:
//   a camera inside a volume sees what is in front of it) and t counts world millimetres.
Ray pixelRay(const Camera& c, int width, int height, double x, double y);

}  // namespace lensroom
