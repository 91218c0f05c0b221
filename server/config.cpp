#include "server/config.h"

#include <algorithm>
#include <fstream>
#include <ostream>
#include <sstream>

#include "protocol/frame_header.h"
#include "protocol/json_reader.h"
#include "renderer/core/io/dicomweb.h"
#include "server/token.h"

namespace lensroom::server {

ServerConfig configFromJson(const nlohmann::json& doc) {
  ServerConfig c;
  try {
    const JsonReader r(doc);
    r.requireObject();
    r.allowOnly({"listen", "tls", "allowed_origins", "scene", "users", "renderer", "authority",
                 "limits", "memory_budget_mb", "frames", "journal_dir", "journal_retain_segments",
                 "shader_cache_dir", "web_viewer", "patient_info_roles", "dicomweb"});
    if (auto l = r.find("listen")) {
      l->allowOnly({"address", "port"});
      if (auto v = l->find("address")) c.listenAddress = v->string();
      if (auto v = l->find("port")) c.port = static_cast<int>(v->integer(0, 65535));
    }
    if (auto t = r.find("tls")) {
      t->allowOnly({"cert", "key"});
      for (const char* m : {"cert", "key"}) {
        if (!t->has(m)) {
          throw JsonPathError(t->pointer() + "/" + m,
                              "missing: tls needs a certificate (cert) and its private key (key)");
        }
      }
      // Both or neither; whether the files hold a matching pair is checked at start (server/tls.h).
      c.tlsCert = t->at("cert").string();
      if (c.tlsCert.empty()) t->at("cert").fail("must name a PEM certificate file");
      c.tlsKey = t->at("key").string();
      if (c.tlsKey.empty()) t->at("key").fail("must name a PEM private key file");
    }
    if (auto o = r.find("allowed_origins")) {
      for (const auto& e : o->array()) c.allowedOrigins.push_back(e.string());
    }
    if (auto v = r.find("web_viewer")) c.webViewer = v->boolean();
    if (auto w = r.find("dicomweb")) {
      w->allowOnly(
          {"credentials", "store_url", "series_description", "connect_timeout_s", "timeout_s"});
      DicomwebConfig& d = c.dicomweb;
      // A secret from the config or from a file beside it (a mounted secret); never echoed.
      auto secret = [](const JsonReader& e, const char* inline_, const char* file) {
        if (e.has(inline_) && e.has(file)) {
          e.at(file).fail(std::string("give ") + inline_ + " or " + file + ", not both");
        }
        if (auto v = e.find(inline_)) return v->string();
        if (auto v = e.find(file)) {
          std::ifstream in(v->string(), std::ios::binary);
          if (!in) v->fail("cannot read the file it names");
          std::ostringstream bytes;
          bytes << in.rdbuf();
          std::string text = bytes.str();
          while (!text.empty() && (text.back() == '\n' || text.back() == '\r')) text.pop_back();
          if (text.empty()) v->fail("the file it names is empty");
          return text;
        }
        return std::string();
      };
      if (auto list = w->find("credentials")) {
        for (const auto& e : list->array(0, 64)) {
          e.allowOnly({"url_prefix", "user", "password", "password_file", "bearer_token",
                       "bearer_token_file"});
          DicomwebCredential cred;
          cred.urlPrefix = e.at("url_prefix").string();
          if (auto u = e.find("user")) cred.user = u->string();
          cred.password = secret(e, "password", "password_file");
          cred.bearerToken = secret(e, "bearer_token", "bearer_token_file");
          if (cred.user.empty() == cred.bearerToken.empty()) {
            e.fail("a credential needs a user (and its password) or a bearer token, not both");
          }
          if (!cred.user.empty() && cred.password.empty()) {
            e.fail("a user needs a password (or password_file)");
          }
          d.credentials.push_back(std::move(cred));
        }
      }
      if (auto v = w->find("store_url")) {
        d.storeUrl = v->string();
        if (!d.storeUrl.empty()) {
          if (!isDicomwebUrl(d.storeUrl)) v->fail("must be a dicomweb:// or dicomwebs:// URL");
          try {
            parseDicomwebUrl(d.storeUrl);
          } catch (const std::exception& e) {
            v->fail(e.what());
          }
        }
      }
      if (auto v = w->find("series_description")) {
        d.seriesDescription = v->string();
        if (d.seriesDescription.empty() || d.seriesDescription.size() > 64)
          v->fail("1 to 64 characters (a DICOM LO)");
      }
      if (auto v = w->find("connect_timeout_s")) d.connectTimeoutS = v->number(0.1, 600);
      if (auto v = w->find("timeout_s")) d.timeoutS = v->number(1, 86400);
    }
    if (auto v = r.find("patient_info_roles")) {
      c.patientInfoRoles.clear();
      for (const auto& e : v->array(0, 3)) {
        const std::string role = e.oneOf({"radiologist", "surgeon", "observer"}, "role");
        if (std::find(c.patientInfoRoles.begin(), c.patientInfoRoles.end(), role) !=
            c.patientInfoRoles.end())
          e.fail("role \"" + role + "\" listed twice");
        c.patientInfoRoles.push_back(role);
      }
    }
    if (auto v = r.find("scene")) c.scene = v->string();
    if (auto u = r.find("users")) {
      for (const auto& e : u->array()) {
        e.allowOnly({"id", "name", "role", "token", "token_sha256"});
        UserConfig uc;
        uc.id = e.at("id").string();
        if (!protocol::isValidUserId(uc.id))
          e.at("id").fail(protocol::quoteClient(uc.id) + ": " + protocol::kUserIdRule);
        uc.role = e.at("role").oneOf({"radiologist", "surgeon", "observer"}, "role");
        uc.name = e.find("name") ? e.at("name").string() : uc.id;
        if (auto tk = e.find("token")) {
          uc.token = tk->string();
          if (!uc.token.empty() && uc.token.size() < 16)
            tk->fail("a token has at least 16 characters");
        }
        if (auto th = e.find("token_sha256")) {
          if (e.has("token")) th->fail("give token or token_sha256, not both");
          const auto raw = fromHex64(th->string());
          if (!raw)
            th->fail("64 hex digits: the SHA-256 of the token (printf %s TOKEN | sha256sum)");
          uc.tokenSha256 = toHex(*raw);
        }
        c.users.push_back(std::move(uc));
      }
    }
    if (auto v = r.find("renderer")) c.renderer = v->oneOf({"gl", "cpu"}, "renderer");
    if (auto a = r.find("authority")) c.authorityRules = authorityRulesFromJson(*a);
    if (auto l = r.find("limits")) {
      l->allowOnly({"max_message_bytes", "rate_messages_per_s", "rate_burst", "auth_timeout_s",
                    "ping_idle_s", "hangup_idle_s", "max_header_bytes", "max_queued_text_messages",
                    "max_string_bytes", "max_viewport_side", "max_viewport_pixels",
                    "max_trace_poses", "max_sculpt_undo", "control_grace_s", "max_unauthenticated",
                    "max_unauthenticated_per_address"});
      if (auto v = l->find("max_message_bytes"))
        c.maxMessageBytes = static_cast<std::size_t>(v->integer(256, 64 << 20));
      if (auto v = l->find("rate_messages_per_s")) c.rateMessagesPerS = v->number(1.0, 1e6);
      if (auto v = l->find("rate_burst")) c.rateBurst = v->number(1.0, 1e6);
      if (auto v = l->find("auth_timeout_s"))
        c.authTimeoutS = static_cast<int>(v->integer(1, 3600));
      if (auto v = l->find("ping_idle_s")) c.pingIdleS = static_cast<int>(v->integer(1, 65535));
      if (auto v = l->find("hangup_idle_s")) c.hangupIdleS = static_cast<int>(v->integer(1, 65535));
      if (auto v = l->find("max_header_bytes"))
        c.maxHeaderBytes = static_cast<int>(v->integer(1024, 65535));
      if (auto v = l->find("max_queued_text_messages"))
        c.maxQueuedTextMessages = static_cast<std::size_t>(v->integer(8, 1 << 20));
      if (auto v = l->find("max_string_bytes"))
        c.limits.maxStringBytes = static_cast<std::size_t>(v->integer(16, 1 << 20));
      if (auto v = l->find("max_viewport_side"))
        c.limits.maxViewportSide = static_cast<int>(v->integer(16, protocol::kMaxFrameSide));
      SessionLimits& sl = c.sessionLimits;
      if (auto v = l->find("max_viewport_pixels"))
        sl.maxViewportPixels = v->integer(256, std::int64_t{16384} * 16384);
      if (auto v = l->find("max_trace_poses"))
        sl.maxTracePoses = static_cast<std::size_t>(v->integer(1, 100000));
      if (auto v = l->find("max_sculpt_undo"))
        sl.maxSculptUndo = static_cast<std::size_t>(v->integer(0, 100000));
      if (auto v = l->find("control_grace_s"))
        sl.controlGraceUs = secondsToUs(v->number(0.0, 86400.0));
      if (auto v = l->find("max_unauthenticated"))
        c.maxUnauthenticated = static_cast<std::size_t>(v->integer(1, 100000));
      if (auto v = l->find("max_unauthenticated_per_address")) {
        c.maxUnauthenticatedPerAddress = static_cast<std::size_t>(v->integer(1, 100000));
      }
      if (c.hangupIdleS <= c.pingIdleS) l->fail("hangup_idle_s must exceed ping_idle_s");
    }
    if (auto v = r.find("memory_budget_mb"))
      c.memoryBudgetMb = static_cast<std::size_t>(v->integer(16, 1 << 24));
    if (auto f = r.find("frames")) {
      f->allowOnly({"jpeg_quality", "jpeg_subsample", "still_codec", "step",
                    "interactive_step_factor", "interactive_scale", "refine_delay_ms",
                    "animation_fps", "render_threads", "background_builds"});
      if (auto v = f->find("jpeg_quality")) c.jpegQuality = static_cast<int>(v->integer(1, 100));
      if (auto v = f->find("jpeg_subsample")) c.jpegSubsample = v->boolean();
      if (auto v = f->find("still_codec")) {
        const std::string name = v->string();
        if (!parseStillCodec(name, &c.stillCodec))
          v->fail("\"" + name + "\" is not one of jpeg, jpeg100, png");
      }
      if (auto v = f->find("step")) c.step = v->number(0.01, 16.0);
      if (auto v = f->find("interactive_step_factor"))
        c.interactiveStepFactor = v->number(1.0, 16.0);
      if (auto v = f->find("interactive_scale")) c.interactiveScale = v->number(0.05, 1.0);
      if (auto v = f->find("refine_delay_ms"))
        c.refineDelayMs = static_cast<int>(v->integer(0, 60000));
      if (auto v = f->find("animation_fps")) c.animationFps = v->number(1.0, 240.0);
      if (auto v = f->find("render_threads"))
        c.renderThreads = static_cast<int>(v->integer(0, 256));
      if (auto v = f->find("background_builds")) c.backgroundBuilds = v->boolean();
    }
    if (auto v = r.find("shader_cache_dir")) c.shaderCacheDir = v->string();
    if (auto v = r.find("journal_dir")) c.journalDir = v->string();
    if (auto v = r.find("journal_retain_segments"))
      c.journalRetainSegments = static_cast<int>(v->integer(1, 1000));
  } catch (const JsonPathError& e) {
    throw ConfigError(e.what());
  }
  return c;
}

const char* stillCodecName(ServerConfig::StillCodec c) {
  switch (c) {
    case ServerConfig::StillCodec::Jpeg100:
      return "jpeg100";
    case ServerConfig::StillCodec::Png:
      return "png";
    case ServerConfig::StillCodec::Jpeg:
      break;
  }
  return "jpeg";
}

bool parseStillCodec(const std::string& name, ServerConfig::StillCodec* out) {
  using S = ServerConfig::StillCodec;
  for (S k : {S::Jpeg, S::Jpeg100, S::Png}) {
    if (name == stillCodecName(k)) {
      *out = k;
      return true;
    }
  }
  return false;
}

ServerConfig loadConfigFile(const std::filesystem::path& path) {
  std::ifstream in(path);
  if (!in) throw ConfigError(path.string() + ": cannot open");
  nlohmann::json doc;
  try {
    doc = nlohmann::json::parse(in);
  } catch (const std::exception& e) {
    throw ConfigError(path.string() + ": not JSON: " + e.what());
  }
  try {
    return configFromJson(doc);
  } catch (const ConfigError& e) {
    throw ConfigError(path.string() + ": " + e.what());
  }
}

std::vector<SessionUser> sessionUsers(const ServerConfig& c) {
  std::vector<SessionUser> users;
  for (const auto& u : c.users) {
    users.push_back(
        {u.id, u.name, u.role, u.token, u.tokenSha256.empty() ? "" : *fromHex64(u.tokenSha256)});
  }
  return users;
}

void completeUsers(ServerConfig& c, std::ostream& log) {
  if (c.users.empty()) {
    c.users = {{"radiologist", "Radiologist", "radiologist", ""},
               {"surgeon", "Surgeon", "surgeon", ""},
               {"observer", "Observer", "observer", ""}};
  }
  for (auto& u : c.users) {
    if (!u.token.empty() || !u.tokenSha256.empty()) continue;
    u.token = generateToken();
    log << "token for " << u.id << " (" << u.role << "): " << u.token << "\n";
  }
}

}  // namespace lensroom::server
