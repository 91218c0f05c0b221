#pragma once
// `lensroom-serve PATH... [--focus PATH] [--labels PATH] [--registration DATASET=FILE]`: the
// session's scene built from the data it is given (renderer/core/auto_scene.h decides the transfer
// functions and the camera). Each dataset is loaded once, through the caller's loader (which
// reports progress and keeps the memory budget); the document then goes through the scene file
// reader like any scene file, so what `--write-scene` saves loads back to the same scene.
#include <filesystem>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "renderer/core/scene.h"
#include "renderer/core/scene_file.h"

namespace lensroom::server {

struct DataSceneArgs {
  std::vector<std::string> paths;          // the first is the context, the second the focus
  std::string focus;                       // --focus (instead of a second PATH)
  std::string labels;                      // --labels: a label map (the focus when none is given)
  std::vector<std::string> registrations;  // --registration DATASET=FILE; DATASET: id, path or 1..n
};

struct DataScene {
  Scene scene;
  nlohmann::json document;         // with absolute paths
  std::vector<std::string> notes;  // what was decided, a line each
};

// Throws std::invalid_argument for arguments that do not make a scene (no PATH, a focus given
// twice, an unknown DATASET), LoadError/TransformError/SceneError from loading.
DataScene sceneFromData(const DataSceneArgs& args, const DatasetLoader& loader);

// Writes `document` to `file` with its dataset and registration paths relative to the file's
// directory (URLs kept), so the scene can be edited and moved with its data.
void writeSceneDocument(const std::filesystem::path& file, nlohmann::json document);

}  // namespace lensroom::server
