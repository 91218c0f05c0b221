// No view waits for another view's shader build. The server asks its renderer prepare() before
// each frame; a frame that is not ready is drawn by the CPU reference as a preview (interactive
// quality, flag kFramePreview) and drawn again, at full quality, when the renderer says a build
// finished. A renderer whose build the test controls (SlowBuilds, a fake of the build timing
// only: frames come from the real reference) makes the order deterministic; the last test runs
// the real GL raycaster with its builder thread.
#include <gtest/gtest.h>

#include <algorithm>
#include <atomic>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <mutex>
#include <set>
#include <thread>

#include "renderer/gl/egl_context.h"
#include "tests/server/ws_test_util.h"
#include "tests/support/test_support.h"

namespace lensroom::test {
namespace {

struct BuildState {
  std::mutex mutex;
  bool built = false;
  std::function<void()> onBuilt;
  std::atomic<int> surgeonRenders{0}, refusals{0}, prefetches{0};
  // The radiologist's focus mode and trace switch in each prefetched frame (guarded by mutex).
  std::vector<std::pair<std::string, bool>> radiologistPrefetched;

  void finish() {
    std::function<void()> f;
    {
      std::lock_guard<std::mutex> lock(mutex);
      built = true;
      f = onBuilt;
    }
    ASSERT_TRUE(f) << "the server set no onBuilt callback";
    f();
  }
};

// The surgeon's frames need a "build" that finishes only when the test says so.
class SlowBuilds final : public Renderer {
 public:
  explicit SlowBuilds(std::shared_ptr<BuildState> s) : state_(std::move(s)) {}
  std::string name() const override { return "slow-builds"; }
  bool prepare(const FrameSnapshot& s, const RenderSettings&) override {
    std::lock_guard<std::mutex> lock(state_->mutex);
    if (s.userId != "sur" || state_->built) return true;
    ++state_->refusals;
    return false;
  }
  void prefetch(const FrameSnapshot& s, const RenderSettings&) override {
    ++state_->prefetches;
    if (const User* rad = s.scene->findUser("rad")) {
      std::lock_guard<std::mutex> lock(state_->mutex);
      state_->radiologistPrefetched.emplace_back(modeName(rad->regions[Region::Focus].mode),
                                                 rad->lensHistory.enabled);
    }
  }
  void setOnBuilt(std::function<void()> f) override {
    std::lock_guard<std::mutex> lock(state_->mutex);
    state_->onBuilt = std::move(f);
  }
  RenderResult render(const FrameSnapshot& s, const RenderSettings& st) override {
    if (s.userId == "sur") ++state_->surgeonRenders;
    return reference_.render(s, st);
  }

