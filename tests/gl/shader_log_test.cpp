// Driver info logs rewritten to name the shader file and line: text only, no GL context.
#include <gtest/gtest.h>

#include <string>

#include "renderer/gl/shader_source.h"

namespace lensroom::test {
namespace {

TEST(ShaderInfoLogTest, MesaAndNvidiaLogsNameFileAndLine) {
  const std::string mesa = gl::annotateInfoLog("0:12(7): error: `x' undeclared\n", "a.glsl");
  EXPECT_EQ(mesa, "shaders/a.glsl:12:7: error: `x' undeclared\n");
  const std::string nv = gl::annotateInfoLog("0(33) : error C1008: undefined variable\n", "b.glsl");
  EXPECT_EQ(nv, "shaders/b.glsl:33: error C1008: undefined variable\n");
  EXPECT_EQ(gl::annotateInfoLog("free text\n", "c.glsl"), "shaders/c.glsl: free text\n");
}

}  // namespace
}  // namespace lensroom::test
