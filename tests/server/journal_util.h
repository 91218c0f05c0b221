#pragma once
// Test support for journals: a writer that records a scripted session exactly as the server does
// (every input validated, applied to a live Session at its time and appended only when accepted),
// and the scenarios whose journals are kept under tests/journals/.
#include <algorithm>
#include <filesystem>
#include <fstream>
#include <string>
#include <vector>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "server/default_scene.h"
#include "server/durable.h"
#include "server/journal.h"

namespace lensroom::test {

// The users of every test journal (tokens only matter to a live server).
inline server::ServerConfig journalConfig() {
  server::ServerConfig c;
  c.port = 0;
  c.users = {{"rad", "Radiologist", "radiologist", "token-radiologist-0001"},
             {"sur", "Surgeon", "surgeon", "token-surgeon-00000001"},
             {"obs", "Observer", "observer", "token-observer-0000001"}};
  c.renderer = "cpu";
  c.step = 0.5;
  c.jpegQuality = 95;
  c.jpegSubsample = false;
  c.refineDelayMs = 50;
  c.renderThreads = 1;
  return c;
}
// A 16^3 phantom seen at 48x48: every replay test stays fast.
inline Scene journalScene() {
  return server::builtinScene(16, 48);
}

class ScriptWriter {
 public:
  explicit ScriptWriter(const std::filesystem::path& path)
      : path_(path), session_(server::sessionForConfig(journalConfig(), journalScene())) {
    std::filesystem::remove(path);
    std::vector<server::SessionUser> users;
    for (const auto& u : journalConfig().users) users.push_back({u.id, u.name, u.role, u.token});
    writer_.emplace(server::JournalWriter::create(
        path, 0, server::journalHeaderJson(journalScene(), ".", users, journalConfig())));
  }
  // Validates and applies `msg` as `user` at `t`; the test fails if it is refused.
  void input(TimeUs t, const std::string& user, const nlohmann::json& msg) {
    const auto parsed = protocol::parseClientMessage(msg.dump());
    ASSERT_TRUE(parsed.message) << msg.dump() << ": " << parsed.error.message;
    const auto r = session_.apply(user, parsed.message->body, t);
    ASSERT_TRUE(r.ok()) << msg.dump() << ": " << r.error->message;
    writer_->append(server::RecordKind::Input, t, user, parsed.message->raw.dump(),
                    server::isDurableInput(parsed.message->body));
  }
  const server::Session& session() const { return session_; }
  void close() { writer_.reset(); }