 private:
  std::shared_ptr<BuildState> state_;
  ReferenceRenderer reference_;
};

bool has(const Frame& f, std::uint32_t flag) {
  return (f.header.flags & flag) != 0;
}

TEST(BackgroundBuilds, AViewWhoseBuildIsSlowGetsPreviewsAndNoOtherViewWaits) {
  auto state = std::make_shared<BuildState>();
  auto srv = startServer(testConfig(), [state] { return std::make_unique<SlowBuilds>(state); });
  TestClient rad(srv->port()), sur(srv->port());
  rad.hello("token-radiologist-0001");
  sur.hello("token-surgeon-00000001");
  sur.send({{"type", "subscribe"}, {"views", {"self"}}, {"seq", 1}});
  rad.send({{"type", "subscribe"}, {"views", {"self"}}, {"seq", 1}});
  // The surgeon sees the view at once, as a preview at interactive quality (16 of 32 pixels).
  const auto preview = sur.waitFrame([](const Frame& f) { return f.header.viewId == 2; });
  ASSERT_TRUE(preview);
  EXPECT_TRUE(has(*preview, protocol::kFramePreview));
  EXPECT_FALSE(has(*preview, protocol::kFrameFullQuality));
  EXPECT_EQ(preview->header.width, 16);
  // Meanwhile the radiologist moves and every move is drawn, none of them as a preview.
  for (int seq = 2; seq < 6; ++seq) {
    rad.send({{"type", "lens_nudge"}, {"translate_mm", {0, 0, 1}}, {"seq", seq}});
    const auto f = rad.waitFrame(
        [&](const Frame& x) { return x.header.viewId == 1 && x.header.lastInputSeq == seq; });
    ASSERT_TRUE(f) << "seq " << seq;
    EXPECT_FALSE(has(*f, protocol::kFramePreview));
  }
  // Until the build is done the surgeon's view costs nothing more: no frame, no render loop.
  EXPECT_FALSE(sur.waitFrame([](const Frame& f) { return f.header.viewId == 2; }, 500ms));
  EXPECT_EQ(state->surgeonRenders.load(), 0);
  const int refusals = state->refusals.load();
  EXPECT_GE(refusals, 1);
  // Built: the view renders again by itself, at full quality, through the renderer.
  state->finish();
  const auto full = sur.waitFrame([](const Frame& f) { return f.header.viewId == 2; });
  ASSERT_TRUE(full);
  EXPECT_TRUE(has(*full, protocol::kFrameFullQuality));
  EXPECT_FALSE(has(*full, protocol::kFramePreview));
  EXPECT_EQ(full->header.width, 32);
  EXPECT_GE(state->surgeonRenders.load(), 1);
  const server::ServerStats stats = srv->stats();
  EXPECT_GE(stats.previewFrames, 1u);
  EXPECT_EQ(stats.rendersFailed, 0u);
  // At start the server prefetched what its views and presets can reach.
  EXPECT_GT(state->prefetches.load(), 0);
}

// Compile before anyone asks, one step ahead: after a change the server prefetches the next steps
// from the new state. Here the radiologist's focus goes to another mode, and the server then
// prefetches that mode with the trace switched, a state two steps from the start that the
// prefetch at start does not reach.
TEST(BackgroundBuilds, AChangePrefetchesTheNextStepsFromTheNewState) {
  auto state = std::make_shared<BuildState>();
  state->built = true;  // no frame waits for a build
  auto srv = startServer(testConfig(), [state] { return std::make_unique<SlowBuilds>(state); });
  TestClient rad(srv->port());
  rad.hello("token-radiologist-0001");
  rad.send({{"type", "subscribe"}, {"views", {"self"}}, {"seq", 1}});
  ASSERT_TRUE(rad.waitFrame([](const Frame& f) { return f.header.viewId == 1; }));
  auto prefetched = [&] {
    std::lock_guard<std::mutex> lock(state->mutex);
    return state->radiologistPrefetched;
  };
  // The prefetch at start: the views as they stand first, then every user's next steps.
  int stable = 0, last = -1;
  for (int i = 0; i < 500 && stable < 20; ++i) {
    const int n = state->prefetches.load();
    stable = n > 0 && n == last ? stable + 1 : 0;
    last = n;
    std::this_thread::sleep_for(10ms);
  }
  const auto atStart = prefetched();
  ASSERT_FALSE(atStart.empty());
  const auto [mode, trace] = atStart.front();
  std::string next;
  for (const std::string& m : protocol::modeNames()) {
    if (m != mode &&
        std::find(atStart.begin(), atStart.end(), std::make_pair(m, !trace)) == atStart.end()) {
      next = m;
      break;
    }
  }
  ASSERT_FALSE(next.empty()) << "every mode with the trace switched was prefetched at start";
  rad.send({{"type", "set_assignment"}, {"region", "focus"}, {"mode", next}, {"seq", 2}});
  ASSERT_TRUE(rad.waitFrame(
      [](const Frame& f) { return f.header.viewId == 1 && f.header.lastInputSeq == 2; }));
  bool reached = false;
  for (int i = 0; i < 1000 && !reached; ++i) {
    const auto now = prefetched();
    reached = std::find(now.begin(), now.end(), std::make_pair(next, !trace)) != now.end();
    if (!reached) std::this_thread::sleep_for(10ms);
  }
  EXPECT_TRUE(reached) << "focus " << next << " with the trace " << (trace ? "off" : "on")
                       << " was never prefetched";
}

// A preview is drawn on a thread of its own: while a large one is drawn, the render thread goes on
// with the other views. The surgeon's first frame is a preview at 700x700 (seconds for the CPU
// reference on one thread); each of three radiologist moves sent meanwhile is drawn before it
// arrives. With previews on the render thread the preview came first.
TEST(BackgroundBuilds, APreviewBeingDrawnHoldsUpNoOtherView) {
  auto state = std::make_shared<BuildState>();
  auto srv = startServer(testConfig(), [state] { return std::make_unique<SlowBuilds>(state); });
  TestClient rad(srv->port()), sur(srv->port());
  rad.hello("token-radiologist-0001");
  sur.hello("token-surgeon-00000001");
  rad.send({{"type", "subscribe"}, {"views", {"self"}}, {"seq", 1}});
  ASSERT_TRUE(rad.waitFrame([](const Frame& f) { return f.header.viewId == 1; }));
  sur.send({{"type", "viewport"}, {"width", 1400}, {"height", 1400}, {"seq", 1}});
  sur.send({{"type", "subscribe"}, {"views", {"self"}}, {"seq", 2}});
  // The surgeon's preview is being drawn once the server has refused the surgeon's frame.
  for (int i = 0; i < 1000 && state->refusals.load() == 0; ++i) std::this_thread::sleep_for(10ms);
  ASSERT_GE(state->refusals.load(), 1);
  auto previewArrived = [&] {
    while (sur.pump(1ms)) {
    }
    return std::any_of(sur.frames.begin(), sur.frames.end(),
                       [](const Frame& f) { return f.header.viewId == 2; });
  };
  for (int seq = 2; seq < 5; ++seq) {
    rad.send({{"type", "lens_nudge"}, {"translate_mm", {0, 0, 1}}, {"seq", seq}});
    const auto f = rad.waitFrame(
        [&](const Frame& x) { return x.header.viewId == 1 && x.header.lastInputSeq == seq; });
    ASSERT_TRUE(f) << "seq " << seq;
    EXPECT_FALSE(previewArrived()) << "the preview arrived before move " << seq << " was drawn";
  }
  const auto preview =
      sur.waitFrame([](const Frame& f) { return f.header.viewId == 2; }, std::chrono::minutes(2));
  ASSERT_TRUE(preview);
  EXPECT_TRUE(has(*preview, protocol::kFramePreview));
  EXPECT_EQ(preview->header.width, 700);
}

// The real GL raycaster behind the server, with its builder thread: whatever the state of the
// driver's shader cache, every subscribed view ends in a full-quality frame without further input.
TEST(BackgroundBuilds, GlServerEndsEveryViewInAFullQualityFrame) {
  try {
    gl::EglContext::create();
  } catch (const gl::EglError& e) {
    if (inCi()) FAIL() << "CI=true and no EGL context: " << e.what();
    GTEST_SKIP() << "no EGL here: " << e.what();
  }
  // And with background builds off ("frames": {"background_builds": false}): no previews, every
  // first frame builds on the render thread.
  for (bool background : {true, false}) {
    SCOPED_TRACE(background ? "background builds" : "no background builds");
    server::ServerConfig c = testConfig();
    c.renderer = "gl";
    c.backgroundBuilds = background;
    auto srv = startServer(c, server::rendererFactoryFor(c));
    TestClient rad(srv->port());
    rad.hello("token-radiologist-0001");
    rad.send({{"type", "subscribe"}, {"views", {"self", "birdseye"}}, {"seq", 1}});
    std::set<std::uint32_t> fullViews;
    const auto both = rad.waitFrame(
        [&](const Frame& f) {
          EXPECT_FALSE(has(f, protocol::kFramePreview) && has(f, protocol::kFrameFullQuality));
          if (has(f, protocol::kFrameFullQuality)) fullViews.insert(f.header.viewId);
          return fullViews.size() == 2;
        },
        std::chrono::minutes(5));
    ASSERT_TRUE(both) << fullViews.size() << " of 2 views reached a full-quality frame";
    EXPECT_EQ(srv->stats().rendersFailed, 0u);
    if (!background) {
      EXPECT_EQ(srv->stats().previewFrames, 0u);
    }
  }
}

}  // namespace
}  // namespace lensroom::test

