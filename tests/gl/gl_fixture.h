#pragma once
// Fixture for *_gltest.cpp: one EGL context per test. A test skips only when no EGL display can be
// opened at all, and under CI=true that is a failure.
#include <gtest/gtest.h>

#include <memory>

#include "renderer/gl/egl_context.h"
#include "renderer/gl/gl_raycaster.h"
#include "tests/support/test_support.h"

namespace lensroom::test {

class GlTest : public ::testing::Test {
 protected:
  void SetUp() override {
    try {
      context_ = gl::EglContext::create();
    } catch (const gl::EglError& e) {
      if (inCi()) FAIL() << "CI=true and no EGL context: " << e.what();
      GTEST_SKIP() << "no EGL here: " << e.what();
    }
  }
  std::unique_ptr<gl::EglContext> context_;
};

// GlTest with a GlRaycaster on its context (destroyed before the context).
class GlRaycasterTest : public GlTest {
 protected:
  void SetUp() override {
    GlTest::SetUp();
    if (IsSkipped() || HasFatalFailure()) return;
    glr_ = std::make_unique<gl::GlRaycaster>();
  }
  void TearDown() override { glr_.reset(); }
  std::unique_ptr<gl::GlRaycaster> glr_;
};

}  // namespace lensroom::test
