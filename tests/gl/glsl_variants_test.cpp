// The raycaster's shader variants compiled by glslangValidator (Debian's glslang-tools), without
// a GPU or a GL context: a GLSL error in a variant that no GL test renders fails here. The
// variants come from the variant plan (renderer/gl/variant_plan.h) as GlRaycaster builds them,
// chosen so that every define and every per-region choice is compiled, on both stages.
#include <gtest/gtest.h>
#include <unistd.h>

#include <algorithm>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <string>
#include <vector>

#include <fmt/core.h>

#include "renderer/gl/variant_plan.h"
#include "shaders/embedded.h"
#include "tests/support/test_support.h"

namespace lensroom {
namespace {

namespace fs = std::filesystem;

bool haveValidator() {
  return std::system("glslangValidator --version > /dev/null 2>&1") == 0;
}

#define LENSROOM_VALIDATOR_OR_SKIP()                           \
  do {                                                         \
    if (!haveValidator())                                      \
      LENSROOM_SKIP_OR_FAIL_IN_CI(                             \
          "glslangValidator is not installed (glslang-tools, " \
          "deploy/packages.txt)");                             \
  } while (0)

struct Result {
  bool ok = false;
  std::string log;
};

// Compiles `source` as the stage named by `extension` ("frag", "comp", "vert"): glslangValidator
// takes the stage from the file name.
Result validate(const gl::ShaderSource& source, const std::string& name,
                const std::string& extension) {
  const fs::path dir = fs::temp_directory_path() / fmt::format("lensroom-glsl-{}", ::getpid());
  fs::create_directories(dir);
  const fs::path file = dir / (name + "." + extension);
  std::ofstream(file, std::ios::binary) << source.text;
  Result r;
  FILE* p = ::popen(fmt::format("glslangValidator '{}' 2>&1", file.string()).c_str(), "r");
  if (p == nullptr) return {false, "cannot run glslangValidator"};
  char buf[4096];
  std::string out;
  while (std::fgets(buf, sizeof buf, p) != nullptr) out += buf;
  const int status = ::pclose(p);
  r.ok = status == 0;
  // Its first line names the temporary file; the rest is mapped back to shaders/.
  const std::size_t nl = out.find('\n');
  r.log = gl::annotateInfoLog(nl == std::string::npos ? "" : out.substr(nl + 1), source);
  std::error_code ignored;
  fs::remove(file, ignored);
  fs::remove(dir, ignored);  // when no other test of this process still writes there
  return r;
}

std::string describe(const gl::VariantPlan& p) {
  std::string s;
  for (const gl::Define& d : gl::variantDefines(p)) s += d.name + "=" + d.value + " ";
  return s;
}

// Compiles every plan on the stage it names; failures name the variant and the shader's lines.
void expectAllCompile(const std::vector<gl::VariantPlan>& plans, const std::string& family) {
  ASSERT_FALSE(plans.empty());
  for (std::size_t i = 0; i < plans.size(); ++i) {
    const gl::VariantPlan& p = plans[i];
    ASSERT_EQ(gl::checkVariant(p), "") << family << " #" << i;
    const gl::ShaderSource source = gl::withPreamble(gl::variantSource(p), gl::variantDefines(p));
    const Result r = validate(source, fmt::format("{}-{}", family, i), p.compute ? "comp" : "frag");
    EXPECT_TRUE(r.ok) << family << " #" << i << ": " << describe(p) << "\n" << r.log;
  }
}

// A region sampling slot 0 by volume rendering.
gl::RegionVariant volumeRegion(int region) {
  return {.region = region, .bricks = true};
}

enum class SculptKind { None, Exact, Parity, Field };

// Every combination of the focus, trace, sculpt method, clip, shading and region mask on one
// stage, over the user's own regions.
std::vector<gl::VariantPlan> frameFeatures(bool compute) {
  std::vector<gl::VariantPlan> plans;
  for (bool focus : {false, true}) {
    for (bool trace : {false, true}) {
      for (SculptKind sculpt :
           {SculptKind::None, SculptKind::Exact, SculptKind::Parity, SculptKind::Field}) {
        for (int extra = 0; extra < 4; ++extra) {
          gl::VariantPlan p;
          p.compute = compute;
          p.focus = focus;
          p.trace = trace;
          p.sculpt = sculpt != SculptKind::None;
          p.sculptParity = sculpt == SculptKind::Parity;
          p.sculptField = sculpt == SculptKind::Field;
          p.maxHits = p.sculptParity ? 8 : 1;
          p.clip = (extra & 1) != 0;
          p.regionMask = (extra & 2) != 0;
          // Shading alternates with the clip, so that both meet every walk.
          p.shading = !p.clip;
          p.shininessInt = compute ? 10 : -1;
          p.regions.push_back(volumeRegion(0));
          p.regions.back().shade = p.shading;
          if (trace) p.regions.push_back(volumeRegion(1));
          if (p.sculpt) p.regions.push_back(volumeRegion(2));
          if (focus) p.regions.push_back(volumeRegion(3));
          plans.push_back(p);
        }
      }
    }
  }
  return plans;
}

TEST(GlslVariantsTest, EveryFrameFeatureCombinationCompilesAsAFragmentShader) {
  LENSROOM_VALIDATOR_OR_SKIP();
  expectAllCompile(frameFeatures(false), "frame-frag");
}

TEST(GlslVariantsTest, EveryFrameFeatureCombinationCompilesAsAComputeShader) {
  LENSROOM_VALIDATOR_OR_SKIP();
  expectAllCompile(frameFeatures(true), "frame-comp");
}

TEST(GlslVariantsTest, EveryPerRegionChoiceCompilesInEveryRegion) {
  LENSROOM_VALIDATOR_OR_SKIP();
  // Every combination of mode, shading, labels, chromadepth, slice colour, bricks and the slot's
  // gradient texel, dealt over variants of all kMaxRegions regions (so each region number meets
  // many of them), with all dataset and TF slots in use.
  constexpr Mode kModes[] = {Mode::Volume, Mode::Slice, Mode::Subvolume, Mode::Hidden};
  std::vector<gl::RegionVariant> choices;
  for (int bits = 0; bits < 4 * 64; ++bits) {
    gl::RegionVariant r;
    r.mode = kModes[bits % 4];
    r.shade = (bits >> 2 & 1) != 0;
    r.labels = (bits >> 3 & 1) != 0;
    r.chroma = (bits >> 4 & 1) != 0;
    r.sliceTf = (bits >> 5 & 1) != 0;
    r.bricks = (bits >> 6 & 1) != 0;
    // Slots 0 and 2 hold the gradient texel, 1 and 3 the plain scalar (bit 7).
    r.datasetSlot = ((bits >> 7) & 1) + 2 * ((bits >> 3) & 1);
    r.tfSlot = (bits / 3) % gl::kMaxTfSlots;
    choices.push_back(r);
  }
  std::vector<gl::VariantPlan> plans;
  for (std::size_t next = 0; next < choices.size();) {
    gl::VariantPlan p;
    p.compute = plans.size() % 2 == 1;
    p.numDatasets = gl::kMaxDatasetSlots;
    p.numTfs = gl::kMaxTfSlots;
    p.numShown = gl::kMaxShownLenses;
    p.focus = true;
    p.trace = p.sculpt = plans.size() % 3 != 0;
    p.shading = true;
    p.gradientSlot = {true, false, true, false};
    for (int region = 0; region < gl::kMaxRegions; ++region) {
      if ((region == 1 && !p.trace) || (region == 2 && !p.sculpt)) continue;
      gl::RegionVariant r = choices[next++ % choices.size()];
      r.region = region;
      p.regions.push_back(r);
    }
    plans.push_back(p);
  }
  expectAllCompile(plans, "regions");
}

TEST(GlslVariantsTest, EveryCountCompiles) {
  LENSROOM_VALIDATOR_OR_SKIP();
  std::vector<gl::VariantPlan> plans;
  // Shown lenses: 0 .. kMaxShownLenses, so every region count up to kMaxRegions.
  for (int shown = 0; shown <= gl::kMaxShownLenses; ++shown) {
    gl::VariantPlan p;
    p.numShown = shown;
    p.focus = shown % 2 == 0;
    p.compute = shown % 3 == 0;
    p.regions.push_back(volumeRegion(0));
    if (p.focus) p.regions.push_back(volumeRegion(3));
    for (int k = 0; k < shown; ++k) p.regions.push_back(volumeRegion(4 + k));
    plans.push_back(p);
  }
  // Dataset and TF slots, lights and the integer shininess.
  for (int n = 1; n <= gl::kMaxDatasetSlots; ++n) {
    gl::VariantPlan p;
    p.numDatasets = n;
    p.numTfs = std::min(n, gl::kMaxTfSlots);
    p.numLights = std::min(n, gl::kMaxLights);
    p.shading = true;
    p.focus = true;
    p.regions = {volumeRegion(0), volumeRegion(3)};
    p.regions[0].shade = true;
    p.regions[1].datasetSlot = n - 1;
    p.regions[1].tfSlot = p.numTfs - 1;
    p.regions[1].shade = true;
    p.gradientSlot[static_cast<std::size_t>(n - 1)] = n % 2 == 0;
    plans.push_back(p);
  }
  for (int shininess : {-1, 0, 1, 7, 256}) {
    gl::VariantPlan p;
    p.shading = true;
    p.shininessInt = shininess;
    p.numLights = gl::kMaxLights;
    p.regions = {volumeRegion(0)};
    p.regions[0].shade = true;
    plans.push_back(p);
  }
  for (int hits : {1, 2, 64}) {
    gl::VariantPlan p;
    p.sculpt = p.sculptParity = true;
    p.maxHits = hits;
    p.regions = {volumeRegion(0), volumeRegion(2)};
    plans.push_back(p);
  }
  expectAllCompile(plans, "counts");
}

TEST(GlslVariantsTest, TheOtherStagesCompile) {
  LENSROOM_VALIDATOR_OR_SKIP();
  // The fragment pipeline's vertex stage gets the ray-casting defines too (shader_program.h).
  gl::VariantPlan p;
  p.regions = {volumeRegion(0)};
  int checked = 0;
  for (const shaders::Source& s : shaders::all()) {
    const std::string name(s.name);
    for (const char* stage : {"vert", "frag"}) {
      if (!name.ends_with(std::string(".") + stage + ".glsl")) continue;
      const gl::ShaderSource source =
          gl::withPreamble(gl::assembleShader(name), gl::variantDefines(p));
      const Result r = validate(source, name.substr(0, name.find('.')), stage);
      EXPECT_TRUE(r.ok) << name << "\n" << r.log;
      ++checked;
    }
  }
  EXPECT_GE(checked, 2);
}

TEST(GlslVariantsTest, AnErrorNamesThePartAndLine) {
  LENSROOM_VALIDATOR_OR_SKIP();
  // The check is only as good as its messages: a broken line of an included part is named.
  gl::ShaderSource broken = gl::assembleShader(
      "main.frag.glsl", "#include \"part.glsl\"\nout vec4 c;\nvoid main() { c = vec4(f()); }\n",
      [](std::string_view) -> std::string_view { return "float f() {\n  return nothing;\n}\n"; });
  const Result r = validate(gl::withPreamble(broken, {}), "broken", "frag");
  EXPECT_FALSE(r.ok);
  EXPECT_NE(r.log.find("shaders/part.glsl:2: ERROR:"), std::string::npos) << r.log;
}

}  // namespace
}  // namespace lensroom
