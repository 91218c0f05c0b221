// The headless context renders into an FBO and reads the exact pixels back.
#include <GL/glcorearb.h>

#include <array>
#include <cstdint>
#include <string>
#include <vector>

#include "renderer/gl/shader_program.h"
#include "tests/gl/gl_fixture.h"

namespace lensroom::test {
namespace {

class EglContextGlTest : public GlTest {};

TEST_F(EglContextGlTest, ReportsA45CoreContext) {
  GLint major = 0, minor = 0, profile = 0;
  glGetIntegerv(GL_MAJOR_VERSION, &major);
  glGetIntegerv(GL_MINOR_VERSION, &minor);
  glGetIntegerv(GL_CONTEXT_PROFILE_MASK, &profile);
  EXPECT_GE(major * 10 + minor, 45) << context_->info().glVersion;
  EXPECT_TRUE(profile & GL_CONTEXT_CORE_PROFILE_BIT);
  EXPECT_FALSE(context_->info().glRenderer.empty());
}

TEST_F(EglContextGlTest, DrawsIntoAnFboAndReadsExactPixelsBack) {
  constexpr int kW = 7, kH = 5;  // odd sizes catch row-alignment mistakes
  GLuint tex = 0, fbo = 0, vao = 0;
  glCreateTextures(GL_TEXTURE_2D, 1, &tex);
  glTextureStorage2D(tex, 1, GL_RGBA8, kW, kH);
  glCreateFramebuffers(1, &fbo);
  glNamedFramebufferTexture(fbo, GL_COLOR_ATTACHMENT0, tex, 0);
  ASSERT_EQ(glCheckNamedFramebufferStatus(fbo, GL_FRAMEBUFFER), GLenum(GL_FRAMEBUFFER_COMPLETE));
  glBindFramebuffer(GL_FRAMEBUFFER, fbo);
  glViewport(0, 0, kW, kH);
  glCreateVertexArrays(1, &vao);
  glBindVertexArray(vao);

  // Colours exactly representable in 8 bits (k/255), so the readback must be bit-exact.
  gl::ShaderProgram program(
      {{GL_VERTEX_SHADER, "fullscreen.vert.glsl"}, {GL_FRAGMENT_SHADER, "solid.frag.glsl"}});
  program.use();
  glUniform4f(program.uniform("uColor"), 51.0f / 255, 102.0f / 255, 204.0f / 255, 1.0f);
  glDrawArrays(GL_TRIANGLES, 0, 3);

  std::vector<std::uint8_t> pixels(kW * kH * 4, 0);
  glPixelStorei(GL_PACK_ALIGNMENT, 1);
  glReadPixels(0, 0, kW, kH, GL_RGBA, GL_UNSIGNED_BYTE, pixels.data());
  ASSERT_EQ(glGetError(), GLenum(GL_NO_ERROR));
  for (int i = 0; i < kW * kH; ++i) {
    ASSERT_EQ(pixels[i * 4 + 0], 51) << "pixel " << i;
    ASSERT_EQ(pixels[i * 4 + 1], 102) << "pixel " << i;
    ASSERT_EQ(pixels[i * 4 + 2], 204) << "pixel " << i;
    ASSERT_EQ(pixels[i * 4 + 3], 255) << "pixel " << i;
  }
  glDeleteVertexArrays(1, &vao);
  glDeleteFramebuffers(1, &fbo);
  glDeleteTextures(1, &tex);
}

TEST_F(EglContextGlTest, GlslErrorsNameTheFileAndLine) {
  const std::string bad = "void main() {\n  float x = 1.0;\n  undefinedThing(x);\n}\n";
  try {
    gl::compileStage(GL_FRAGMENT_SHADER, "broken.frag.glsl", bad, {});
    FAIL() << "a broken shader compiled";
  } catch (const gl::ShaderError& e) {
    const std::string msg = e.what();
    EXPECT_NE(msg.find("shaders/broken.frag.glsl:3"), std::string::npos) << msg;
  }
}

TEST(EglPlatformTest, ForcingSurfacelessOrDeviceWorksOrSaysWhy) {
  int opened = 0;
  for (auto p : {gl::EglPlatform::Device, gl::EglPlatform::Surfaceless}) {
    try {
      auto ctx = gl::EglContext::create(p);
      EXPECT_EQ(ctx->info().platform, p == gl::EglPlatform::Device ? "device" : "surfaceless");
      ++opened;
    } catch (const gl::EglError& e) {
      // Some drivers offer only one of the two; the message must say which step failed.
      EXPECT_NE(std::string(e.what()).find("EGL"), std::string::npos);
    }
  }
  if (opened == 0 && !inCi()) GTEST_SKIP() << "no EGL here";
  EXPECT_GE(opened, 1) << "neither EGL platform opened";
}

}  // namespace
}  // namespace lensroom::test
