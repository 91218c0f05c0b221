#pragma once
// Named presets: every row of the dissertation's Table 3-1 (existing techniques) and Table 3-2
// (the new ones). A preset sets the user's lens, region assignments and time settings from the
// datasets it is given; every field stays editable afterwards. docs/presets.md lists what each
// sets.
#include <string>
#include <vector>

#include "renderer/core/scene.h"

namespace lensroom {

struct PresetInfo {
  std::string name;     // e.g. "focus-context"
  std::string table;    // "3-1" or "3-2"
  std::string row;      // the table's wording of the row
  std::string summary;  // what it sets, one line
};
const std::vector<PresetInfo>& presetList();
const PresetInfo* findPreset(const std::string& name);

// Which datasets and transfer functions a preset uses (ids already in the scene).
struct PresetInputs {
  std::string contextDataset;
  std::string contextTf;
  std::string focusDataset;  // may equal the context dataset (then another TF shows through)
  std::string focusTf;
};

// Applies the named preset to user `userId` of the scene (lens, regions, histories, sculpt for
// the sculpt preset). Throws std::invalid_argument naming the preset or the missing dataset.
void applyPreset(Scene& scene, const std::string& userId, const std::string& presetName,
                 const PresetInputs& inputs);

// The world-space axis-aligned bounds of a dataset's box (voxel extents, not centres).
void datasetWorldBounds(const Dataset& d, TimeUs t, glm::dvec3* lo, glm::dvec3* hi);

}  // namespace lensroom
