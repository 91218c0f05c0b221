#include "renderer/core/frame_plan.h"

#include <cmath>
#include <stdexcept>
#include <string>

namespace lensroom {

DepthFrame DepthFrame::ofSolid(const Solid& s) {
  DepthFrame f;
  f.localFromWorld = s.pose.localFromWorld();
  f.z0 = -0.5 * s.size.z;
  f.z1 = 0.5 * s.size.z;
  const glm::dvec3 axis = s.pose.axis(2);
  f.shaderPlane = {axis / s.size.z, 0.5 - glm::dot(axis, s.pose.position) / s.size.z};
  return f;
}

DepthFrame DepthFrame::ofGrid(const glm::dmat4& voxelFromWorld, int dimsZ) {
  DepthFrame f;
  f.localFromWorld = voxelFromWorld;
  f.z0 = -0.5;
  f.z1 = dimsZ - 0.5;
  const glm::dvec4 row(voxelFromWorld[0][2], voxelFromWorld[1][2], voxelFromWorld[2][2],
                       voxelFromWorld[3][2]);
  f.shaderPlane = {glm::dvec3(row) / static_cast<double>(dimsZ), (row.w + 0.5) / dimsZ};
  return f;
}

double DepthFrame::depthOf(const glm::dvec3& world) const {
  const double z = transformPoint(localFromWorld, world).z;
  return (z - z0) / (z1 - z0);
}

double DepthFrame::planeT(const Ray& r, double depth) const {
  const Ray l = transformRayAffine(localFromWorld, r);
  const double z = z0 + depth * (z1 - z0);
  if (l.direction.z == 0.0) return std::nan("");
  return (z - l.origin.z) / l.direction.z;
}

glm::dmat4 unitFromWorld(const Solid& s) {
  glm::dmat4 scale(1.0);
  for (int i = 0; i < 3; ++i) scale[i][i] = 2.0 / s.size[i];
  return scale * s.pose.localFromWorld();
}

namespace {

int scaled(int n, double scale) {
  return std::max(1, static_cast<int>(std::lround(n * scale)));
}

}  // namespace

Viewport imageSize(const Viewport& viewport, double resolutionScale) {
  return {scaled(viewport.width, resolutionScale), scaled(viewport.height, resolutionScale)};
}

namespace {

// The region's data when its mode shows anything (Scene::validate() has checked the references).
void resolveData(const Scene& scene, PlannedRegion& r) {
  if (r.assignment.mode == Mode::Hidden) return;
  r.dataset = scene.findDataset(r.assignment.dataset);
  r.tf = scene.findTransferFunction(r.assignment.transferFunction);
}

}  // namespace

FramePlan planFrame(const FrameSnapshot& snap, const RenderSettings& settings) {
  if (!snap.scene) throw std::invalid_argument("snapshot has no scene");
  if (!(settings.step > 0.0) || !std::isfinite(settings.step)) {
    throw std::invalid_argument("step must be a finite number > 0");
  }
  if (!(settings.resolutionScale > 0.0) || !std::isfinite(settings.resolutionScale)) {
    throw std::invalid_argument("resolution scale must be a finite number > 0");
  }
  const Scene& scene = *snap.scene;
  const std::string problem = scene.validate();
  if (!problem.empty()) throw std::invalid_argument(problem);
  FramePlan p;
  p.scene = &scene;
  p.user = scene.findUser(snap.userId);
  if (p.user == nullptr) throw std::invalid_argument("unknown user \"" + snap.userId + "\"");
  p.timeUs = snap.timeUs;
  const Viewport size = imageSize(snap.viewport, settings.resolutionScale);
  p.width = size.width;
  p.height = size.height;
  p.rowBegin = settings.rowBegin;
  p.rowEnd = settings.rowEnd == 0 ? p.height : settings.rowEnd;
  if (p.rowBegin < 0 || p.rowEnd > p.height || p.rowBegin >= p.rowEnd) {
    throw std::invalid_argument("rows " + std::to_string(settings.rowBegin) + ".." +
                                std::to_string(settings.rowEnd) + " are not a band of the " +
                                std::to_string(p.height) + " rows of the image");
  }
  p.geometry = regionGeometryAt(scene, *p.user, snap.timeUs);
  p.regions = resolvedRegionsAt(*p.user, snap.timeUs);
  p.shown = shownLensesAt(scene, *p.user, snap.timeUs);
  const DepthFrame lensFrame = DepthFrame::ofSolid(p.user->lens.solid);
  for (Region r : {Region::Context, Region::Trace, Region::Sculpt, Region::Focus}) {
    PlannedRegion pr;
    pr.assignment = p.regions[r];
    pr.frame = lensFrame;
    resolveData(scene, pr);
    p.region.push_back(pr);
  }
  // The context measures along its clip solid, else along its dataset's grid (its extent comes
  // from that dataset even when it is hidden).
  PlannedRegion& context = p.region[static_cast<int>(Region::Context)];
  if (p.regions.contextClip) {
    context.frame = DepthFrame::ofSolid(*p.regions.contextClip);
  } else if (const Dataset* d = scene.findDataset(context.assignment.dataset)) {
    context.frame = DepthFrame::ofGrid(glm::inverse(d->worldFromVoxel(snap.timeUs)),
                                       d->frameAt(snap.timeUs).dims.z);
  }
  // Another user's lens renders as that user's focus: its assignment, its lens as the frame.
  for (const ShownLens& l : p.shown) {
    PlannedRegion pr;
    pr.assignment = l.assignment;
    pr.frame = DepthFrame::ofSolid(l.solid);
    resolveData(scene, pr);
    p.region.push_back(pr);
  }
  return p;
}

}  // namespace lensroom
