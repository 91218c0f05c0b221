#include "renderer/core/presets.h"

#include <algorithm>
#include <cmath>
#include <stdexcept>

namespace lensroom {

const std::vector<PresetInfo>& presetList() {
  static const std::vector<PresetInfo> list = {
      {"volume-context", "3-1", "3D volume (context: whole context dataset; focus: none)",
       "context volume; lens off"},
      {"volume-focus", "3-1", "3D volume (context: none; focus: whole focus dataset)",
       "context hidden; box lens covering the focus dataset, volume"},
      {"clipped-context", "3-1",
       "Clipped 3D volume (context smaller than its dataset; focus: none)",
       "context volume clipped to a box of 60 % of its extent; lens off"},
      {"clipped-focus", "3-1", "Clipped 3D volume (context: none; focus smaller than its dataset)",
       "context hidden; box lens of 60 % of the focus dataset, volume"},
      {"slice-context", "3-1", "2D slice (context: one slice of the context dataset; focus: none)",
       "context slice through a view-facing box covering the dataset, depth 0.5; lens off"},
      {"slice-focus", "3-1", "2D slice (context: none; focus: one slice of the focus dataset)",
       "context hidden; box lens covering the focus dataset, slice at the slice history's depth"},
      {"volume-with-focus-slice", "3-1", "3D with 2D slice (context volume; focus one slice)",
       "context volume; a slab lens one finest voxel thick across the focus dataset, slice"},
      {"slice-context-with-focus-volume", "3-1",
       "3D with 2D slice (context one slice; focus volume)",
       "context slice at depth 0.5 of a view-facing box; box lens over the focus dataset behind "
       "it, volume"},
      {"focus-context", "3-1", "Focus + context (context volume; focus a smaller 3D geometry)",
       "context volume; cylinder probe lens (40 % of the smallest extent across, from outside the "
       "front to 10 % past the centre), volume"},
      {"focus-context-4d", "3-1", "4D focus + context (the focus dataset changes over time)",
       "as focus-context, the focus dataset being a time series that plays on the clock"},
      {"focus-slice", "3-2", "3D focus (with 2D rendering) and 3D context",
       "context volume; box probe lens (40 %), slice at depth 0.75 or the slice history's depth"},
      {"focus-subvolume", "3-2", "2D+3D focus and 3D context",
       "context volume; box probe lens (40 %), sub-volume 0.55..0.8 or between the slice history's "
       "oldest and newest depths, plus the grey back slice"},
      {"focus-driven-context", "3-2", "Focus-driven context (trace of past lens positions)",
       "context volume; cylinder probe lens (30 %), volume; trace volume in the focus dataset, "
       "lens history on, "
       "w_user 0.5 with distance weight"},
      {"arbitrary-focus", "3-2", "Arbitrary focus region definition (sculpting)",
       "context volume; cylinder lens, volume; sculpt hidden (carved); when nothing is saved yet, "
       "saves 6 poses drilling from the front towards the centre"},
      {"opaque-drill", "3-2",
       "Arbitrary focus region definition (sculpting), with the drill rendered opaque (Figure "
       "3-10a; the drilling study's OD)",
       "as arbitrary-focus, the lens drawn as an opaque white solid: a slice at its front face "
       "whose window maps every value to white, so nothing it would remove shows"},
      {"inner-exploration", "3-2", "Inner sub-volume exploration",
       "context hidden; box lens of 40 % at the centre, volume; camera may be inside"},
  };
  return list;
}

const PresetInfo* findPreset(const std::string& name) {
  for (const auto& p : presetList()) {
    if (p.name == name) return &p;
  }
  return nullptr;
}

void datasetWorldBounds(const Dataset& d, TimeUs t, glm::dvec3* lo, glm::dvec3* hi) {
  const Volume& v = d.frameAt(t);
  const glm::dmat4 m = d.worldFromVoxel(t);
  *lo = glm::dvec3(kInf);
  *hi = glm::dvec3(-kInf);
  for (int c = 0; c < 8; ++c) {
    const glm::dvec3 p((c & 1) ? v.dims.x - 0.5 : -0.5, (c & 2) ? v.dims.y - 0.5 : -0.5,
                       (c & 4) ? v.dims.z - 0.5 : -0.5);
    const glm::dvec3 w = transformPoint(m, p);
    *lo = glm::min(*lo, w);
    *hi = glm::max(*hi, w);
  }
}

namespace {
// A box solid oriented by `q` that covers the world AABB [lo, hi] exactly when q is axis aligned.
Solid coveringBox(const glm::dvec3& lo, const glm::dvec3& hi, const glm::dquat& q, double scale) {
  Solid s;
  s.shape = SolidShape::Box;
  s.pose.position = 0.5 * (lo + hi);
  s.pose.orientation = q;
  const glm::dvec3 h = 0.5 * (hi - lo);
  for (int a = 0; a < 3; ++a) {
    const glm::dvec3 ax = s.pose.axis(a);
    s.size[a] =
        2.0 * scale * (h.x * std::fabs(ax.x) + h.y * std::fabs(ax.y) + h.z * std::fabs(ax.z));
  }
  return s;
}
}  // namespace

void applyPreset(Scene& scene, const std::string& userId, const std::string& name,
                 const PresetInputs& in) {
  if (findPreset(name) == nullptr) {
    throw std::invalid_argument("unknown preset \"" + name + "\"");
  }
  User* u = scene.findUser(userId);
  if (u == nullptr) throw std::invalid_argument("unknown user \"" + userId + "\"");
  const Dataset* C = scene.findDataset(in.contextDataset);
  const Dataset* F = scene.findDataset(in.focusDataset);
  if (C == nullptr)
    throw std::invalid_argument("preset " + name + ": unknown context dataset \"" +
                                in.contextDataset + "\"");
  if (F == nullptr)
    throw std::invalid_argument("preset " + name + ": unknown focus dataset \"" + in.focusDataset +
                                "\"");
  const TimeUs t = scene.nowUs;
  glm::dvec3 clo, chi, flo, fhi;
  datasetWorldBounds(*C, t, &clo, &chi);
  datasetWorldBounds(*F, t, &flo, &fhi);
  const glm::dvec3 cc = 0.5 * (clo + chi);
  const glm::dvec3 cext = chi - clo;
  const double cmin = std::min({cext.x, cext.y, cext.z});
  // Lenses look along the camera: local +z = view direction, so depth 0 faces the viewer.
  const glm::dquat q = quaternionLookAlong(u->camera.forward(), u->camera.up);

  RegionSet r;
  auto assign = [](const std::string& d, const std::string& tf, Mode m) {
    Assignment a;
    a.dataset = d;
    a.transferFunction = tf;
    a.mode = m;
    return a;
  };
  r[Region::Context] = assign(in.contextDataset, in.contextTf, Mode::Volume);
  r[Region::Focus] = assign(in.focusDataset, in.focusTf, Mode::Volume);
  r[Region::Trace] = assign(in.focusDataset, in.focusTf, Mode::Volume);
  r[Region::Sculpt] = assign(in.contextDataset, in.contextTf, Mode::Hidden);
  for (auto& a : r.assignment) {
    const Dataset* d = scene.findDataset(a.dataset);
    const Volume& v = d->frameAt(t);
    a.windowLevel = {std::max(1e-6, static_cast<double>(v.maxValue - v.minValue)),
                     0.5 * (v.minValue + v.maxValue)};
  }
  r[Region::Context].subvolumeFromHistory = false;
  r.contextClip.reset();

  Lens lens = u->lens;
  lens.enabled = true;
  lens.solid.pose.orientation = q;
  lens.solid.pose.position = cc;
  LensHistory lh = u->lensHistory;
  lh.enabled = false;
  lh.entries.clear();

  // A probe: cross-section `fraction` of the context's smallest extent, reaching from outside the
  // context's front (as seen from the camera) to 10 % past its centre, so that the context in
  // front of the target is inside the lens and does not occlude it.
  const glm::dvec3 fwd = u->camera.forward();
  const double frontHalf =
      0.5 * (std::fabs(fwd.x) * cext.x + std::fabs(fwd.y) * cext.y + std::fabs(fwd.z) * cext.z);
  auto probeLens = [&](SolidShape shape, double fraction) {
    const double zFront = -frontHalf - 0.05 * cmin, zBack = 0.1 * cmin;
    lens.solid.shape = shape;
    lens.solid.size = glm::dvec3(fraction * cmin, fraction * cmin, zBack - zFront);
    lens.solid.pose.position = cc + 0.5 * (zFront + zBack) * fwd;
  };
  auto boxLens = [&](double fraction) {
    lens.solid.shape = SolidShape::Box;
    lens.solid.size = glm::dvec3(fraction * cmin);
    lens.solid.pose.position = cc;
  };

  if (name == "volume-context") {
    lens.enabled = false;
  } else if (name == "volume-focus") {
    r[Region::Context].mode = Mode::Hidden;
    lens.solid = coveringBox(flo, fhi, q, 1.0);
  } else if (name == "clipped-context") {
    lens.enabled = false;
    r.contextClip = coveringBox(clo, chi, glm::dquat(1, 0, 0, 0), 0.6);
  } else if (name == "clipped-focus") {
    r[Region::Context].mode = Mode::Hidden;
    lens.solid = coveringBox(flo, fhi, q, 0.6);
  } else if (name == "slice-context") {
    lens.enabled = false;
    r.contextClip = coveringBox(clo, chi, q, 1.0);
    r[Region::Context].mode = Mode::Slice;
    r[Region::Context].sliceDepth = 0.5;
  } else if (name == "slice-focus") {
    r[Region::Context].mode = Mode::Hidden;
    lens.solid = coveringBox(flo, fhi, q, 1.0);
    r[Region::Focus].mode = Mode::Slice;
  } else if (name == "volume-with-focus-slice") {
    lens.solid = coveringBox(flo, fhi, q, 1.0);
    lens.solid.size.z = scene.finestSpacingMm();
    r[Region::Focus].mode = Mode::Slice;
    r[Region::Focus].sliceDepth = 0.5;
    r[Region::Focus].subvolumeFromHistory = false;
  } else if (name == "slice-context-with-focus-volume") {
    r.contextClip = coveringBox(clo, chi, q, 1.0);
    r[Region::Context].mode = Mode::Slice;
    r[Region::Context].sliceDepth = 0.5;
    // The focus box fills the focus dataset behind the slice plane, one finest voxel behind it
    // so that the plane itself lies in the context.
    Solid box = coveringBox(flo, fhi, q, 1.0);
    const Solid& clip = *r.contextClip;
    const glm::dvec3 axis = clip.pose.axis(2);
    const double planeZ = glm::dot(pointAtDepth(clip, 0.5), axis) + scene.finestSpacingMm();
    const double backZ = glm::dot(box.pose.position, axis) + 0.5 * box.size.z;
    const double frontZ = std::max(planeZ, glm::dot(box.pose.position, axis) - 0.5 * box.size.z);
    box.size.z = std::max(backZ - frontZ, scene.finestSpacingMm());
    box.pose.position += (0.5 * (frontZ + backZ) - glm::dot(box.pose.position, axis)) * axis;
    lens.solid = box;
  } else if (name == "focus-context" || name == "focus-context-4d") {
    probeLens(SolidShape::Cylinder, 0.4);
  } else if (name == "focus-slice") {
    probeLens(SolidShape::Box, 0.4);
    r[Region::Focus].mode = Mode::Slice;
    r[Region::Focus].sliceDepth = 0.75;
  } else if (name == "focus-subvolume") {
    probeLens(SolidShape::Box, 0.4);
    r[Region::Focus].mode = Mode::Subvolume;
    r[Region::Focus].subvolumeFront = 0.55;
    r[Region::Focus].subvolumeBack = 0.8;
  } else if (name == "focus-driven-context") {
    probeLens(SolidShape::Cylinder, 0.3);
    lh.enabled = true;
    lh.paused = false;
    r.traceBlend = TraceBlend{};
  } else if (name == "arbitrary-focus" || name == "opaque-drill") {
    lens.solid.shape = SolidShape::Cylinder;
    lens.solid.size = glm::dvec3(0.15 * cmin, 0.15 * cmin, 0.2 * cmin);
    if (scene.sculpt.saved.empty()) {
      // A drilled path from the front of the context towards its centre along the view axis.
      const double front = -frontHalf;
      for (int i = 0; i < 6; ++i) {
        Solid s = lens.solid;
        s.pose.position = cc + (front + (0.05 + 0.07 * i) * cmin) * fwd;
        scene.sculpt.saved.push_back(s);
      }
    }
    lens.solid.pose.position =
        scene.sculpt.saved.back().pose.position + 0.5 * lens.solid.size.z * fwd;
  } else if (name == "inner-exploration") {
    r[Region::Context].mode = Mode::Hidden;
    boxLens(0.4);
  }
  if (name == "opaque-drill") {
    // The opaque drill of the drilling study, in the framework's terms: the lens shows one
    // opaque sample at its front face (the drill's end that faces the viewer; the lens looks
    // along the camera), white for every value (a window of 1 below the data's minimum), so
    // what lies inside the drill, the part a cut would remove, is hidden. The context's dataset
    // and TF, whose window is set here (a label map focus would show its colours in a slice).
    Assignment& f = r[Region::Focus];
    const Volume& v = C->frameAt(t);
    f.dataset = in.contextDataset;
    f.transferFunction = in.contextTf;
    f.mode = Mode::Slice;
    f.sliceDepth = 0.0;
    f.subvolumeFromHistory = false;
    f.sliceUsesTf = false;
    f.windowLevel = {1.0, static_cast<double>(v.minValue) - 1.0};
  }
  u->regions = r;
  u->lens = lens;
  u->lensHistory = lh;
  scene.presetName = name;
}

}  // namespace lensroom
