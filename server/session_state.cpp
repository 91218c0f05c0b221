// The state and welcome messages (docs: protocol/README.md).
#include "server/session.h"

#include "protocol/json_reader.h"
#include "protocol/version.h"
#include "renderer/core/presets.h"

namespace lensroom::server {

using protocol::ErrorCode;
using protocol::ProtocolError;

namespace {

nlohmann::json solidJson(const Solid& s) {
  return {{"shape", solidShapeName(s.shape)},
          {"position", jsonVec3(s.pose.position)},
          {"orientation", jsonQuaternion(s.pose.orientation)},
          {"size", jsonVec3(s.size)}};
}

nlohmann::json cameraJson(const Camera& c) {
  return {{"projection", c.projection == Projection::Perspective ? "perspective" : "orthographic"},
          {"eye", jsonVec3(c.eye)},
          {"target", jsonVec3(c.target)},
          {"up", jsonVec3(c.up)},
          {"fov_y_deg", c.fovYDegrees},
          {"ortho_height_mm", c.orthoHeightMm}};
}

nlohmann::json bool3(const std::array<bool, 3>& b) {
  return {b[0], b[1], b[2]};
}

bool isLabelDataset(const Scene& scene, const Dataset& d, const std::string& tf) {
  if (d.labels) return true;
  const auto it = scene.transferFunctions.find(tf);
  return it != scene.transferFunctions.end() && it->second.kind == TransferFunction::Kind::Labels;
}

// The dataset whose label a lens's centre names: the lens's own focus dataset when it is a label
// map (a table, or shown with a labels TF), else the scene's first dataset with a label table;
// null when the scene has none.
const Dataset* labelDatasetFor(const Scene& scene, const Assignment& focus) {
  const Dataset* first = nullptr;
  for (const auto& d : scene.datasets) {
    if (d.id == focus.dataset && isLabelDataset(scene, d, focus.transferFunction)) return &d;
    if (!first && d.labels) first = &d;
  }
  return first;
}

}  // namespace

nlohmann::json Session::stateJson(TimeUs t) const {
  nlohmann::json users = nlohmann::json::array();
  for (const auto& su : users_) {
    nlohmann::json j = {
        {"id", su.id}, {"name", su.name}, {"role", su.role}, {"connected", connected(su.id)}};
    const User* u = lensUser(su.id);
    if (u == nullptr) {
      j["view"] = nullptr;
      users.push_back(std::move(j));
      continue;
    }
    j["view"] = *viewOfUser(su.id);
    nlohmann::json lens = solidJson(u->lens.solid);
    lens["enabled"] = u->lens.enabled;
    j["lens"] = std::move(lens);
    const auto ctl = controllerOf(su.id);
    j["controller"] = ctl ? nlohmann::json(*ctl) : nlohmann::json(nullptr);
    j["locks"] = {{"translation", bool3(u->lens.locks.translation)},
                  {"rotation", bool3(u->lens.locks.rotation)},
                  {"depth_only", depthOnly(su.id)}};
    const RegionSet resolved = resolvedRegionsAt(*u, t);
    nlohmann::json regions = nlohmann::json::object();
    for (Region r : {Region::Context, Region::Trace, Region::Sculpt, Region::Focus}) {
      const Assignment& a = resolved[r];
      regions[regionName(r)] = {{"mode", modeName(a.mode)},
                                {"dataset", a.dataset},
                                {"transfer_function", a.transferFunction},
                                {"slice_depth", a.sliceDepth},
                                {"subvolume", {a.subvolumeFront, a.subvolumeBack}},
                                {"chromadepth", a.chromadepth},
                                {"shading", a.shading}};
    }
    j["regions"] = std::move(regions);
    if (const Dataset* ld = labelDatasetFor(scene_, resolved[Region::Focus])) {
      const auto hit = labelAt(*ld, u->lens.solid.pose.position, t);
      j["label"] = {{"dataset", ld->id},
                    {"id", hit ? hit->id : 0},
                    {"name", hit ? hit->name : std::string()}};
    }
    j["trace"] = {{"span_s", static_cast<double>(u->lensHistory.spanUs) / 1e6},
                  {"paused", u->lensHistory.paused},
                  {"enabled", u->lensHistory.enabled},
                  {"w_user", u->regions.traceBlend.wUser},
                  {"distance_weight", u->regions.traceBlend.distanceWeight},
                  {"distance_falloff_mm", u->regions.traceBlend.distanceFalloffMm},
                  {"poses", u->lensHistory.traceCount(t)}};
    j["slice_history"] = {{"span_s", static_cast<double>(u->sliceHistory.spanUs) / 1e6},
                          {"slices", u->sliceHistory.entries.size()}};
    j["camera"] = cameraJson(u->camera);
    j["viewport"] = {{"width", u->viewport.width}, {"height", u->viewport.height}};
    users.push_back(std::move(j));
  }
  return {
      {"type", "state"},
      {"session_time_us", t},
      {"users", std::move(users)},
      {"birdseye",
       {{"view", kBirdseyeViewId},
        {"camera", cameraJson(birdseyeCamera_)},
        {"viewport", {{"width", birdseyeViewport_.width}, {"height", birdseyeViewport_.height}}}}},
      {"sculpt",
       {{"count", scene_.sculpt.saved.size()}, {"undo", undo_.size()}, {"redo", redo_.size()}}}};
}

nlohmann::json Session::studyJson() const {
  nlohmann::json patient = nullptr, series = nlohmann::json::array();
  for (const auto& d : scene_.datasets) {
    const StudyInfo& s = d.study;
    if (s.empty()) continue;
    series.push_back({{"dataset", d.id},
                      {"modality", s.modality},
                      {"series_description", s.seriesDescription},
                      {"series_instance_uid", s.seriesInstanceUid}});
    if (patient.is_null() && !(s.patientName.empty() && s.patientId.empty())) {
      patient = {{"name", s.patientName},
                 {"id", s.patientId},
                 {"study_date", s.studyDate},
                 {"study_description", s.studyDescription},
                 {"study_instance_uid", s.studyInstanceUid}};
    }
  }
  if (series.empty()) return nullptr;
  return {{"patient", std::move(patient)}, {"series", std::move(series)}};
}

nlohmann::json Session::welcomeJson(const std::string& userId, TimeUs t) const {
  const SessionUser* u = user(userId);
  nlohmann::json views = nlohmann::json::array();
  for (ViewId v : allViews()) views.push_back({{"id", v}, {"name", viewName(v)}});
  nlohmann::json datasets = nlohmann::json::array();
  for (const auto& d : scene_.datasets) {
    datasets.push_back({{"id", d.id}, {"frames", d.frames.size()}});
  }
  nlohmann::json tfs = nlohmann::json::array();
  for (const auto& [id, tf] : scene_.transferFunctions) tfs.push_back(id);
  nlohmann::json presets = nlohmann::json::array();
  for (const auto& p : presetList()) presets.push_back(p.name);
  nlohmann::json rules = nlohmann::json::array();
  for (const auto& r : table_.rules()) {
    rules.push_back({{"rule", r.name()}, {"effect", effectName(r.effect)}, {"why", r.why}});
  }
  const auto own = u ? viewOfUser(u->id) : std::nullopt;
  return {{"type", "welcome"},
          {"protocol", protocol::kProtocolVersion},
          {"server", std::string(protocol::projectVersion())},
          {"you",
           {{"id", u ? u->id : ""},
            {"name", u ? u->name : ""},
            {"role", u ? u->role : ""},
            {"view", own ? nlohmann::json(*own) : nlohmann::json(nullptr)}}},
          {"views", std::move(views)},
          {"datasets", std::move(datasets)},
          {"transfer_functions", std::move(tfs)},
          {"presets", std::move(presets)},
          {"authority", std::move(rules)},
          {"state", stateJson(t)}};
}

}  // namespace lensroom::server
