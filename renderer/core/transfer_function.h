#pragma once
// Transfer functions over a dataset's own units (HU for CT, raw intensity for MR, label ids) and
// grey window/level for slices.
#include <cstdint>
#include <map>
#include <string>
#include <vector>

#include <glm/glm.hpp>

#include "renderer/core/label_table.h"

namespace lensroom {

struct ColourPoint {
  double value = 0.0;
  glm::dvec3 rgb{0.0};  // linear 0..1
  bool operator==(const ColourPoint&) const = default;
};
struct OpacityPoint {
  double value = 0.0;
  double alpha = 0.0;  // opacity of a slab Scene::opacityReferenceMm thick
  bool operator==(const OpacityPoint&) const = default;
};

// kind Piecewise: colour and opacity are piecewise linear in the data value through their points
//   (sorted by value, at least one each), constant beyond the end points. The dataset is sampled
//   trilinearly.
// kind Labels: the dataset is a label map, sampled NEAREST (the voxel whose centre is closest;
//   ties round half up); each label id maps to a colour and opacity from `labels`; ids not in the
//   table take `otherLabel`. Label 0 is conventionally transparent.
struct TransferFunction {
  enum class Kind { Piecewise, Labels };
  Kind kind = Kind::Piecewise;
  std::vector<ColourPoint> colour;
  std::vector<OpacityPoint> opacity;
  std::map<std::int64_t, glm::dvec4> labels;  // id -> rgb + alpha
  glm::dvec4 otherLabel{0.0};

  // rgb + alpha (alpha before opacity correction) at a data value.
  glm::dvec4 evaluate(double value) const;
  bool operator==(const TransferFunction&) const = default;
};

// Named presets. Values in the data's units: CT in HU; MR presets are given as fractions of the
// data range and scaled by `rangeMin/rangeMax` (Colin27 ch2 is 0..~120 after scaling; a phantom
// may differ), so they fit any MR volume.
//   ct-bone, ct-soft-tissue, ct-skin: HU ramps; mr-default: grey ramp over the upper 80 % of the
//   range; mr-brain: warm ramp for a skull-stripped brain; labels: a colour table for ids 1..255
//   (golden-ratio hues, fixed); pet-hot-iron: black-red-yellow-white over the range.
const std::vector<std::string>& transferFunctionPresetNames();
// Throws std::invalid_argument naming the preset when unknown.
TransferFunction transferFunctionPreset(const std::string& name, double rangeMin, double rangeMax);

// The labels preset coloured by a dataset's label table: each id of the table but 0 (the
// background) in the table's colour with opacity 0.5 x its alpha (the fixed table's 0.5 for an
// opaque entry); an id the table names without a colour keeps the fixed table's colour; ids absent
// from the table, and 0, are transparent.
TransferFunction labelTransferFunction(const LabelTable& table);

// Grey for a slice: clamp((value - (level - window/2)) / window, 0, 1). window > 0.
struct WindowLevel {
  double window = 1.0;
  double level = 0.5;
  double grey(double value) const;
  bool operator==(const WindowLevel&) const = default;
};

}  // namespace lensroom
