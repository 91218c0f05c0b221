#pragma once
// Sculpt stress cases shared by tests/gl/sculpt_gltest.cpp and bench/sculpt.cpp
// (docs/sculpting.md): a head phantom, a deterministic list of n saved poses that is hostile to a
// union at every count (overlapping, nested, coincident, touching, faces on pixel centres, a
// lattice whose rays cross more than MAX_UNION pieces), three views (outside, orthographic along
// lens faces, the camera inside the carved region), and the mask scene whose pixels measure the
// union along each ray.
//
// Mask scene: context hidden, no lens, the sculpt region in volume mode with a constant transfer
// function (white, opacity kMaskOpacity per mm, unshaded, no early termination). Each piece's
// samples multiply to exactly (1 - a)^(length / 1 mm) (renderer.h: opacity correction), so a pixel
// is 255 (1 - (1 - a)^L) with L the length of the ray inside (union of saved solids) ∩ head box, in
// both renderers and independent of the step: any misclassified stretch of a ray shows.
#include <algorithm>
#include <cmath>
#include <memory>
#include <optional>
#include <vector>

#include "renderer/core/phantoms.h"
#include "renderer/core/renderer.h"
#include "renderer/core/scene.h"

namespace lensroom::sculpt_cases {

inline constexpr double kHeadHalfMm = 32.0;    // the 64^3 phantom at 1 mm: box +-32 mm
inline constexpr double kMaskOpacity = 0.025;  // per mm: L = 60 mm shows as 200 of 255

inline Assignment assign(const std::string& dataset, const std::string& tf,
                         Mode mode = Mode::Volume) {
  Assignment a;
  a.dataset = dataset;
  a.transferFunction = tf;
  a.mode = mode;
  a.subvolumeFromHistory = false;
  return a;
}

// The carving scene: Shepp-Logan head as context, a cylinder lens with another TF, the sculpt
// region hidden (material carved away), image size x size.
inline Scene headScene(int size) {
  Scene s;
  Dataset d;
  d.id = "head";
  d.frames.push_back(std::make_shared<const Volume>(phantoms::sheppLogan(64)));
  s.datasets.push_back(d);
  TransferFunction ctx;
  ctx.colour = {{0.0, {0.9, 0.7, 0.6}}, {1.0, {1.0, 1.0, 1.0}}};
  ctx.opacity = {{0.05, 0.0}, {0.25, 0.08}, {1.0, 0.3}};
  TransferFunction foc;
  foc.colour = {{0.0, {0.2, 0.4, 1.0}}, {0.4, {1.0, 0.3, 0.2}}};
  foc.opacity = {{0.15, 0.0}, {0.3, 0.5}};
  TransferFunction mask;
  mask.colour = {{0.0, {1.0, 1.0, 1.0}}};
  mask.opacity = {{0.0, kMaskOpacity}};
  s.transferFunctions["ctx"] = ctx;
  s.transferFunctions["foc"] = foc;
  s.transferFunctions["mask"] = mask;
  s.opacityReferenceMm = 1.0;
  User u;
  u.id = "main";
  u.viewport = {size, size};
  u.lens.solid.shape = SolidShape::Cylinder;
  u.lens.solid.size = {24.0, 24.0, 40.0};
  u.lens.solid.pose.position = {14.0, -10.0, 10.0};
  u.lens.solid.pose.orientation = quaternionLookAlong(glm::dvec3(0, 1, 0), glm::dvec3(0, 0, 1));
  u.regions[Region::Context] = assign("head", "ctx");
  u.regions[Region::Focus] = assign("head", "foc");
  u.regions[Region::Trace] = assign("head", "foc");
  u.regions[Region::Sculpt] = assign("head", "foc", Mode::Hidden);
  u.lensHistory.enabled = false;
  s.users.push_back(u);
  return s;
}

enum class View { Outside, Grazing, Inside };
inline const char* viewName(View v) {
  return v == View::Outside ? "outside" : v == View::Grazing ? "grazing" : "inside";
}

// Orthographic view along +y over [-kHeadHalfMm, kHeadHalfMm]^2 (x right, z up): pixel column i
// has its ray at x = -32 + (i + 0.5) 64 / size, row j at z = 32 - (j + 0.5) 64 / size.
inline double grazingColumnX(int size, int i) {
  return -kHeadHalfMm + (i + 0.5) * 2.0 * kHeadHalfMm / size;
}
inline double grazingRowZ(int size, int j) {
  return kHeadHalfMm - (j + 0.5) * 2.0 * kHeadHalfMm / size;
}

inline void setView(Scene& s, View v) {
  Camera& c = s.users[0].camera;
  c = Camera{};
  c.up = {0.0, 0.0, 1.0};
  switch (v) {
    case View::Outside:
      c.eye = {60.0, -150.0, 70.0};
      c.target = {0.0, 0.0, 0.0};
      c.fovYDegrees = 30.0;
      break;
    case View::Grazing:
      c.projection = Projection::Orthographic;
      c.orthoHeightMm = 2.0 * kHeadHalfMm;
      c.eye = {0.0, -200.0, 0.0};
      c.target = {0.0, 0.0, 0.0};
      break;
    case View::Inside:
      // Inside the first saved pose (the big box), looking across the head.
      c.eye = {-12.0, -6.0, 3.0};
      c.target = {20.0, 14.0, -4.0};
      c.fovYDegrees = 80.0;
      break;
  }
}

// n saved poses (n >= 1), deterministic. The first ones are the named hostile cases, then a
// lattice filling the head (small solids with gaps between them, so a ray crosses many disjoint
// pieces: up to about cbrt(n) along an axis and more on a diagonal), where every 10th entry repeats
// the previous one (coincident) and every 10th + 1 sits against it (touching). Shapes keep equal
// radii (cube, ball, round cylinder) so that offsetSolid() grows and shrinks them exactly.
// `size` is the image size: two boxes put their faces on the rays of grazing-view pixel centres.
inline std::vector<Solid> poses(int n, int size) {
  std::vector<Solid> v;
  auto box = [](glm::dvec3 centre, glm::dvec3 sz) {
    Solid s;
    s.shape = SolidShape::Box;
    s.size = sz;
    s.pose.position = centre;
    return s;
  };
  Solid big = box({-8.0, 0.0, 0.0}, glm::dvec3(20.0));  // holds the Inside camera
  v.push_back(big);
  Solid nested = big;
  nested.shape = SolidShape::Sphere;
  nested.size = glm::dvec3(10.0);
  v.push_back(nested);
  v.push_back(big);  // coincident: the same pose saved twice
  // Touching: shares the face x = 2 with `big`.
  v.push_back(box({12.0, 0.0, 0.0}, glm::dvec3(20.0)));
  // Grazing: two boxes touching on the plane x = X of a grazing-view pixel column, their top faces
  // on the plane z = Z of a pixel row: rays run inside both face planes.
  const double gx = grazingColumnX(size, size / 2 + size / 8), gz = grazingRowZ(size, size / 8);
  v.push_back(box({gx - 5.0, 0.0, gz - 6.0}, {10.0, 30.0, 12.0}));
  v.push_back(box({gx + 4.0, 5.0, gz - 6.0}, {8.0, 20.0, 12.0}));
  Solid cyl;
  cyl.shape = SolidShape::Cylinder;
  cyl.size = {8.0, 8.0, 30.0};
  cyl.pose.position = {10.0, 0.0, 12.0};
  v.push_back(cyl);
  // Overlapping, tilted.
  Solid tilted = box({-14.0, 8.0, -14.0}, {14.0, 9.0, 12.0});
  tilted.pose.orientation = glm::normalize(glm::dquat(0.9, 0.3, -0.2, 0.25));
  v.push_back(tilted);
  if (static_cast<int>(v.size()) >= n) {
    v.resize(static_cast<std::size_t>(n));
    return v;
  }
  // The lattice over [-30, 30]^3: k^3 >= the remaining count, cells filled in order.
  const int m = n - static_cast<int>(v.size());
  int k = 1;
  while (k * k * k < m) ++k;
  const double pitch = 60.0 / k, half = 0.5 * pitch;
  for (int i = 0; i < m; ++i) {
    Solid s;
    if (i % 10 == 0 && i > 0) {
      s = v.back();  // coincident with the previous one
    } else if (i % 10 == 1 && i > 1) {
      // Touching the previous one: moved by its width along its own x axis (a face shared by
      // boxes, a point by balls, a line by cylinders).
      s = v.back();
      s.pose.position += s.pose.orientation * glm::dvec3(s.size.x, 0.0, 0.0);
    } else {
      const int cell = i;
      const int cx = cell % k, cy = (cell / k) % k, cz = cell / (k * k);
      s.shape = static_cast<SolidShape>(i % 3);
      const double d = half * (0.8 + 0.1 * (i % 3));  // 0.4 .. 0.5 of the pitch: gaps remain
      s.size = s.shape == SolidShape::Cylinder ? glm::dvec3(d, d, 1.5 * d) : glm::dvec3(d);
      s.pose.position = {-30.0 + half + cx * pitch, -30.0 + half + cy * pitch,
                         -30.0 + half + cz * pitch};
      s.pose.orientation =
          glm::normalize(glm::dquat(1.0, 0.15 * (i % 7), 0.1 * (i % 3), 0.05 * (i % 5)));
    }
    v.push_back(s);
  }
  return v;
}

// The solid grown (delta > 0) or shrunk (delta < 0) by |delta| mm: for a cube, a ball and a round
// cylinder, exactly the points within delta of it, or those deeper than -delta inside it. Empty
// (nullopt) when shrunk away.
inline std::optional<Solid> offsetSolid(const Solid& s, double delta) {
  Solid o = s;
  o.size += 2.0 * delta;
  if (!(o.size.x > 0.0 && o.size.y > 0.0 && o.size.z > 0.0)) return std::nullopt;
  return o;
}
inline std::vector<Solid> offsetSolids(const std::vector<Solid>& v, double delta) {
  std::vector<Solid> out;
  for (const Solid& s : v) {
    if (auto o = offsetSolid(s, delta)) out.push_back(*o);
  }
  return out;
}

// The mask scene of `s` (see the top of this file).
inline Scene maskScene(Scene s) {
  User& u = s.users[0];
  u.lens.enabled = false;
  u.regions[Region::Context].mode = Mode::Hidden;
  u.regions[Region::Sculpt] = assign("head", "mask");
  u.regions[Region::Sculpt].shading = false;
  return s;
}
inline RenderSettings maskSettings() {
  RenderSettings r;
  r.step = 1.0;
  r.shading = false;
  r.earlyTermination = 2.0;  // never: the pixel holds the whole length
  return r;
}

// Pixels (away from the image border) whose mask value lies outside [min of `lo` over the pixel's
// 3x3 neighbourhood - tol, max of `hi` over it + tol]. With lo = hi = the reference this counts the
// pixels whose ray's union length is wrong beyond a one-pixel edge band (a pixel next to an edge
// may take either side's value); with lo, hi = the reference's union of shrunk and of grown solids
// it counts the pixels outside a stated boundary bound. tol = 2 levels: the 8-bit rounding of both
// images (a length error of 0.3 mm at L = 0, 1 mm at L = 60 mm still shows).
inline int misclassified(const Image& img, const Image& lo, const Image& hi, int tol = 2) {
  int bad = 0;
  for (int y = 1; y + 1 < img.height; ++y) {
    for (int x = 1; x + 1 < img.width; ++x) {
      int mn = 255, mx = 0;
      for (int dy = -1; dy <= 1; ++dy) {
        for (int dx = -1; dx <= 1; ++dx) {
          mn = std::min(mn, static_cast<int>(lo.pixel(x + dx, y + dy)[0]));
          mx = std::max(mx, static_cast<int>(hi.pixel(x + dx, y + dy)[0]));
        }
      }
      const int v = img.pixel(x, y)[0];
      if (v < mn - tol || v > mx + tol) ++bad;
    }
  }
  return bad;
}

}  // namespace lensroom::sculpt_cases
