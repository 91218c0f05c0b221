#pragma once
// A scene from nothing but the data: what `lensroom-serve PATH...` serves when no scene file is
// given. The first dataset is the context, the second the focus (or the label map), each with a
// transfer function chosen by its modality, and the camera frames the union of the volumes. The
// result is an ordinary scene document (docs/scene-format.md), so `--write-scene` can save it for
// editing and the scene file reader checks it like any other.
#include <string>
#include <vector>

#include <glm/glm.hpp>
#include <nlohmann/json.hpp>

#include "renderer/core/study_info.h"
#include "renderer/core/volume.h"

namespace lensroom {

enum class AutoRole { Context, Focus, Labels, Extra };

// What the builder needs to know of one loaded dataset.
struct AutoDataset {
  std::string id;    // unique in the scene (autoDatasetId)
  std::string path;  // as the document names it
  AutoRole role = AutoRole::Extra;
  const Volume* volume = nullptr;      // its first frame: data range and world box
  StudyInfo study;                     // from the file (DICOM) or empty
  std::string format;                  // the loader's format ("nifti", "dicom", "inv3", ...)
  std::string registration;            // a registration file as the document names it, or ""
  glm::dmat4 registrationMatrix{1.0};  // that file's matrix (frames the camera)
  bool hasLabelTable = false;          // colour table or names found for it
};

// What a dataset holds, for its transfer function: "CT" (Hounsfield units), "MR", "PT" (PET or
// SPECT), or "labels". From the DICOM modality when there is one, else from the role, the format
// and the data (CT: reaches -500 HU or below and 300 HU or above; labels: only small integers);
// MR otherwise. PET cannot be told from MR by its values: a file name holding "pet" or "spect"
// decides it.
std::string autoModality(const AutoDataset& d);

// An id from a path: the file name without its extensions, lower case, other than [a-z0-9_-]
// replaced by '-'; "-2", "-3" appended while it is in `taken`.
std::string autoDatasetId(const std::string& path, const std::vector<std::string>& taken);

// Robust range for intensity data: the lo and hi fractions (e.g. 0.01, 0.995) of the samples above
// the volume's minimum (the background), from at most about 2 million evenly strided samples.
// A constant volume gives [min, min + 1].
glm::dvec2 percentileRange(const Volume& v, double lo, double hi);

struct AutoScene {
  nlohmann::json document;
  std::vector<std::string> notes;  // what was decided, one line each ("context: ct (CT) ...")
};

// Needs one dataset with role Context; at most one Focus and one Labels. Throws
// std::invalid_argument naming what is missing.
AutoScene autoSceneDocument(const std::vector<AutoDataset>& datasets);

}  // namespace lensroom
