#include "renderer/core/scene.h"

#include <algorithm>
#include <cmath>
#include <stdexcept>

namespace lensroom {

int Dataset::frameIndexAt(TimeUs t) const {
  const int n = static_cast<int>(frames.size());
  if (n <= 1 || t <= startUs) return 0;
  // Integer arithmetic on the clock: frame k spans [k, k+1) / rate seconds after start.
  const double f = std::floor(static_cast<double>(t - startUs) * frameRateHz / 1e6);
  const auto k = static_cast<std::int64_t>(f);
  if (loop) return static_cast<int>(k % n);
  return static_cast<int>(std::min<std::int64_t>(k, n - 1));
}

const Volume& Dataset::frameAt(TimeUs t) const {
  if (frames.empty()) throw std::invalid_argument("dataset \"" + id + "\" has no volume");
  return *frames[static_cast<std::size_t>(frameIndexAt(t))];
}

std::optional<LabelHit> labelAt(const Dataset& d, const glm::dvec3& world, TimeUs t) {
  if (d.frames.empty()) return std::nullopt;
  const Volume& v = d.frameAt(t);
  const glm::dvec3 p = glm::dvec3(glm::inverse(d.worldFromVoxel(t)) * glm::dvec4(world, 1.0));
  if (!std::isfinite(p.x) || !std::isfinite(p.y) || !std::isfinite(p.z)) return std::nullopt;
  const glm::dvec3 nearest = glm::floor(p + 0.5);
  for (int a = 0; a < 3; ++a) {
    if (nearest[a] < 0.0 || nearest[a] > v.dims[a] - 1) return std::nullopt;
  }
  const double value =
      v.at(static_cast<int>(nearest.x), static_cast<int>(nearest.y), static_cast<int>(nearest.z));
  if (!std::isfinite(value)) return std::nullopt;
  const double rounded = std::round(value);
  if (rounded < 1.0 || rounded > kMaxLabelId) return std::nullopt;
  LabelHit hit;
  hit.id = static_cast<int>(rounded);
  if (d.labels) {
    if (const Label* l = d.labels->find(hit.id)) hit.name = l->name;
  }
  return hit;
}

const Dataset* Scene::findDataset(const std::string& id) const {
  for (const auto& d : datasets) {
    if (d.id == id) return &d;
  }
  return nullptr;
}

const TransferFunction* Scene::findTransferFunction(const std::string& id) const {
  auto it = transferFunctions.find(id);
  return it == transferFunctions.end() ? nullptr : &it->second;
}

const User* Scene::findUser(const std::string& id) const {
  for (const auto& u : users) {
    if (u.id == id) return &u;
  }
  return nullptr;
}

User* Scene::findUser(const std::string& id) {
  for (auto& u : users) {
    if (u.id == id) return &u;
  }
  return nullptr;
}

double Scene::finestSpacingMm() const {
  double best = kInf;
  for (const auto& d : datasets) {
    for (const auto& f : d.frames) {
      const glm::dmat3 m(d.registration * f->worldFromVoxel);
      for (int a = 0; a < 3; ++a) best = std::min(best, glm::length(m[a]));
    }
  }
  return std::isfinite(best) && best > 0.0 ? best : 1.0;
}

std::string Scene::validate() const {
  if (users.empty()) return "scene has no user";
  for (const auto& d : datasets) {
    if (d.frames.empty()) return "dataset \"" + d.id + "\" has no volume";
  }
  for (const auto& u : users) {
    for (Region r : {Region::Context, Region::Trace, Region::Sculpt, Region::Focus}) {
      const Assignment& a = u.regions[r];
      if (a.mode == Mode::Hidden) continue;
      const std::string where = "user \"" + u.id + "\" region " + regionName(r);
      if (findDataset(a.dataset) == nullptr)
        return where + ": unknown dataset \"" + a.dataset + "\"";
      if (findTransferFunction(a.transferFunction) == nullptr) {
        return where + ": unknown transfer function \"" + a.transferFunction + "\"";
      }
    }
    for (std::size_t i = 0; i < u.showsLensesOf.size(); ++i) {
      const std::string& id = u.showsLensesOf[i];
      const std::string where = "user \"" + u.id + "\" shows the lens of";
      if (id == u.id) return where + " itself (its own lens is its focus)";
      if (findUser(id) == nullptr) return where + " unknown user \"" + id + "\"";
      for (std::size_t j = 0; j < i; ++j) {
        if (u.showsLensesOf[j] == id) return where + " \"" + id + "\" twice";
      }
    }
  }
  return "";
}

std::vector<ShownLens> shownLensesAt(const Scene& s, const User& u, TimeUs t) {
  std::vector<ShownLens> out;
  for (const std::string& id : u.showsLensesOf) {
    const User* owner = s.findUser(id);
    if (owner == nullptr) {
      throw std::invalid_argument("user \"" + u.id + "\" shows the lens of unknown user \"" + id +
                                  "\"");
    }
    if (!owner->lens.enabled) continue;
    out.push_back({owner->id, owner->lens.solid, resolvedRegionsAt(*owner, t)[Region::Focus]});
  }
  return out;
}

RegionGeometry regionGeometryAt(const Scene& s, const User& u, TimeUs t) {
  RegionGeometry g;
  if (u.lens.enabled) g.focus = u.lens.solid;
  for (const ShownLens& l : shownLensesAt(s, u, t)) g.lenses.push_back(l.solid);
  for (const Pose& p : u.lensHistory.tracePoses(t)) {
    Solid solid = u.lens.solid;
    solid.pose = p;
    g.trace.push_back(solid);
  }
  g.sculpt = s.sculpt.saved;
  g.sculptMethod = s.sculpt.method;
  return g;
}

RegionSet resolvedRegionsAt(const User& u, TimeUs t) {
  RegionSet r = u.regions;
  const auto cur = u.sliceHistory.current(t);
  const auto sub = u.sliceHistory.subvolume(t);
  if (!cur || !sub) return r;
  for (auto& a : r.assignment) {
    if (!a.subvolumeFromHistory) continue;
    a.sliceDepth = *cur;
    a.subvolumeFront = sub->first;
    a.subvolumeBack = sub->second;
  }
  // The context's frame is not the lens: its slice depth stays its own.
  r[Region::Context] = u.regions[Region::Context];
  return r;
}

}  // namespace lensroom
