// Scene documents: accepted or a SceneError. Datasets load as a small phantom whatever their path
// says (the loaders have targets of their own), so the fuzzer explores the scene's own rules.
#include <cstdint>

#include "renderer/core/phantoms.h"
#include "renderer/core/scene_file.h"
#include "tests/fuzz/fuzz_util.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const auto doc = lensroom::fuzz::parseJson(data, size);
  if (!doc) return 0;
  const lensroom::DatasetLoader loader = [](const std::filesystem::path&,
                                            const lensroom::LoadOptions&) {
    return lensroom::LoadedDataset(
        std::vector<lensroom::Volume>{lensroom::phantoms::make("sphere", 8)});
  };
  try {
    const lensroom::Scene s = lensroom::sceneFromJson(*doc, "/nonexistent", loader);
    (void)lensroom::sceneToJson(s).dump();
  } catch (const lensroom::SceneError&) {
  } catch (const lensroom::LoadError&) {
  }
  return 0;
}
