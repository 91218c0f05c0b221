#include "renderer/core/camera.h"

#include <cmath>

#include <glm/gtc/matrix_transform.hpp>

namespace lensroom {

glm::dmat4 Camera::viewFromWorld() const {
  return glm::lookAtRH(eye, target, up);
}
glm::dmat4 Camera::worldFromView() const {
  return glm::inverse(viewFromWorld());
}
glm::dvec3 Camera::forward() const {
  return glm::normalize(target - eye);
}

Ray pixelRay(const Camera& c, int width, int height, double x, double y) {
  const double u = 2.0 * (x + 0.5) / width - 1.0;
  const double v = 1.0 - 2.0 * (y + 0.5) / height;
  const double aspect = static_cast<double>(width) / height;
  const glm::dmat4 wv = c.worldFromView();
  if (c.projection == Projection::Perspective) {
    const double th = std::tan(glm::radians(c.fovYDegrees) * 0.5);
    const glm::dvec3 dv(u * th * aspect, v * th, -1.0);
    return {c.eye, glm::normalize(transformVector(wv, dv))};
  }
  const double hh = c.orthoHeightMm * 0.5;
  return {transformPoint(wv, glm::dvec3(u * hh * aspect, v * hh, 0.0)), c.forward()};
}

}  // namespace lensroom
