#include "protocol/messages.h"

#include <algorithm>
#include <cmath>
#include <exception>
#include <iterator>

#include "protocol/json_reader.h"

namespace lensroom::protocol {

const char* errorCodeName(ErrorCode c) {
  switch (c) {
    case ErrorCode::BadJson:
      return "bad_json";
    case ErrorCode::BadMessage:
      return "bad_message";
    case ErrorCode::UnknownType:
      return "unknown_type";
    case ErrorCode::BadField:
      return "bad_field";
    case ErrorCode::BadQuaternion:
      return "bad_quaternion";
    case ErrorCode::TooLarge:
      return "too_large";
    case ErrorCode::NotAuthenticated:
      return "not_authenticated";
    case ErrorCode::AlreadyAuthenticated:
      return "already_authenticated";
    case ErrorCode::BadVersion:
      return "bad_version";
    case ErrorCode::BadToken:
      return "bad_token";
    case ErrorCode::AuthTimeout:
      return "auth_timeout";
    case ErrorCode::RateLimited:
      return "rate_limited";
    case ErrorCode::Denied:
      return "denied";
    case ErrorCode::DofLocked:
      return "dof_locked";
    case ErrorCode::NotInControl:
      return "not_in_control";
    case ErrorCode::UnknownTarget:
      return "unknown_target";
    case ErrorCode::UnknownView:
      return "unknown_view";
    case ErrorCode::UnknownName:
      return "unknown_name";
    case ErrorCode::Unavailable:
      return "unavailable";
    case ErrorCode::Replaced:
      return "replaced";
    case ErrorCode::StoreFailed:
      return "store_failed";
    case ErrorCode::Internal:
      return "internal";
  }
  return "internal";
}

namespace {
// The wire types in the variant's order (protocol/messages.h).
constexpr const char* kTypeNames[] = {
    "hello",           "lens_pose", "lens_nudge", "slice_scroll", "set_assignment", "set_preset",
    "trace",           "sculpt",    "camera",     "viewport",     "subscribe",      "take_control",
    "release_control", "lock",      "copy_lens",  "lens_shape",   "slice_history",  "store_view"};
static_assert(std::size(kTypeNames) == std::variant_size_v<Body>);
}  // namespace

const char* messageTypeName(const Body& b) {
  return kTypeNames[b.index()];
}

bool isValidUserId(std::string_view id) {
  if (id.empty() || id.size() > kMaxUserIdBytes) return false;
  for (const char c : id) {
    const bool ok = (c >= 'a' && c <= 'z') || (c >= '0' && c <= '9') || c == '_' || c == '-';
    if (!ok) return false;
  }
  return true;
}

std::string quoteClient(std::string_view s, std::size_t maxBytes) {
  std::size_t n = std::min(s.size(), maxBytes);
  // Never cut inside a UTF-8 sequence: back up over continuation bytes (10xxxxxx).
  while (n < s.size() && n > 0 && (static_cast<unsigned char>(s[n]) & 0xC0u) == 0x80u) --n;
  std::string out;
  out.reserve(n + 32);
  out.push_back('"');
  out.append(s.data(), n);
  out.push_back('"');
  if (n < s.size()) out.append("... (" + std::to_string(s.size()) + " bytes)");
  return out;
}

const std::vector<std::string>& regionNames() {
  static const std::vector<std::string> n = {"context", "trace", "sculpt", "focus"};
  return n;
}
const std::vector<std::string>& shapeNames() {
  static const std::vector<std::string> n = {"box", "cylinder", "sphere"};
  return n;
}
const std::vector<std::string>& modeNames() {
  static const std::vector<std::string> n = {"volume", "slice", "subvolume", "hidden"};
  return n;
}

bool isContinuous(const Body& b) {
  return std::holds_alternative<LensPose>(b) || std::holds_alternative<LensNudge>(b) ||
         std::holds_alternative<CameraSet>(b) || std::holds_alternative<SliceScroll>(b);
}

namespace {

// A quaternion failure is its own error code; everything else JsonReader refuses is bad_field.
struct QuaternionError : JsonPathError {
  using JsonPathError::JsonPathError;
};

// A required member; when missing, the error names the member itself ("/target: missing").
JsonReader req(const JsonReader& r, const char* key) {
  if (!r.has(key))
    throw JsonPathError(r.pointer() + "/" + jsonPointerEscape(key), "missing (required)");
  return r.at(key);
}

class Fields {
 public:
  Fields(const JsonReader& r, const Limits& l) : r_(r), limits_(l) {}

