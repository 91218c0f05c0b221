#include "client/session.h"

#include <arpa/inet.h>

#include <algorithm>
#include <cstdio>
#include <iostream>
#include <limits>

#include "client/png_codec.h"
#include "protocol/json_reader.h"
#include "protocol/messages.h"

namespace lensroom::client {

using nlohmann::json;

namespace {

// Server JSON nested deeper than this is refused while it is parsed, before a deep document
// exists anywhere: copying, dumping or destroying one recurses once per level. The protocol's
// messages nest 6 levels.
constexpr int kMaxServerJsonDepth = 64;

json parseServerJson(const std::string& text) {
  return json::parse(text, [](int depth, json::parse_event_t, json&) {
    if (depth > kMaxServerJsonDepth) {  // 0 at the top level
      throw std::runtime_error("JSON nested deeper than " + std::to_string(kMaxServerJsonDepth) +
                               " levels");
    }
    return true;
  });
}

// The checks below cover every member the client reads, with the type it reads it as, so that
// nothing kept from a server can throw or misbehave later (JsonPathError names the bad member).
template <typename Check>
void optional(const JsonReader& r, const char* key, Check check) {
  if (auto m = r.find(key); m && !m->raw().is_null()) check(*m);
}
void isString(const JsonReader& r) {
  r.string();
}
void isObject(const JsonReader& r) {
  r.requireObject();
}
void isViewId(const JsonReader& r) {
  r.integer(0, std::numeric_limits<std::uint32_t>::max());
}

void checkState(const JsonReader& s) {
  s.requireObject();
  for (const JsonReader& u : s.at("users").array()) {
    u.requireObject();
    u.at("id").string();
    for (const char* k : {"name", "role", "controller"}) optional(u, k, isString);
    optional(u, "connected", [](const JsonReader& b) { b.boolean(); });
    optional(u, "view", isViewId);  // null: a user without a view (an observer)
    for (const char* k : {"lens", "locks", "regions", "trace", "camera", "viewport"})
      optional(u, k, isObject);
  }
  optional(s, "birdseye", isObject);
}

void checkWelcome(const JsonReader& w) {
  const JsonReader you = w.at("you");
  you.at("id").string();
  you.at("role").string();
  optional(you, "name", isString);
  const JsonReader view = you.at("view");  // present, null for a user without a view
  if (!view.raw().is_null()) isViewId(view);
  for (const JsonReader& v : w.at("views").array()) {
    isViewId(v.at("id"));
    v.at("name").string();
  }
  optional(w, "presets", [](const JsonReader& a) {
    for (const JsonReader& p : a.array()) p.string();
  });
  optional(w, "state", checkState);
}

void checkError(const JsonReader& e) {
  e.at("code").string();
  optional(e, "message", isString);
  optional(e, "seq", [](const JsonReader& n) { n.integer(); });
}

}  // namespace

json checkServerMessage(const std::string& text, std::string* type) {
  json j;
  try {
    j = parseServerJson(text);
  } catch (const std::exception& e) {
    throw std::runtime_error(std::string("not JSON: ") + e.what());
  }
  const JsonReader r(j);
  *type = r.at("type").string();
  if (*type == "welcome") checkWelcome(r);
  if (*type == "state") checkState(r);
  if (*type == "error") checkError(r);
  return j;
}

std::optional<ServerUrl> parseServerUrl(const std::string& url, std::string* why) {
  auto fail = [&](const std::string& w) -> std::optional<ServerUrl> {
    if (why) *why = w;
    return std::nullopt;
  };
  ServerUrl u;
  std::string rest;
  if (url.rfind("ws://", 0) == 0) {
    rest = url.substr(5);
  } else if (url.rfind("wss://", 0) == 0) {
    u.tls = true;
    u.port = 443;
    rest = url.substr(6);
  } else {
    return fail("the server URL must start with ws:// or wss:// (" + url + ")");
  }
  const auto slash = rest.find('/');
  const std::string authority = rest.substr(0, slash);
  u.path = slash == std::string::npos ? "/" : rest.substr(slash);
  if (!u.tls) u.port = 8610;
  std::optional<std::string> port;
  if (!authority.empty() && authority[0] == '[') {
    // An IPv6 literal (RFC 3986): "[address]", then optionally ":port".
    const auto close = authority.find(']');
    if (close == std::string::npos) return fail("no closing ] after the IPv6 address in " + url);
    u.host = authority.substr(1, close - 1);
    const std::string after = authority.substr(close + 1);
    if (!after.empty() && after[0] != ':')
      return fail("expected :port after the IPv6 address in " + url);
    if (!after.empty()) port = after.substr(1);
    in6_addr a{};
    const std::string address = u.host.substr(0, u.host.find('%'));  // without a zone ("%eth0")
    if (u.host.empty()) return fail("no host in " + url);
    if (::inet_pton(AF_INET6, address.c_str(), &a) != 1)
      return fail("not an IPv6 address: " + u.host);
  } else {
    const auto colon = authority.find(':');
    if (colon != std::string::npos) port = authority.substr(colon + 1);
    u.host = authority.substr(0, colon);
    if (u.host.empty()) return fail("no host in " + url);
  }
  if (port) {
    const std::string& p = *port;
    if (p.empty() || p.size() > 5 || p.find_first_not_of("0123456789") != std::string::npos) {
      return fail("not a port number: " + p);
    }
    u.port = std::stoi(p);
    if (u.port < 1 || u.port > 65535) return fail("not a port number: " + p);
  }
  return u;
}

ClientSession::ClientSession(SessionOptions options) : options_(std::move(options)) {}

ClientSession::~ClientSession() {
  if (pending_.valid()) pending_.wait();  // the attempt ends within connectTimeout
  if (conn_) conn_->close();
}

void ClientSession::log(const std::string& s) const {
  if (options_.log) {
    options_.log(s);
  } else {
    std::cerr << "lensroom-client: " << s << "\n";
  }
}

void ClientSession::startConnect() {
  WsOptions o;
  o.host = options_.url.host;
  o.port = options_.url.port;
  o.path = options_.url.path;
  o.tls = options_.url.tls;
  o.caFile = options_.caFile;
  auto err = std::make_shared<std::string>();
  pendingError_ = err;
  const auto timeout = options_.connectTimeout;
  pending_ = std::async(std::launch::async,
                        [o, timeout, err] { return WsConnection::connect(o, timeout, err.get()); });
  link_ = Link::Connecting;
}

void ClientSession::disconnected(const std::string& why) {
  if (conn_) conn_->close();
  conn_.reset();
  welcome_ = json();
  if (link_ == Link::Refused) return;
  const auto delay =
      std::min(options_.backoffMax, options_.backoffInitial * (1 << std::min(failures_, 16)));
  ++failures_;
  nextAttempt_ = Clock::now() + delay;
  link_ = Link::Waiting;
  linkWhy_ = why;
  log("disconnected (" + why + "); next attempt in " + std::to_string(delay.count()) + " ms");
}

void ClientSession::poll(std::chrono::milliseconds wait) {
  if (link_ == Link::Waiting && !conn_ && !pending_.valid() && Clock::now() >= nextAttempt_)
    startConnect();
  if (pending_.valid() &&
      pending_.wait_for(std::chrono::milliseconds(0)) == std::future_status::ready) {
    conn_ = pending_.get();
    if (!conn_) {
      disconnected("cannot connect to " + options_.url.host + ":" +
                   std::to_string(options_.url.port) + ": " + *pendingError_);
    } else {
      link_ = Link::Authenticating;
      sendRaw(protocol::toJson(protocol::Hello{.token = options_.token, .name = options_.name}));
    }
  }
  if (!conn_) return;
  auto first = wait;
  while (auto m = conn_->receive(first)) {
    first = std::chrono::milliseconds(0);
    onMessage(*m);
    if (!conn_) return;
  }
  if (!conn_->open()) {
    // Drain what arrived before the close (an error naming the reason) before giving up.
    while (auto m = conn_->receive(std::chrono::milliseconds(0))) onMessage(*m);
    const int code = conn_ ? conn_->closeCode() : 0;
    disconnected("connection closed, code " + std::to_string(code));
  }
}

void ClientSession::sendRaw(const json& j) {
  if (conn_) conn_->sendText(j.dump());
}

std::int64_t ClientSession::send(json message) {
  if (!conn_ || link_ != Link::Connected) return -1;
  const std::int64_t s = seq_++;
  message["seq"] = s;
  sentAt_[s] = Clock::now();
  while (sentAt_.size() > 1024) sentAt_.erase(sentAt_.begin());
  sendRaw(message);
  return s;
}

void ClientSession::setSubscription(std::vector<std::string> views) {
  options_.views = std::move(views);
  if (link_ == Link::Connected) send(protocol::toJson(protocol::Subscribe{options_.views}));
}

void ClientSession::setViewport(const std::string& view, int width, int height) {
  // What a server allows by default (its config may allow up to protocol::kMaxFrameSide).
  const int side = protocol::Limits{}.maxViewportSide;
  width = std::clamp(width, 1, side);
  height = std::clamp(height, 1, side);
  auto& vp = viewports_[view];
  if (vp == std::make_pair(width, height)) return;
  vp = {width, height};
  if (link_ == Link::Connected) send(protocol::toJson(protocol::ViewportSet{view, width, height}));
}

std::string ClientSession::linkText() const {
  switch (link_) {
    case Link::Connecting:
      return "connecting to " + options_.url.host + ":" + std::to_string(options_.url.port);
    case Link::Authenticating:
      return "authenticating";
    case Link::Connected:
      return "connected";
    case Link::Refused:
      return "refused: " + linkWhy_;
    case Link::Waiting: {
      const double left = std::chrono::duration<double>(nextAttempt_ - Clock::now()).count();
      char buf[32];
      std::snprintf(buf, sizeof(buf), "%.1f", std::max(0.0, left));
      return "disconnected (" + linkWhy_ + "), retry in " + buf + " s";
    }
  }
  return "";
}

void ClientSession::onMessage(const WsMessage& m) {
  // Whatever the server sends, the client carries on: a member of the wrong type is logged.
  try {
    if (m.binary) {
      onFrame(m.data);
    } else {
      onText(m.text());
    }
  } catch (const std::exception& e) {
    log(std::string("malformed server message ignored: ") + e.what());
  }
}

void ClientSession::badMessage(const std::string& why) {
  ++badMessages_;
  lastError_ = "bad server message: " + why;
  lastErrorAt_ = Clock::now();
  log(lastError_ + " (ignored)");
}

void ClientSession::onText(const std::string& text) {
  json j;
  std::string type;
  try {
    j = checkServerMessage(text, &type);
  } catch (const std::exception& e) {
    badMessage((type.empty() ? std::string() : type + " ") + e.what());
    return;
  }
  if (type == "welcome") {
    onWelcome(j);
  } else if (type == "state") {
    state_ = std::move(j);
  } else if (type == "error") {
    ++errorsReceived_;
    const std::string code = j["code"].get<std::string>();
    const auto message = j.find("message");  // checkError() held it to a string when present
    lastError_ =
        code + ": " + (message != j.end() ? message->get_ref<const std::string&>() : std::string());
    lastErrorAt_ = Clock::now();
    log("server error " + lastError_ + (j.contains("seq") ? " (seq " + j["seq"].dump() + ")" : ""));
    if (code == "bad_token" || code == "bad_version") {
      link_ = Link::Refused;
      linkWhy_ = lastError_;
    }
  }
  if (type == "stored") {
    auto member = [&](const char* k) {
      const auto it = j.find(k);
      return it != j.end() && it->is_string() ? it->get<std::string>() : std::string("?");
    };
    lastStored_ = "stored " + member("view") + " in the PACS (" + member("sop_instance_uid") + ")";
    lastStoredAt_ = Clock::now();
    log(lastStored_);
  }
  // ack: nothing to do (discrete inputs show their effect in the next state).
}

void ClientSession::onWelcome(const json& w) {
  // Checked by checkWelcome(): "you" and "views" are there with the types read below.
  welcome_ = w;
  state_ = w.contains("state") && w["state"].is_object() ? w["state"] : json::object();
  link_ = Link::Connected;
  failures_ = 0;
  ++connects_;
  frames_.clear();  // view ids belong to this welcome
  log("connected as " + selfId() + " (" + welcome_["you"]["role"].get<std::string>() + ")");
  // Restore what this client had set up: viewports first, so the first frames have the right size.
  for (const auto& [view, vp] : viewports_) {
    send(protocol::toJson(protocol::ViewportSet{view, vp.first, vp.second}));
  }
  send(protocol::toJson(protocol::Subscribe{options_.views}));
}

void ClientSession::onFrame(const std::vector<std::uint8_t>& data) {
  std::size_t offset = 0;
  std::string why;
  const auto h = protocol::decodeFrameHeader(data.data(), data.size(), &offset, &why);
  if (!h) {
    ++decodeFailures_;
    log("frame dropped: " + why);
    return;
  }
  DecodedImage img;
  if (h->codec != protocol::Codec::Jpeg && h->codec != protocol::Codec::Png) {
    ++decodeFailures_;
    log("frame dropped: unknown codec " + std::to_string(static_cast<int>(h->codec)));
    return;
  }
  if (h->width < 1 || h->height < 1 || h->width > protocol::kMaxFrameSide ||
      h->height > protocol::kMaxFrameSide) {
    ++decodeFailures_;
    log("frame dropped: " + std::to_string(h->width) + "x" + std::to_string(h->height) +
        " pixels (1.." + std::to_string(protocol::kMaxFrameSide) + " per side)");
    return;
  }
  // The decoders check the image's own size against the header's before they allocate anything.
  const std::uint8_t* payload = data.data() + offset;
  const std::size_t bytes = data.size() - offset;
  const bool decoded = h->codec == protocol::Codec::Png
                           ? decodePng(payload, bytes, img, &why, h->width, h->height)
                           : decoder_.decode(payload, bytes, img, &why, h->width, h->height);
  if (!decoded) {
    ++decodeFailures_;
    log("frame of view " + std::to_string(h->viewId) + " dropped: " + why);
    return;
  }
  const auto now = Clock::now();
  ++framesReceived_;
  ViewFrame& f = frames_[h->viewId];
  f.header = *h;
  f.image = std::move(img);
  f.received = now;
  ++f.count;
  f.recent.push_back(now);
  while (!f.recent.empty() && now - f.recent.front() > std::chrono::seconds(1))
    f.recent.pop_front();
  // Latency: from sending input `seq` to the first frame that includes it.
  if (h->lastInputSeq > latencySeq_) {
    const auto it = sentAt_.find(h->lastInputSeq);
    if (it != sentAt_.end()) {
      latencyMs_ = std::chrono::duration<double, std::milli>(now - it->second).count();
    }
    latencySeq_ = h->lastInputSeq;
    sentAt_.erase(sentAt_.begin(), sentAt_.upper_bound(h->lastInputSeq));
  }
}

// The accessors read through find(): operator[] on a const json with a missing key is undefined.
namespace {
const json* memberOf(const json& j, const char* key) {
  if (!j.is_object()) return nullptr;
  const auto it = j.find(key);
  return it == j.end() ? nullptr : &*it;
}
std::string stringOf(const json& j, const char* key) {
  const json* m = memberOf(j, key);
  return m && m->is_string() ? m->get<std::string>() : "";
}
std::optional<std::uint32_t> viewIdOf(const json& j, const char* key) {
  const json* m = memberOf(j, key);
  if (m && m->is_number_unsigned() &&
      m->get<std::uint64_t>() <= std::numeric_limits<std::uint32_t>::max()) {
    return m->get<std::uint32_t>();
  }
  return std::nullopt;
}
const json& arrayOf(const json& j, const char* key) {
  static const json kNone = json::array();
  const json* m = memberOf(j, key);
  return m && m->is_array() ? *m : kNone;
}
}  // namespace

std::string ClientSession::selfId() const {
  const json* you = memberOf(welcome_, "you");
  return you ? stringOf(*you, "id") : "";
}

std::optional<std::uint32_t> ClientSession::viewId(const std::string& name) const {
  if (welcome_.is_null()) return std::nullopt;
  if (name == "self") {
    const json* you = memberOf(welcome_, "you");
    return you ? viewIdOf(*you, "view") : std::nullopt;
  }
  for (const auto& v : arrayOf(welcome_, "views")) {
    if (stringOf(v, "name") == name) {
      if (auto id = viewIdOf(v, "id")) return id;
    }
  }
  // Views of users who joined after the welcome: their user entry in the state names the view.
  for (const auto& u : arrayOf(state_, "users")) {
    if (stringOf(u, "id") == name) {
      if (auto id = viewIdOf(u, "view")) return id;
    }
  }
  return std::nullopt;
}

std::string ClientSession::viewName(std::uint32_t id) const {
  if (welcome_.is_null()) return "";
  for (const auto& v : arrayOf(welcome_, "views")) {
    if (viewIdOf(v, "id") == id) return stringOf(v, "name");
  }
  return "view " + std::to_string(id);
}

const ViewFrame* ClientSession::frame(std::uint32_t viewId) const {
  const auto it = frames_.find(viewId);
  return it == frames_.end() ? nullptr : &it->second;
}

double ClientSession::fps(std::uint32_t viewId) const {
  const ViewFrame* f = frame(viewId);
  if (!f) return 0.0;
  const auto now = Clock::now();
  double n = 0;
  for (const auto& t : f->recent) n += (now - t <= std::chrono::seconds(1)) ? 1 : 0;
  return n;
}

}  // namespace lensroom::client
