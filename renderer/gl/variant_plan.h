#pragma once
// The shader variant of a frame without GL: what the GL raycaster compiles into its program (the
// #defines of shaders/raycast.glsl, whose header lists them, and the regions its "@region" blocks
// are instantiated for), its cache key and its source. GlRaycaster fills a VariantPlan from the
// frame; tests and the GLSL validation check (tests/gl/glsl_variants_test.cpp) build them directly.
#include <array>
#include <string>
#include <vector>

#include "renderer/core/regions.h"
#include "renderer/gl/shader_source.h"

namespace lensroom::gl {

// Other users' lenses one frame shows (the bird's-eye view): shader regions 4 .. 3 + this.
constexpr int kMaxShownLenses = 8;
constexpr int kMaxRegions = 4 + kMaxShownLenses;
// Dataset and transfer-function slots of one frame (texture arrays indexed by constants).
constexpr int kMaxDatasetSlots = 4, kMaxTfSlots = 4;
constexpr int kMaxLights = 4;
// Disjoint pieces of the trace or sculpt union one pass of a ray holds; a ray crossing more runs
// another pass over the solids per kMaxUnion pieces (shaders/raycast_walk.glsl unionInsert()),
// exact. Small on purpose: llvmpipe's first-draw code for these per-pixel-indexed arrays grows
// fast with their length (docs/sculpting.md: 4 pieces, not 16, cut it 2.5x and ran faster).
constexpr int kMaxUnion = 4;

// One instantiated region: the R<r>_* defines and the slots of its block.
struct RegionVariant {
  int region = 0;  // 0 context .. 3 focus, 4.. the shown lenses
  int datasetSlot = 0, tfSlot = 0;
  Mode mode = Mode::Volume;  // Hidden: marched only for measurement (segment skipping off)
  bool shade = false;        // Phong shading of its volume samples
  bool labels = false;       // a label transfer function
  bool chroma = false;       // chromadepth (sub-volume)
  bool sliceTf = false;      // slices coloured by the TF (or the labels), not window/level
  bool bricks = false;       // brick skipping
};

struct VariantPlan {
  int numDatasets = 1, numTfs = 1;  // slots used, 1 .. 4 each
  int numLights = 1;                // 1 .. kMaxLights
  int numShown = 0;                 // shown lenses, 0 .. kMaxShownLenses
  int maxHits = 1;                  // raw sculpt hits per ray of the parity baseline
  bool compute = false;             // compute stage (else fragment)
  bool focus = false;               // the user's own focus lens
  bool trace = false, sculpt = false;
  bool sculptParity = false;  // SculptMethod::ParityFloat
  bool sculptField = false;   // SculptMethod::Field (the union from the carved field)
  bool clip = false;          // the context clip
  bool shading = false;       // any region shaded
  int shininessInt = -1;      // >= 0: the integer shininess, compiled in (with shading)
  bool regionMask = false;    // debug output: the regions each ray meets
  // Per dataset slot: the shading texel (gradient + scalar), else the plain scalar texture.
  std::array<bool, kMaxDatasetSlots> gradientSlot = {false, false, false, false};
  std::vector<RegionVariant> regions;  // the regions the frame samples, by region
};

// Empty when the plan describes a variant the shader has, else what is wrong.
std::string checkVariant(const VariantPlan& plan);

// The #defines, in the order the shader sees them. Throws std::invalid_argument for a plan that
// checkVariant() rejects.
std::vector<Define> variantDefines(const VariantPlan& plan);
// Names the variant: equal keys, equal programs.
std::string variantKey(const VariantPlan& plan);
// The regions the "@region" blocks are instantiated for.
std::vector<RegionSlots> variantRegions(const VariantPlan& plan);
// shaders/raycast.glsl assembled with its parts and its region blocks instantiated (no preamble:
// the defines are prepended when compiled, shader_program.h).
ShaderSource variantSource(const VariantPlan& plan);

}  // namespace lensroom::gl
