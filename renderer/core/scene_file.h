#pragma once
// Scene files: one JSON document for a whole scene (docs/scene-format.md), the same structure the
// protocol carries. Dataset paths are relative to the scene file's directory (absolute paths are
// kept). Errors name the JSON pointer of the offending value: `/regions/focus/mode: unknown mode
// "volum"`.
#include <filesystem>
#include <functional>
#include <stdexcept>
#include <string>

#include <nlohmann/json.hpp>

#include "renderer/core/io/load.h"
#include "renderer/core/scene.h"

namespace lensroom {

class SceneError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

// Loads the frames of a dataset (the default calls loadVolume). Tests pass volumes built in memory.
using DatasetLoader = std::function<std::vector<Volume>(const std::filesystem::path& path,
                                                        const LoadOptions& options)>;
DatasetLoader defaultDatasetLoader();

// Parses a scene document; `baseDir` resolves relative dataset paths. Throws SceneError
// ("<json pointer>: <message>", or "<path>: <loader message>" for a dataset that fails to load).
Scene sceneFromJson(const nlohmann::json& doc, const std::filesystem::path& baseDir,
                    const DatasetLoader& loader = defaultDatasetLoader());
Scene loadSceneFile(const std::filesystem::path& path,
                    const DatasetLoader& loader = defaultDatasetLoader());

// The document for a scene (the inverse of sceneFromJson: loading it again gives an equal scene).
nlohmann::json sceneToJson(const Scene& scene);
void saveSceneFile(const std::filesystem::path& path, const Scene& scene);

}  // namespace lensroom
