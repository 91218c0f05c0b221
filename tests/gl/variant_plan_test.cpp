// The shader variant plan without GL: its defines, key and instantiated source.
#include "renderer/gl/variant_plan.h"

#include <gtest/gtest.h>

#include <sstream>
#include <string>

namespace lensroom {
namespace {

gl::VariantPlan focusAndShownLens() {
  gl::VariantPlan p;
  p.numDatasets = 2;
  p.numTfs = 2;
  p.numLights = 2;
  p.numShown = 1;
  p.focus = true;
  p.shading = true;
  p.shininessInt = 20;
  p.gradientSlot = {true, false, false, false};
  p.regions = {{.region = 0, .datasetSlot = 0, .tfSlot = 0, .shade = true, .bricks = true},
               {.region = 3,
                .datasetSlot = 1,
                .tfSlot = 1,
                .mode = Mode::Slice,
                .labels = true,
                .sliceTf = true},
               {.region = 4, .datasetSlot = 0, .tfSlot = 1, .mode = Mode::Hidden}};
  return p;
}

std::string definesOf(const gl::VariantPlan& p) {
  std::string s;
  for (const gl::Define& d : gl::variantDefines(p)) s += d.name + "=" + d.value + ";";
  return s;
}

TEST(VariantPlanTest, DefinesFollowThePlanInTheShadersOrder) {
  EXPECT_EQ(definesOf(focusAndShownLens()),
            "NUM_DATASETS=2;NUM_TFS=2;NUM_LIGHTS=2;MAX_HITS=1;MAX_UNION=4;NUM_REGIONS=5;"
            "HAS_FOCUS=1;NUM_SHOWN=1;ANY_SHADING=1;SHININESS_INT=20;"
            "R0_MODE=0;R0_SHADE=1;R0_LABELS=0;R0_CHROMA=0;R0_SLICE_TF=0;R0_BRICKS=1;"
            "R3_MODE=1;R3_SHADE=0;R3_LABELS=1;R3_CHROMA=0;R3_SLICE_TF=1;R3_BRICKS=0;"
            "R4_MODE=3;R4_SHADE=0;R4_LABELS=0;R4_CHROMA=0;R4_SLICE_TF=0;R4_BRICKS=0;"
            "D0_GRADIENT=1;D1_GRADIENT=0;");
  gl::VariantPlan p;
  p.compute = p.trace = p.sculpt = p.sculptParity = p.clip = p.regionMask = true;
  p.maxHits = 8;
  p.regions = {{.region = 0, .mode = Mode::Subvolume, .chroma = true}};
  EXPECT_EQ(definesOf(p),
            "NUM_DATASETS=1;NUM_TFS=1;NUM_LIGHTS=1;MAX_HITS=8;MAX_UNION=4;NUM_REGIONS=4;"
            "LR_COMPUTE=1;HAS_TRACE=1;HAS_SCULPT=1;SCULPT_PARITY=1;HAS_CLIP=1;REGION_MASK=1;"
            "R0_MODE=2;R0_SHADE=0;R0_LABELS=0;R0_CHROMA=1;R0_SLICE_TF=0;R0_BRICKS=0;"
            "D0_GRADIENT=0;");
}

TEST(VariantPlanTest, TheKeyIsTheDefinesAndTheRegionsSlots) {
  const gl::VariantPlan p = focusAndShownLens();
  EXPECT_EQ(gl::variantKey(p), definesOf(p) + "R0:0,0;R3:1,1;R4:0,1;");
  gl::VariantPlan q = p;
  q.regions[1].tfSlot = 0;
  EXPECT_NE(gl::variantKey(q), gl::variantKey(p));
}

TEST(VariantPlanTest, PlansTheShaderDoesNotHaveAreRejected) {
  const auto problem = [](auto change) {
    gl::VariantPlan p = focusAndShownLens();
    change(p);
    return gl::checkVariant(p);
  };
  EXPECT_EQ(problem([](gl::VariantPlan&) {}), "");
  EXPECT_NE(problem([](gl::VariantPlan& p) { p.numShown = gl::kMaxShownLenses + 1; }), "");
  EXPECT_NE(problem([](gl::VariantPlan& p) { p.numDatasets = gl::kMaxDatasetSlots + 1; }), "");
  EXPECT_NE(problem([](gl::VariantPlan& p) { p.numTfs = 0; }), "");
  EXPECT_NE(problem([](gl::VariantPlan& p) { p.numLights = gl::kMaxLights + 1; }), "");
  EXPECT_NE(problem([](gl::VariantPlan& p) { p.regions[2].region = 5; }), "");  // of 5 regions
  EXPECT_NE(problem([](gl::VariantPlan& p) { std::swap(p.regions[0], p.regions[1]); }), "");
  EXPECT_NE(problem([](gl::VariantPlan& p) { p.regions[1].datasetSlot = 2; }), "");
  EXPECT_NE(problem([](gl::VariantPlan& p) { p.regions.clear(); }), "");
  EXPECT_NE(problem([](gl::VariantPlan& p) { p.sculptField = true; }), "");
  EXPECT_NE(problem([](gl::VariantPlan& p) { p.shading = false; }), "");
  gl::VariantPlan bad = focusAndShownLens();
  bad.numShown = gl::kMaxShownLenses + 1;
  EXPECT_THROW(gl::variantDefines(bad), std::invalid_argument);
  EXPECT_THROW(gl::variantSource(bad), std::invalid_argument);
}

TEST(VariantPlanTest, EveryRegionUpToTheMaximumGetsItsBlockAndItsDispatch) {
  gl::VariantPlan p;
  p.numShown = gl::kMaxShownLenses;
  p.focus = true;
  for (int r = 0; r < gl::kMaxRegions; ++r) p.regions.push_back({.region = r});
  const gl::ShaderSource s = gl::variantSource(p);
  // No token is left in an instantiated line.
  std::istringstream in(s.text);
  std::string line;
  int lineNo = 0, regionLines = 0;
  for (const gl::SourceLine& origin : s.lines) {
    ASSERT_TRUE(std::getline(in, line));
    ++lineNo;
    if (origin.region < 0) continue;
    ++regionLines;
    EXPECT_EQ(line.find('@'), std::string::npos) << s.where(lineNo) << ": " << line;
  }
  EXPECT_GT(regionLines, 0);
  for (int r = 0; r < gl::kMaxRegions; ++r) {
    const std::string fn = "void integrate" + std::to_string(r) + "(";
    EXPECT_NE(s.text.find(fn), std::string::npos) << fn;
    const std::string call = "integrate" + std::to_string(r) + "(a, b, acc);";
    EXPECT_NE(s.text.find(call), std::string::npos) << call;
  }
  // A region not sampled has no block and no call.
  p.regions.erase(p.regions.begin() + 2);
  const std::string without2 = gl::variantSource(p).text;
  EXPECT_EQ(without2.find("void integrate2("), std::string::npos);
  EXPECT_EQ(without2.find("integrate2(a, b, acc);"), std::string::npos);
}

}  // namespace
}  // namespace lensroom
