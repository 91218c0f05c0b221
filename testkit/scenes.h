#pragma once
// Small in-memory scenes for the renderer tests and benchmarks: volumes, transfer functions and
// one user.
#include <cmath>
#include <cstdint>
#include <memory>
#include <string>

#include "renderer/core/phantoms.h"
#include "renderer/core/reference_renderer.h"
#include "renderer/core/scene.h"

namespace lensroom::test {

// A volume of 1 mm voxels centred on the origin, filled by f(i, j, k).
template <typename F>
Volume gridVolume(glm::ivec3 dims, F f) {
  return phantoms::fromFunction(dims, f);
}

// The n^3 gridVolume.
template <typename F>
Volume makeVolume(int n, F f) {
  return gridVolume(glm::ivec3(n), f);
}

inline Dataset makeDataset(const std::string& id, Volume v) {
  Dataset d;
  d.id = id;
  d.phantom = "in-memory";
  d.frames.push_back(std::make_shared<const Volume>(std::move(v)));
  return d;
}

// Constant colour and opacity for every value.
inline TransferFunction constantTf(glm::dvec3 rgb, double alpha) {
  TransferFunction tf;
  tf.colour = {{0.0, rgb}};
  tf.opacity = {{0.0, alpha}};
  return tf;
}

// Colour rgb, opacity alpha * value (value clamped to [0, 1] by the end points).
inline TransferFunction rampTf(glm::dvec3 rgb, double alpha) {
  TransferFunction tf;
  tf.colour = {{0.0, rgb}};
  tf.opacity = {{0.0, 0.0}, {1.0, alpha}};
  return tf;
}

// An orthographic camera looking along +y onto the origin (x right, z up), `height` mm high.
inline Camera orthoCamera(double height) {
  Camera c;
  c.projection = Projection::Orthographic;
  c.eye = {0.0, -200.0, 0.0};
  c.target = {0.0, 0.0, 0.0};
  c.up = {0.0, 0.0, 1.0};
  c.orthoHeightMm = height;
  return c;
}

inline Assignment assignment(const std::string& dataset, const std::string& tf, Mode mode) {
  Assignment a;
  a.dataset = dataset;
  a.transferFunction = tf;
  a.mode = mode;
  a.shading = false;
  a.subvolumeFromHistory = false;
  return a;
}

// One user with every region hidden and the lens off; tests switch on what they need.
inline Scene emptyScene(int size, const Camera& camera) {
  Scene s;
  User u;
  u.camera = camera;
  u.viewport = {size, size};
  u.lens.enabled = false;
  u.lensHistory.enabled = false;
  for (auto& a : u.regions.assignment) a.mode = Mode::Hidden;
  s.users.push_back(u);
  return s;
}

inline RenderSettings exactSettings(double step) {
  RenderSettings r;
  r.step = step;
  r.earlyTermination = 2.0;  // never: the analytic answers integrate the whole ray
  r.shading = false;
  return r;
}

}  // namespace lensroom::test
