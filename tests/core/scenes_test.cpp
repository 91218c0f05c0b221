// Every scene in scenes/ loads and renders; the images are kept in the artifact directory for a
// person to look at (scenes/<name>.png under test-artifacts/scenes).
#include <gtest/gtest.h>

#include <algorithm>
#include <fstream>
#include <map>
#include <mutex>
#include <set>

#include "renderer/core/io/image_file.h"
#include "renderer/core/presets.h"
#include "renderer/core/reference_renderer.h"
#include "renderer/core/scene_file.h"
#include "tests/support/test_support.h"

using namespace lensroom;

namespace {

std::vector<std::filesystem::path> sceneFiles() {
  std::vector<std::filesystem::path> out;
  for (const auto& e : std::filesystem::directory_iterator(test::sourceDir() / "scenes")) {
    if (e.path().extension() == ".json") out.push_back(e.path());
  }
  std::sort(out.begin(), out.end());
  return out;
}

// Loads each file once for all scenes (Colin27 is shared by many of them).
DatasetLoader cachingLoader() {
  static std::map<std::string, LoadedDataset> cache;
  static std::mutex m;
  return [](const std::filesystem::path& p, const LoadOptions& o) {
    const std::string key = std::filesystem::weakly_canonical(p).string() + "#" +
                            std::to_string(o.frame) + (o.allFrames ? "all" : "");
    std::lock_guard<std::mutex> lock(m);
    auto it = cache.find(key);
    if (it == cache.end()) it = cache.emplace(key, LoadedDataset(loadVolume(p, o))).first;
    return it->second;
  };
}

// Which data a scene needs: data/ (prepared by deploy/prepare-data.sh) or ../shared/data.
bool dataPresent(const std::filesystem::path& scene, std::string* missing) {
  std::ifstream in(scene);
  const nlohmann::json doc = nlohmann::json::parse(in);
  for (const auto& d : doc.at("datasets")) {
    if (!d.contains("path")) continue;
    const auto p = scene.parent_path() / d.at("path").get<std::string>();
    if (!std::filesystem::exists(p)) {
      *missing = p.string();
      return false;
    }
  }
  return true;
}

}  // namespace

TEST(Scenes, EveryPresetHasASceneFile) {
  std::set<std::string> used;
  for (const auto& f : sceneFiles()) {
    std::ifstream in(f);
    const nlohmann::json doc = nlohmann::json::parse(in);
    if (doc.contains("preset")) used.insert(doc["preset"]["name"].get<std::string>());
  }
  for (const auto& p : presetList()) EXPECT_TRUE(used.count(p.name)) << p.name << " has no scene";
}

TEST(Scenes, EverySceneRenders) {
  const auto dir = test::artifactDir("scenes");
  int rendered = 0;
  for (const auto& f : sceneFiles()) {
    SCOPED_TRACE(f.filename().string());
    std::string missing;
    if (!dataPresent(f, &missing)) {
      // data/ comes from deploy/prepare-data.sh (run by ./lensroom test); ../shared/data only
      // exists in this workplace.
      if (test::inCi() && missing.find("/data/") != std::string::npos &&
          missing.find("shared") == std::string::npos) {
        ADD_FAILURE() << "missing " << missing << " under CI";
      }
      std::printf("skipped %s: %s is not here\n", f.filename().string().c_str(), missing.c_str());
      continue;
    }
    const Scene scene = loadSceneFile(f, cachingLoader());
    FrameSnapshot snap = makeSnapshot(scene, scene.users.front().id);
    snap.viewport = {96, 96};
    RenderSettings settings;
    settings.step = 1.0;
    const RenderResult r = ReferenceRenderer().render(snap, settings);
    writeImage(dir / (f.stem().string() + ".png"), r.image);
    std::printf("%-48s %6.0f ms %10lld samples\n", f.filename().string().c_str(), r.stats.ms,
                static_cast<long long>(r.stats.samples));
    // A scene that renders nothing but background is broken (a lens outside the data, a wrong
    // camera): every scene shows something.
    const Image blank(r.image.width, r.image.height);
    Image black = blank;
    for (std::size_t i = 3; i < black.rgba.size(); i += 4) black.rgba[i] = 255;
    EXPECT_GT(compareImages(r.image, black).differingPixels, 96u * 96u / 50u)
        << "nearly empty image";
    EXPECT_GT(r.stats.samples, 0);
    ++rendered;
  }
  std::printf("rendered %d scenes into %s\n", rendered, dir.string().c_str());
}