  std::string str(const JsonReader& v) const {
    std::string s = v.string();
    if (s.size() > limits_.maxStringBytes) {
      v.fail("string of " + std::to_string(s.size()) + " bytes (at most " +
             std::to_string(limits_.maxStringBytes) + ")");
    }
    return s;
  }
  std::string reqStr(const char* key) const { return str(req(r_, key)); }
  std::optional<std::string> optStr(const char* key) const {
    if (auto v = r_.find(key)) return str(*v);
    return std::nullopt;
  }
  // A user id: non-empty.
  std::string id(const char* key) const {
    std::string s = reqStr(key);
    if (s.empty()) req(r_, key).fail("must not be empty");
    return s;
  }
  Target target() const {
    if (!r_.has("target")) return std::nullopt;
    std::string s = reqStr("target");
    if (s.empty()) req(r_, "target").fail("must not be empty");
    return s;
  }
  std::optional<double> optNum(const char* key, double lo, double hi) const {
    if (auto v = r_.find(key)) return v->number(lo, hi);
    return std::nullopt;
  }
  std::optional<bool> optBool(const char* key) const {
    if (auto v = r_.find(key)) return v->boolean();
    return std::nullopt;
  }
  std::optional<glm::dvec3> optVec3(const char* key) const {
    if (auto v = r_.find(key)) return v->vec3(-limits_.maxCoordinateMm, limits_.maxCoordinateMm);
    return std::nullopt;
  }
  glm::dquat quat(const char* key) const {
    const JsonReader v = req(r_, key);
    try {
      return v.quaternion(kQuaternionTolerance);
    } catch (const JsonPathError& e) {
      // Element errors (a string in the array) stay bad_field; the norm rule is bad_quaternion.
      if (e.pointer() == v.pointer() &&
          std::string(e.what()).find("unit length") != std::string::npos) {
        throw QuaternionError(e.pointer(), std::string(e.what()).substr(e.pointer().size() + 2));
      }
      throw;
    }
  }
  std::array<bool, 3> bool3(const char* key) const {
    std::array<bool, 3> out{false, false, false};
    if (auto v = r_.find(key)) {
      const auto a = v->array(3, 3);
      for (std::size_t i = 0; i < 3; ++i) out[i] = a[i].boolean();
    }
    return out;
  }
  const Limits& limits() const { return limits_; }
  const JsonReader& reader() const { return r_; }