namespace lensroom::test {
namespace {

TEST(BackgroundBuilds, ShaderCacheDirIsMadePrivateOrRefusedAtStart) {
  const std::filesystem::path root = std::filesystem::temp_directory_path() /
                                     ("lensroom-shader-cache-" + std::to_string(::getpid()));
  std::filesystem::remove_all(root);
  {
    server::ServerConfig c = testConfig();
    c.shaderCacheDir = (root / "cache").string();
    auto srv = startServer(c);
    const auto perms = std::filesystem::status(root / "cache").permissions();
    EXPECT_EQ(perms & std::filesystem::perms::all, std::filesystem::perms::owner_all);
    ASSERT_NE(std::getenv("MESA_SHADER_CACHE_DIR"), nullptr);
    EXPECT_EQ(std::string(std::getenv("MESA_SHADER_CACHE_DIR")), c.shaderCacheDir);
  }
  {
    std::ofstream(root / "file") << "x";
    server::ServerConfig c = testConfig();
    c.shaderCacheDir = (root / "file" / "cache").string();
    try {
      startServer(c);
      ADD_FAILURE() << "started with a shader cache under a file";
    } catch (const server::ConfigError& e) {
      EXPECT_NE(std::string(e.what()).find("/shader_cache_dir"), std::string::npos) << e.what();
    }
  }
  std::filesystem::remove_all(root);
}

}  // namespace
}  // namespace lensroom::test
