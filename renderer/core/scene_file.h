#pragma once
// Scene files: one JSON document for a whole scene (docs/scene-format.md), the same structure the
// protocol carries. Dataset paths, registration and label files are relative to the scene file's
// directory (absolute paths and URLs are kept). Errors name the JSON pointer of the offending
// value: `/regions/focus/mode: unknown mode "volum"`.
#include <filesystem>
#include <functional>
#include <memory>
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

// What a dataset's load gives the scene: its frames and what the file says besides (Dataset::study,
// a label table the file itself carries, the loader's notes).
struct LoadedDataset {
  LoadedDataset() = default;
  explicit LoadedDataset(std::vector<Volume> volumes) : frames(std::move(volumes)) {}
  // From loadVolume's result: frames, study and notes.
  explicit LoadedDataset(LoadedVolume loaded);

  std::vector<Volume> frames;
  StudyInfo study;
  // A table from the file itself (none of today's formats carries one); the scene's `labels`
  // member overrides it, and without either the files beside the volume are looked for.
  std::shared_ptr<const LabelTable> labels;
  std::vector<std::string> notes;
};

// Loads a dataset (the default calls loadVolume). Tests pass volumes built in memory. `path` is
// resolved against the scene's directory, except a URL (dicomweb://...), which comes as written.
using DatasetLoader =
    std::function<LoadedDataset(const std::filesystem::path& path, const LoadOptions& options)>;
DatasetLoader defaultDatasetLoader();

// Parses a scene document; `baseDir` resolves relative dataset paths. Throws SceneError
// ("<json pointer>: <message>", or "<path>: <loader message>" for a dataset that fails to load).
Scene sceneFromJson(const nlohmann::json& doc, const std::filesystem::path& baseDir,
                    const DatasetLoader& loader = defaultDatasetLoader());
Scene loadSceneFile(const std::filesystem::path& path,
                    const DatasetLoader& loader = defaultDatasetLoader());

// The document for a scene (the inverse of sceneFromJson: loading it again gives an equal scene).
// Files are named as the scene named them: a registration read from a file is written as that
// file's name, `labels` as the list given (none when the table was found beside the volume), so
// the saved scene loads back to the same pixels while those files are unchanged.
nlohmann::json sceneToJson(const Scene& scene);
void saveSceneFile(const std::filesystem::path& path, const Scene& scene);

}  // namespace lensroom