 private:
  const JsonReader& r_;
  const Limits& limits_;
};

Body parseBody(const std::string& type, const JsonReader& r, const Limits& limits) {
  const Fields f(r, limits);
  if (type == "hello") {
    r.allowOnly({"type", "seq", "protocol", "token", "name"});
    Hello h;
    h.protocol = static_cast<int>(req(r, "protocol").integer(0, 1 << 20));
    h.token = f.reqStr("token");
    h.name = f.optStr("name").value_or("");
    return h;
  }
  if (type == "lens_pose") {
    r.allowOnly({"type", "seq", "target", "position", "orientation", "device_time_us"});
    LensPose p;
    p.target = f.target();
    p.position = req(r, "position").vec3(-limits.maxCoordinateMm, limits.maxCoordinateMm);
    p.orientation = f.quat("orientation");
    if (auto v = r.find("device_time_us")) p.deviceTimeUs = v->integer();
    return p;
  }
  if (type == "lens_nudge") {
    r.allowOnly({"type", "seq", "target", "translate_mm", "rotate_rad"});
    LensNudge n;
    n.target = f.target();
    if (auto v = r.find("translate_mm")) n.translateMm = v->vec3(-1000.0, 1000.0);
    // A nudge is small: at most half a turn about each axis.
    if (auto v = r.find("rotate_rad")) n.rotateRad = v->vec3(-M_PI, M_PI);
    if (!r.has("translate_mm") && !r.has("rotate_rad")) r.fail("needs translate_mm or rotate_rad");
    return n;
  }
  if (type == "slice_scroll") {
    r.allowOnly({"type", "seq", "target", "delta", "depth"});
    SliceScroll s;
    s.target = f.target();
    s.delta = f.optNum("delta", -1.0, 1.0);
    s.depth = f.optNum("depth", 0.0, 1.0);
    if (s.delta.has_value() == s.depth.has_value()) r.fail("needs exactly one of delta and depth");
    return s;
  }
  if (type == "set_assignment") {
    r.allowOnly({"type", "seq", "target", "region", "mode", "dataset", "transfer_function",
                 "slice_depth", "subvolume", "subvolume_from_history", "chromadepth", "shading"});
    SetAssignment a;
    a.target = f.target();
    a.region = req(r, "region").oneOf(regionNames(), "region");
    if (auto v = r.find("mode")) a.mode = v->oneOf(modeNames(), "mode");
    a.dataset = f.optStr("dataset");
    a.transferFunction = f.optStr("transfer_function");
    a.sliceDepth = f.optNum("slice_depth", 0.0, 1.0);
    if (auto v = r.find("subvolume")) {
      const auto e = v->array(2, 2);
      a.subvolume = std::array<double, 2>{e[0].number(0.0, 1.0), e[1].number(0.0, 1.0)};
    }
    a.subvolumeFromHistory = f.optBool("subvolume_from_history");
    a.chromadepth = f.optBool("chromadepth");
    a.shading = f.optBool("shading");
    return a;
  }
  if (type == "set_preset") {
    r.allowOnly({"type", "seq", "target", "name", "context", "context_tf", "focus", "focus_tf"});
    SetPreset p;
    p.target = f.target();
    p.name = f.reqStr("name");
    p.context = f.optStr("context");
    p.contextTf = f.optStr("context_tf");
    p.focus = f.optStr("focus");
    p.focusTf = f.optStr("focus_tf");
    return p;
  }
  if (type == "trace") {
    r.allowOnly({"type", "seq", "target", "span_s", "paused", "enabled", "w_user",
                 "distance_weight", "distance_falloff_mm"});
    TraceSettings t;
    t.target = f.target();
    t.spanS = f.optNum("span_s", 0.0, 3600.0);
    t.paused = f.optBool("paused");
    t.enabled = f.optBool("enabled");
    t.wUser = f.optNum("w_user", 0.0, 1.0);
    t.distanceWeight = f.optBool("distance_weight");
    t.distanceFalloffMm = f.optNum("distance_falloff_mm", 1e-3, 1e5);
    return t;
  }
  if (type == "slice_history") {
    r.allowOnly({"type", "seq", "target", "span_s"});
    SliceHistorySettings h;
    h.target = f.target();
    h.spanS = req(r, "span_s").number(0.0, 3600.0);
    return h;
  }
  if (type == "sculpt") {
    r.allowOnly({"type", "seq", "action"});
    const std::string a =
        req(r, "action").oneOf({"save", "undo", "redo", "clear"}, "sculpt action");
    Sculpt s;
    s.action = a == "save"   ? Sculpt::Action::Save
               : a == "undo" ? Sculpt::Action::Undo
               : a == "redo" ? Sculpt::Action::Redo
                             : Sculpt::Action::Clear;
    return s;
  }
  if (type == "camera") {
    r.allowOnly({"type", "seq", "view", "projection", "eye", "target", "up", "fov_y_deg",
                 "ortho_height_mm"});
    CameraSet c;
    c.view = f.optStr("view").value_or("self");
    if (auto v = r.find("projection"))
      c.projection = v->oneOf({"perspective", "orthographic"}, "projection");
    c.eye = f.optVec3("eye");
    c.target = f.optVec3("target");
    c.up = f.optVec3("up");
    if (c.up && glm::length(*c.up) < 1e-9) req(r, "up").fail("up must not be the zero vector");
    c.fovYDeg = f.optNum("fov_y_deg", 1.0, 170.0);
    c.orthoHeightMm = f.optNum("ortho_height_mm", 1e-3, limits.maxCoordinateMm);
    return c;
  }
  if (type == "viewport") {
    r.allowOnly({"type", "seq", "view", "width", "height"});
    ViewportSet v;
    v.view = f.optStr("view").value_or("self");
    v.width = static_cast<int>(req(r, "width").integer(1, limits.maxViewportSide));
    v.height = static_cast<int>(req(r, "height").integer(1, limits.maxViewportSide));
    return v;
  }
  if (type == "subscribe") {
    r.allowOnly({"type", "seq", "views"});
    Subscribe s;
    for (const auto& v : req(r, "views").array(0, limits.maxViews)) {
      std::string name = f.str(v);
      if (name.empty()) v.fail("must not be empty");
      s.views.push_back(std::move(name));
    }
    return s;
  }
  if (type == "store_view") {
    r.allowOnly({"type", "seq", "view"});
    StoreView s;
    s.view = f.optStr("view").value_or("self");
    if (s.view.empty()) req(r, "view").fail("must not be empty");
    return s;
  }
  if (type == "take_control") {
    r.allowOnly({"type", "seq", "target"});
    return TakeControl{f.id("target")};
  }
  if (type == "release_control") {
    r.allowOnly({"type", "seq", "target"});
    return ReleaseControl{f.id("target")};
  }
  if (type == "lock") {
    r.allowOnly({"type", "seq", "target", "translation", "rotation", "depth_only"});
    LockDof l;
    l.target = f.id("target");
    l.translation = f.bool3("translation");
    l.rotation = f.bool3("rotation");
    l.depthOnly = f.optBool("depth_only").value_or(false);
    if (l.depthOnly && (r.has("translation") || r.has("rotation"))) {
      req(r, "depth_only").fail("depth_only excludes translation and rotation");
    }
    return l;
  }
  if (type == "copy_lens") {
    r.allowOnly({"type", "seq", "target", "assignment"});
    return CopyLens{f.id("target"), f.optBool("assignment").value_or(false)};
  }
  if (type == "lens_shape") {
    r.allowOnly({"type", "seq", "target", "shape", "size_mm"});
    LensShape l;
    l.target = f.target();
    if (auto v = r.find("shape")) l.shape = v->oneOf(shapeNames(), "shape");
    // Below a tenth of a millimetre a lens shows nothing; the upper bound is the lens limit.
    if (auto v = r.find("size_mm")) l.sizeMm = v->vec3(0.1, limits.maxLensSizeMm);
    if (!l.shape && !l.sizeMm) r.fail("needs shape or size_mm");
    return l;
  }
  req(r, "type").fail("unknown message type " + quoteClient(type));
}

ProtocolError makeError(ErrorCode c, std::string field, std::string message) {
  ProtocolError e;
  e.code = c;
  e.field = std::move(field);
  e.message = std::move(message);
  return e;
}

}  // namespace

ParseResult parseClientDocument(const nlohmann::json& doc, const Limits& limits) {
  ParseResult out;
  if (!doc.is_object()) {
    out.error = makeError(ErrorCode::BadMessage, "", "a message is a JSON object");
    return out;
  }
  const JsonReader r(doc);
  try {
    if (auto s = r.find("seq")) out.seq = s->integer(0);
  } catch (const JsonPathError& e) {
    out.error = makeError(ErrorCode::BadField, e.pointer(), e.what());
    return out;
  }
  if (!r.has("type") || !doc["type"].is_string()) {
    out.error =
        makeError(ErrorCode::BadMessage, "/type", "/type: every message needs a string \"type\"");
    return out;
  }
  const std::string type = doc["type"].get<std::string>();
  bool known = false;
  for (const char* t : kTypeNames) known = known || t == type;
  if (!known) {
    out.error = makeError(ErrorCode::UnknownType, "/type",
                          "/type: unknown message type \"" + type.substr(0, 64) + "\"");
    return out;
  }
  try {
    ClientMessage m;
    m.seq = out.seq;
    m.type = type;
    m.body = parseBody(type, r, limits);
    m.raw = doc;
    out.message = std::move(m);
  } catch (const QuaternionError& e) {
    out.error = makeError(ErrorCode::BadQuaternion, e.pointer(), e.what());
  } catch (const JsonPathError& e) {
    out.error = makeError(ErrorCode::BadField, e.pointer(), e.what());
  } catch (const std::exception& e) {
    out.error = makeError(ErrorCode::BadField, "", e.what());
  }
  return out;
}

ParseResult parseClientMessage(std::string_view text, const Limits& limits) {
  nlohmann::json doc;
  try {
    doc = nlohmann::json::parse(text.begin(), text.end());
  } catch (const std::exception& e) {
    ParseResult out;
    out.error = makeError(ErrorCode::BadJson, "", std::string("not JSON: ") + e.what());
    return out;
  }
  return parseClientDocument(doc, limits);
}

nlohmann::json errorMessage(const ProtocolError& e, std::optional<std::int64_t> seq) {
  // The last guard against an error that echoes its input: whatever built it, an error stays small.
  auto cut = [](const std::string& s, std::size_t n) {
    if (s.size() <= n) return s;
    std::size_t k = n;
    while (k > 0 && (static_cast<unsigned char>(s[k]) & 0xC0u) == 0x80u) --k;
    return s.substr(0, k) + "...";
  };
  nlohmann::json j = {{"type", "error"},
                      {"code", errorCodeName(e.code)},
                      {"field", cut(e.field, kMaxErrorFieldBytes)},
                      {"message", cut(e.message, kMaxErrorMessageBytes)}};
  if (!e.rule.empty()) j["rule"] = e.rule;
  if (seq) j["seq"] = *seq;
  return j;
}

nlohmann::json ackMessage(std::int64_t seq) {
  return {{"type", "ack"}, {"seq", seq}};
}

namespace {

using nlohmann::json;

json vec3(const glm::dvec3& v) {
  return json::array({v.x, v.y, v.z});
}
json bool3(const std::array<bool, 3>& b) {
  return json::array({b[0], b[1], b[2]});
}

template <class T>
void put(json& j, const char* key, const std::optional<T>& v) {
  if (v) j[key] = *v;
}
void putTarget(json& j, const Target& t) {
  put(j, "target", t);
}

struct ToJson {
  json& j;
  void operator()(const Hello& h) const {
    j["protocol"] = h.protocol;
    j["token"] = h.token;
    if (!h.name.empty()) j["name"] = h.name;
  }
  void operator()(const LensPose& p) const {
    putTarget(j, p.target);
    j["position"] = vec3(p.position);
    j["orientation"] = {p.orientation.w, p.orientation.x, p.orientation.y, p.orientation.z};
    if (p.deviceTimeUs != 0) j["device_time_us"] = p.deviceTimeUs;
  }
  void operator()(const LensNudge& n) const {
    putTarget(j, n.target);
    // The parser needs at least one of the two.
    const bool turns = n.rotateRad != glm::dvec3(0.0);
    if (n.translateMm != glm::dvec3(0.0) || !turns) j["translate_mm"] = vec3(n.translateMm);
    if (turns) j["rotate_rad"] = vec3(n.rotateRad);
  }
  void operator()(const SliceScroll& s) const {
    putTarget(j, s.target);
    put(j, "delta", s.delta);
    put(j, "depth", s.depth);
  }
  void operator()(const SetAssignment& a) const {
    putTarget(j, a.target);
    j["region"] = a.region;
    put(j, "mode", a.mode);
    put(j, "dataset", a.dataset);
    put(j, "transfer_function", a.transferFunction);
    put(j, "slice_depth", a.sliceDepth);
    if (a.subvolume) j["subvolume"] = {(*a.subvolume)[0], (*a.subvolume)[1]};
    put(j, "subvolume_from_history", a.subvolumeFromHistory);
    put(j, "chromadepth", a.chromadepth);
    put(j, "shading", a.shading);
  }
  void operator()(const SetPreset& p) const {
    putTarget(j, p.target);
    j["name"] = p.name;
    put(j, "context", p.context);
    put(j, "context_tf", p.contextTf);
    put(j, "focus", p.focus);
    put(j, "focus_tf", p.focusTf);
  }
  void operator()(const TraceSettings& t) const {
    putTarget(j, t.target);
    put(j, "span_s", t.spanS);
    put(j, "paused", t.paused);
    put(j, "enabled", t.enabled);
    put(j, "w_user", t.wUser);
    put(j, "distance_weight", t.distanceWeight);
    put(j, "distance_falloff_mm", t.distanceFalloffMm);
  }
  void operator()(const SliceHistorySettings& h) const {
    putTarget(j, h.target);
    j["span_s"] = h.spanS;
  }
  void operator()(const Sculpt& s) const {
    static constexpr const char* kActions[] = {"save", "undo", "redo", "clear"};
    j["action"] = kActions[static_cast<int>(s.action)];
  }
  void operator()(const CameraSet& c) const {
    j["view"] = c.view;
    put(j, "projection", c.projection);
    if (c.eye) j["eye"] = vec3(*c.eye);
    if (c.target) j["target"] = vec3(*c.target);
    if (c.up) j["up"] = vec3(*c.up);
    put(j, "fov_y_deg", c.fovYDeg);
    put(j, "ortho_height_mm", c.orthoHeightMm);
  }
  void operator()(const ViewportSet& v) const {
    j["view"] = v.view;
    j["width"] = v.width;
    j["height"] = v.height;
  }
  void operator()(const Subscribe& s) const { j["views"] = s.views; }
  void operator()(const TakeControl& c) const { j["target"] = c.target; }
  void operator()(const StoreView& s) const { j["view"] = s.view; }
  void operator()(const ReleaseControl& c) const { j["target"] = c.target; }
  void operator()(const LockDof& l) const {
    j["target"] = l.target;
    if (l.depthOnly) {
      j["depth_only"] = true;
    } else {
      j["translation"] = bool3(l.translation);
      j["rotation"] = bool3(l.rotation);
    }
  }
  void operator()(const LensShape& l) const {
    putTarget(j, l.target);
    if (l.shape) j["shape"] = *l.shape;
    if (l.sizeMm) j["size_mm"] = vec3(*l.sizeMm);
  }
  void operator()(const CopyLens& c) const {
    j["target"] = c.target;
    if (c.assignment) j["assignment"] = true;
  }
};

}  // namespace

nlohmann::json toJson(const Body& body, std::optional<std::int64_t> seq) {
  json j = {{"type", messageTypeName(body)}};
  std::visit(ToJson{j}, body);
  if (seq) j["seq"] = *seq;
  return j;
}

}  // namespace lensroom::protocol
