// GLSL compile errors from the driver, named by the file and line of the assembled source.
#include "renderer/gl/shader_program.h"

#include <gtest/gtest.h>

#include <map>
#include <string>

#include "tests/gl/gl_fixture.h"

namespace lensroom {
namespace {

class ShaderProgramGlTest : public test::GlTest {};

std::string compileError(const gl::ShaderSource& source) {
  try {
    glDeleteShader(gl::compileStage(GL_FRAGMENT_SHADER, source, {{"LR_TEST"}}));
  } catch (const gl::ShaderError& e) {
    return e.what();
  }
  return "compiled";
}

TEST_F(ShaderProgramGlTest, ErrorsInIncludedFilesAndRegionBlocksNameTheirFileAndLine) {
  const std::map<std::string, std::string, std::less<>> files = {
      {"part.glsl", "float ok() { return 1.0; }\nfloat bad() { return missingInPart; }\n"}};
  const gl::ShaderLookup lookup = [&files](std::string_view name) -> std::string_view {
    auto it = files.find(name);
    if (it == files.end()) throw std::out_of_range(std::string(name));
    return it->second;
  };
  const std::string fine = "out vec4 c;\nvoid main() { c = vec4(1.0); }\n";
  const std::string inPart =
      compileError(gl::assembleShader("main.frag.glsl", "#include \"part.glsl\"\n" + fine, lookup));
  EXPECT_NE(inPart.find("shaders/part.glsl:2"), std::string::npos) << inPart;

  const std::string region =
      "// @region begin\nfloat f@R() { return 1.0; }\n#if @R == 2\nfloat g() { return "
      "missingInRegion; }\n#endif\n// @region end\n" +
      fine;
  const std::string inRegion = compileError(gl::expandRegionBlocks(
      gl::assembleShader("main.frag.glsl", region, lookup), {{0, 0, 0}, {2, 0, 0}}));
  EXPECT_NE(inRegion.find("shaders/main.frag.glsl:4"), std::string::npos) << inRegion;
  EXPECT_NE(inRegion.find("(region 2)"), std::string::npos) << inRegion;
}

}  // namespace
}  // namespace lensroom
