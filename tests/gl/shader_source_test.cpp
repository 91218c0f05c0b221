// Shader source assembly without GL: #include expansion, the line map, region blocks and the
// info logs mapped back to files and lines.
#include "renderer/gl/shader_source.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <map>
#include <string>

namespace lensroom {
namespace {

gl::ShaderLookup lookupIn(const std::map<std::string, std::string, std::less<>>& files) {
  return [&files](std::string_view name) -> std::string_view {
    auto it = files.find(name);
    if (it == files.end()) throw std::out_of_range(std::string(name));
    return it->second;
  };
}

TEST(ShaderSourceTest, IncludesExpandRecursivelyAndEveryLineKeepsItsFileAndLine) {
  const std::map<std::string, std::string, std::less<>> files = {
      {"a.glsl", "float a() { return 1.0; }\n#include \"b.glsl\"\nfloat a2;\n"},
      {"b.glsl", "// b\n  #  include \"c.glsl\"\nfloat b;\n"},
      {"c.glsl", "float c;"},
  };
  const gl::ShaderSource s =
      gl::assembleShader("main.glsl", "#include \"a.glsl\"\nvoid main() {}\n", lookupIn(files));
  EXPECT_EQ(s.text,
            "float a() { return 1.0; }\n// b\nfloat c;\nfloat b;\nfloat a2;\nvoid main() {}\n");
  EXPECT_EQ(s.where(1), "shaders/a.glsl:1");
  EXPECT_EQ(s.where(2), "shaders/b.glsl:1");
  EXPECT_EQ(s.where(3), "shaders/c.glsl:1");
  EXPECT_EQ(s.where(4), "shaders/b.glsl:3");
  EXPECT_EQ(s.where(5), "shaders/a.glsl:3");
  EXPECT_EQ(s.where(6), "shaders/main.glsl:2");
  EXPECT_EQ(s.where(7), "");
  ASSERT_FALSE(s.files.empty());
  EXPECT_EQ(s.files.front(), "main.glsl");
}

TEST(ShaderSourceTest, LineDirectivesMoveTheMapAndDoNotReachTheDriver) {
  const gl::ShaderSource s = gl::assembleShader("f.glsl", "x;\n#line 40 1\ny;\nz;\n", lookupIn({}));
  EXPECT_EQ(s.text, "x;\ny;\nz;\n");
  EXPECT_EQ(s.where(2), "shaders/f.glsl:40");
  EXPECT_EQ(s.where(3), "shaders/f.glsl:41");
}

TEST(ShaderSourceTest, BadIncludesNameTheIncludingFileAndLine) {
  const std::map<std::string, std::string, std::less<>> files = {
      {"loop.glsl", "\n#include \"loop2.glsl\"\n"}, {"loop2.glsl", "#include \"loop.glsl\"\n"}};
  const auto message = [&](const char* text) {
    try {
      gl::assembleShader("m.glsl", text, lookupIn(files));
    } catch (const gl::ShaderError& e) {
      return std::string(e.what());
    }
    return std::string("no error");
  };
  EXPECT_EQ(message("\n\n#include \"none.glsl\"\n"),
            "shaders/m.glsl:3: no shader file \"none.glsl\" to include");
  EXPECT_EQ(message("#include none.glsl\n"), "shaders/m.glsl:1: #include needs a quoted file name");
  EXPECT_EQ(message("#include \"loop.glsl\"\n"),
            "shaders/loop2.glsl:1: \"loop.glsl\" includes itself");
}

TEST(ShaderSourceTest, RegionBlocksAreInstantiatedPerRegionWithTheirLines) {
  const std::string text =
      "head\n// @region begin\nfloat f@R() { return x[@D] + y[@T]; }\n// @region end\n"
      "mid\n  // @region begin\n  if (r == @R) f@R();\n  // @region end\ntail\n";
  const gl::ShaderSource s = gl::expandRegionBlocks(
      gl::assembleShader("r.glsl", text, lookupIn({})), {{0, 0, 1}, {5, 2, 3}});
  EXPECT_EQ(s.text,
            "head\n// @region begin\nfloat f0() { return x[0] + y[1]; }\n"
            "float f5() { return x[2] + y[3]; }\n// @region end\nmid\n  // @region begin\n"
            "  if (r == 0) f0();\n  if (r == 5) f5();\n  // @region end\ntail\n");
  EXPECT_EQ(s.where(3), "shaders/r.glsl:3 (region 0)");
  EXPECT_EQ(s.where(4), "shaders/r.glsl:3 (region 5)");
  EXPECT_EQ(s.where(5), "shaders/r.glsl:4");
  EXPECT_EQ(s.where(9), "shaders/r.glsl:7 (region 5)");
  EXPECT_EQ(s.where(11), "shaders/r.glsl:9");
  EXPECT_THROW(
      gl::expandRegionBlocks(gl::assembleShader("r.glsl", "// @region begin\nx\n", lookupIn({})),
                             {{0, 0, 0}}),
      gl::ShaderError);
}

TEST(ShaderSourceTest, PreambleComesFirstAndIsNamedAsSuch) {
  const gl::ShaderSource s =
      gl::withPreamble(gl::assembleShader("p.glsl", "body\n", lookupIn({})), {{"A"}, {"B", "2"}});
  EXPECT_EQ(s.text, "#version 450 core\n#define A 1\n#define B 2\nbody\n");
  EXPECT_EQ(s.where(2), "shaders/p.glsl (preamble)");
  EXPECT_EQ(s.where(4), "shaders/p.glsl:1");
}

TEST(ShaderSourceTest, InfoLogsOfEveryCompilerNameTheFileAndLine) {
  const std::map<std::string, std::string, std::less<>> files = {{"part.glsl", "p1\np2\np3\n"}};
  const gl::ShaderSource s = gl::withPreamble(
      gl::expandRegionBlocks(
          gl::assembleShader("main.glsl",
                             "m1\n#include \"part.glsl\"\n// @region begin\nr@R\n// @region end\n",
                             lookupIn(files)),
          {{3, 0, 0}}),
      {{"X"}});
  // Lines: 1 #version, 2 #define, 3 m1, 4-6 part.glsl, 7 begin, 8 r3, 9 end.
  EXPECT_EQ(gl::annotateInfoLog("0:5(7): error: `x' undeclared\n", s),
            "shaders/part.glsl:2:7: error: `x' undeclared\n");
  EXPECT_EQ(gl::annotateInfoLog("0(8) : error C1008: undefined variable\n", s),
            "shaders/main.glsl:4: (region 3) error C1008: undefined variable\n");
  EXPECT_EQ(
      gl::annotateInfoLog("ERROR: 0:3: 'm1' : syntax error\nERROR: 1 compilation errors.\n", s),
      "shaders/main.glsl:1: ERROR: 'm1' : syntax error\n"
      "shaders/main.glsl: ERROR: 1 compilation errors.\n");
  EXPECT_EQ(gl::annotateInfoLog("0:2(1): error: bad define\n", s),
            "shaders/main.glsl: (preamble line 2) error: bad define\n");
  EXPECT_EQ(gl::annotateInfoLog("0:99(1): error: past the end\n", s),
            "shaders/main.glsl:99:1: error: past the end\n");
}

TEST(ShaderSourceTest, EmbeddedRaycastShaderAssemblesWithoutIncludeLinesLeft) {
  const gl::ShaderSource s = gl::assembleShader("raycast.glsl");
  EXPECT_EQ(s.text.find("#include"), std::string::npos);
  EXPECT_EQ(s.text.find("#line"), std::string::npos);
  EXPECT_EQ(s.lines.size(),
            static_cast<std::size_t>(std::count(s.text.begin(), s.text.end(), '\n')));
}

}  // namespace
}  // namespace lensroom