 private:
  std::filesystem::path path_;
  server::Session session_;
  std::optional<server::JournalWriter> writer_;
};

inline nlohmann::json pose(double x, double y, double z) {
  return {{"type", "lens_pose"}, {"position", {x, y, z}}, {"orientation", {1, 0, 0, 0}}};
}

// The scenarios (README "Journal and replay"); each writes one journal.
inline void writeMeeting(ScriptWriter& w) {
  w.input(100'000, "rad", {{"type", "subscribe"}, {"views", {"self", "birdseye", "sur"}}});
  w.input(200'000, "rad", pose(-2, 0, 0));
  w.input(300'000, "rad", {{"type", "take_control"}, {"target", "sur"}, {"seq", 1}});
  w.input(400'000, "rad", {{"type", "lock"}, {"target", "sur"}, {"depth_only", true}, {"seq", 2}});
  w.input(500'000, "rad", {{"type", "lens_nudge"}, {"target", "sur"}, {"translate_mm", {0, 0, 3}}});
  w.input(600'000, "rad",
          {{"type", "set_assignment"},
           {"target", "sur"},
           {"region", "focus"},
           {"mode", "slice"},
           {"seq", 3}});
  w.input(700'000, "sur", {{"type", "slice_scroll"}, {"depth", 0.25}});
  w.input(800'000, "rad", {{"type", "copy_lens"}, {"target", "sur"}, {"seq", 4}});
}
inline void writeSubvolume(ScriptWriter& w) {
  w.input(100'000, "rad", {{"type", "set_preset"}, {"name", "focus-subvolume"}, {"seq", 1}});
  for (int i = 0; i <= 10; ++i)
    w.input(200'000 + i * 50'000, "rad", {{"type", "slice_scroll"}, {"depth", 0.2 + 0.05 * i}});
}
inline void writeTrace(ScriptWriter& w) {
  w.input(100'000, "rad", {{"type", "set_preset"}, {"name", "focus-driven-context"}, {"seq", 1}});
  w.input(150'000, "rad", {{"type", "trace"}, {"span_s", 1.0}, {"seq", 2}});
  for (int i = 0; i <= 10; ++i) w.input(200'000 + i * 100'000, "rad", pose(-4 + 0.8 * i, 0, 0));
}
inline void writeSculpt(ScriptWriter& w) {
  w.input(100'000, "rad", {{"type", "set_preset"}, {"name", "arbitrary-focus"}, {"seq", 1}});
  w.input(200'000, "rad", pose(-3, 0, 0));
  w.input(300'000, "rad", {{"type", "sculpt"}, {"action", "save"}, {"seq", 2}});
  w.input(400'000, "rad", pose(3, 0, 0));
  w.input(500'000, "rad", {{"type", "sculpt"}, {"action", "save"}, {"seq", 3}});
  w.input(600'000, "rad", {{"type", "sculpt"}, {"action", "undo"}, {"seq", 4}});
  w.input(700'000, "rad", {{"type", "sculpt"}, {"action", "redo"}, {"seq", 5}});
  w.input(800'000, "rad", pose(0, 0, 40));  // the lens leaves: the carved region is what shows
  w.input(900'000, "rad",
          {{"type", "set_assignment"},
           {"region", "sculpt"},
           {"mode", "volume"},
           {"dataset", "head"},
           {"transfer_function", "warm"},
           {"seq", 6}});  // reveal what was carved
}
inline void writeInner(ScriptWriter& w) {
  w.input(100'000, "rad", {{"type", "set_preset"}, {"name", "inner-exploration"}, {"seq", 1}});
  w.input(200'000, "rad", pose(0, 0, 0));
  w.input(300'000, "rad",
          {{"type", "camera"},
           {"eye", {0, -3, 0}},
           {"target", {0, 5, 0}},
           {"up", {0, 0, 1}},
           {"projection", "perspective"},
           {"fov_y_deg", 60}});
  w.input(400'000, "rad", {{"type", "lens_nudge"}, {"rotate_rad", {0, 0.3, 0}}});
  w.input(500'000, "rad", {{"type", "lens_nudge"}, {"translate_mm", {0, 0, 1.5}}});
}

struct Scenario {
  const char* name;
  void (*write)(ScriptWriter&);
};
inline const std::vector<Scenario>& scenarios() {
  static const std::vector<Scenario> s = {{"meeting", writeMeeting},
                                          {"subvolume", writeSubvolume},
                                          {"trace", writeTrace},
                                          {"sculpt", writeSculpt},
                                          {"inner", writeInner}};
  return s;
}

inline std::filesystem::path sourceDir() {
  const char* e = std::getenv("LENSROOM_SOURCE_DIR");
  return e ? std::filesystem::path(e) : std::filesystem::current_path();
}
inline std::filesystem::path journalsDir() {
  return sourceDir() / "tests/journals";
}

inline std::string readBytes(const std::filesystem::path& p) {
  std::ifstream in(p, std::ios::binary | std::ios::ate);
  std::string s(static_cast<std::size_t>(std::max<std::streamoff>(0, in.tellg())), '\0');
  in.seekg(0);
  in.read(s.data(), static_cast<std::streamsize>(s.size()));
  return s;
}
inline void writeBytes(const std::filesystem::path& p, const std::string& b) {
  std::ofstream(p, std::ios::binary) << b;
}

inline std::filesystem::path tempDir(const std::string& name) {
  auto d = std::filesystem::temp_directory_path() /
           ("lensroom-" + name + "-" + std::to_string(::getpid()));
  std::filesystem::remove_all(d);
  std::filesystem::create_directories(d);
  return d;
}

}  // namespace lensroom::test
