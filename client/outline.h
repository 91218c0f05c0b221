#pragma once
// The bird's-eye view's lens outlines, drawn by the client over the frame (protocol/README.md:
// the state message carries every lens; the server's bird's-eye frame shows the lenses' insides,
// the client draws whose lens is where). Plain geometry, like the HUD, so that tests can check it
// without a window.
#include <string>
#include <vector>

#include <glm/glm.hpp>
#include <nlohmann/json.hpp>

#include "client/hud.h"

namespace lensroom::client {

// A camera as the state message gives it ("camera": projection, eye, target, up, fov_y_deg,
// ortho_height_mm), with the renderer's pixel convention: view space x right, y up, looking along
// -z; an image of aspect width / height; u = -1 .. 1 left to right, v = 1 .. -1 top to bottom.
struct ViewCamera {
  bool orthographic = false;
  glm::dvec3 eye{0.0, -400.0, 0.0}, target{0.0}, up{0.0, 0.0, 1.0};
  double fovYDeg = 30.0, orthoHeightMm = 250.0;
  static ViewCamera fromJson(const nlohmann::json& camera);
  // The window point (x right, y down) of a world point in an image drawn at `rect`, whose
  // pixels have aspect `aspect` (the frame's width / height); false behind a perspective eye.
  bool project(const glm::dvec3& world, double aspect, const Rect& rect, glm::dvec2* out) const;
};

// One lens as the bird's-eye view shows it: its owner, a colour per owner, the label (name, and
// who controls the lens, and whether it is locked) and the outline as window-space segments.
struct LensOutline {
  std::string owner;
  std::string label;
  Rgba colour{1, 1, 1, 1};
  std::vector<glm::dvec2> segments;  // pairs of end points
  glm::dvec2 anchor{0.0};            // where the label goes: the lens centre, projected
  bool visible = false;              // its centre is in front of the camera
};

// The outlines of every enabled lens in `state` seen through the bird's-eye camera, for a frame of
// aspect `aspect` drawn at `rect`. A box draws its 12 edges, a cylinder its two end circles and
// four lines along its side, a sphere its three principal ellipses.
std::vector<LensOutline> lensOutlines(const nlohmann::json& state, double aspect, const Rect& rect);

// The outlines as triangles: lines `width` pixels wide, each label in its owner's colour.
void appendOutlines(std::vector<HudVertex>& out, const std::vector<LensOutline>& outlines,
                    float width = 2.0f, float textScale = 1.0f);

// The colour of the i-th user of the state's list (a fixed palette, repeating).
Rgba ownerColour(std::size_t i);

}  // namespace lensroom::client
