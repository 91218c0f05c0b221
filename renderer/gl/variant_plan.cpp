#include "renderer/gl/variant_plan.h"

#include <stdexcept>

#include <fmt/core.h>

namespace lensroom::gl {
namespace {

int modeCode(Mode m) {
  switch (m) {
    case Mode::Volume:
      return 0;
    case Mode::Slice:
      return 1;
    case Mode::Subvolume:
      return 2;
    case Mode::Hidden:
      return 3;
  }
  return 3;
}

}  // namespace

std::string checkVariant(const VariantPlan& p) {
  if (p.numDatasets < 1 || p.numDatasets > kMaxDatasetSlots)
    return fmt::format("{} dataset slots, 1 to {}", p.numDatasets, kMaxDatasetSlots);
  if (p.numTfs < 1 || p.numTfs > kMaxTfSlots)
    return fmt::format("{} transfer-function slots, 1 to {}", p.numTfs, kMaxTfSlots);
  if (p.numLights < 1 || p.numLights > kMaxLights)
    return fmt::format("{} lights, 1 to {}", p.numLights, kMaxLights);
  if (p.numShown < 0 || p.numShown > kMaxShownLenses)
    return fmt::format("{} shown lenses, at most {}", p.numShown, kMaxShownLenses);
  if (p.maxHits < 1) return "MAX_HITS below 1";
  if ((p.sculptParity || p.sculptField) && !p.sculpt) return "a sculpt method without sculpt";
  if (p.sculptParity && p.sculptField) return "both the parity and the field sculpt method";
  if (p.shininessInt > 256) return "an integer shininess above 256";
  if (p.regions.empty()) return "no region to sample (such a frame needs no pass)";
  int previous = -1;
  for (const RegionVariant& r : p.regions) {
    if (r.region <= previous) return "regions not in ascending order";
    previous = r.region;
    if (r.region >= 4 + p.numShown)
      return fmt::format("region {} of {} regions", r.region, 4 + p.numShown);
    if (r.datasetSlot < 0 || r.datasetSlot >= p.numDatasets)
      return fmt::format("region {} reads dataset slot {} of {}", r.region, r.datasetSlot,
                         p.numDatasets);
    if (r.tfSlot < 0 || r.tfSlot >= p.numTfs)
      return fmt::format("region {} reads TF slot {} of {}", r.region, r.tfSlot, p.numTfs);
    if (r.shade && !p.shading) return fmt::format("region {} shaded without shading", r.region);
  }
  return "";
}

std::vector<Define> variantDefines(const VariantPlan& p) {
  if (const std::string problem = checkVariant(p); !problem.empty()) {
    throw std::invalid_argument("shader variant: " + problem);
  }
  std::vector<Define> d = {{"NUM_DATASETS", std::to_string(p.numDatasets)},
                           {"NUM_TFS", std::to_string(p.numTfs)},
                           {"NUM_LIGHTS", std::to_string(p.numLights)},
                           {"MAX_HITS", std::to_string(p.maxHits)},
                           {"MAX_UNION", std::to_string(kMaxUnion)},
                           {"NUM_REGIONS", std::to_string(4 + p.numShown)}};
  if (p.compute) d.push_back({"LR_COMPUTE"});
  // A shown lens is a focus region of its owner's (regions.h): it takes the focus code path.
  if (p.focus || p.numShown > 0) d.push_back({"HAS_FOCUS"});
  if (p.numShown > 0) d.push_back({"NUM_SHOWN", std::to_string(p.numShown)});
  if (p.trace) d.push_back({"HAS_TRACE"});
  if (p.sculpt) d.push_back({"HAS_SCULPT"});
  if (p.sculptParity) d.push_back({"SCULPT_PARITY"});
  if (p.sculptField) d.push_back({"SCULPT_FIELD"});
  if (p.clip) d.push_back({"HAS_CLIP"});
  if (p.shading) {
    d.push_back({"ANY_SHADING"});
    if (p.shininessInt >= 0) d.push_back({"SHININESS_INT", std::to_string(p.shininessInt)});
  }
  if (p.regionMask) d.push_back({"REGION_MASK"});
  for (const RegionVariant& r : p.regions) {
    const auto def = [&](const char* what, int v) {
      d.push_back({fmt::format("R{}_{}", r.region, what), std::to_string(v)});
    };
    def("MODE", modeCode(r.mode));
    def("SHADE", r.shade ? 1 : 0);
    def("LABELS", r.labels ? 1 : 0);
    def("CHROMA", r.chroma ? 1 : 0);
    def("SLICE_TF", r.sliceTf ? 1 : 0);
    def("BRICKS", r.bricks ? 1 : 0);
  }
  for (int i = 0; i < p.numDatasets; ++i) {
    d.push_back(
        {fmt::format("D{}_GRADIENT", i), p.gradientSlot[static_cast<std::size_t>(i)] ? "1" : "0"});
  }
  return d;
}

std::vector<RegionSlots> variantRegions(const VariantPlan& p) {
  std::vector<RegionSlots> out;
  for (const RegionVariant& r : p.regions) out.push_back({r.region, r.datasetSlot, r.tfSlot});
  return out;
}

std::string variantKey(const VariantPlan& p) {
  std::string key;
  for (const Define& d : variantDefines(p)) key += d.name + "=" + d.value + ";";
  for (const RegionSlots& r : variantRegions(p))
    key += fmt::format("R{}:{},{};", r.region, r.datasetSlot, r.tfSlot);
  return key;
}

ShaderSource variantSource(const VariantPlan& p) {
  if (const std::string problem = checkVariant(p); !problem.empty()) {
    throw std::invalid_argument("shader variant: " + problem);
  }
  return expandRegionBlocks(assembleShader("raycast.glsl"), variantRegions(p));
}

}  // namespace lensroom::gl
