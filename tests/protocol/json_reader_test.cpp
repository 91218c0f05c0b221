#include "protocol/json_reader.h"

#include <gtest/gtest.h>

#include <cmath>
#include <functional>
#include <limits>

using namespace lensroom;
using nlohmann::json;

namespace {
std::string err(const std::function<void()>& f) {
  try {
    f();
  } catch (const JsonPathError& e) {
    return e.what();
  }
  return "(no error)";
}
}  // namespace

TEST(JsonReader, PathsAndTypes) {
  const json doc = json::parse(R"({"a": {"b/c": [1, "x", true, 2.5]}, "q": [1, 0, 0, 0]})");
  JsonReader r(doc);
  auto arr = r.at("a").at("b/c").array();
  EXPECT_EQ(arr[0].integer(), 1);
  EXPECT_EQ(err([&] { arr[1].number(); }), "/a/b~1c/1: expected a number, got string");
  EXPECT_EQ(err([&] { arr[3].integer(); }), "/a/b~1c/3: expected an integer, got 2.5");
  EXPECT_EQ(err([&] { arr[0].number(2, 3); }), "/a/b~1c/0: number 1 out of range [2.0, 3.0]");
  EXPECT_EQ(err([&] { r.at("missing"); }), "/: missing member \"missing\"");
  EXPECT_EQ(err([&] { r.allowOnly({"a"}); }), "/q: unknown member");
  EXPECT_EQ(err([&] { r.at("q").array(3, 3); }), "/q: expected 3 elements, got 4");
  EXPECT_EQ(err([&] {
              arr[1].oneOf({"volume", "slice"}, "mode");
            }),
            "/a/b~1c/1: unknown mode \"x\" (expected one of: volume, slice)");
}

TEST(JsonReader, NonFiniteAndQuaternions) {
  json doc = {{"inf", std::numeric_limits<double>::infinity()},
              {"nan", std::nan("")},
              {"q", {0.0, 0.0, 1.0004, 0.0}},
              {"bad", {0.0, 0.0, 1.1, 0.0}},
              {"zero", {0, 0, 0, 0}}};
  JsonReader r(doc);
  EXPECT_EQ(err([&] { r.at("inf").number(); }), "/inf: number is not finite");
  EXPECT_EQ(err([&] { r.at("nan").number(); }), "/nan: number is not finite");
  const glm::dquat q = r.at("q").quaternion();
  // One division by the norm: unit length to rounding.
  EXPECT_NEAR(glm::length(q), 1.0, 1e-15);
  EXPECT_EQ(err([&] {
              r.at("bad").quaternion();
            }).rfind("/bad: quaternion [w, x, y, z] must have unit length", 0),
            0u);
  EXPECT_EQ(err([&] { r.at("zero").quaternion(); }).rfind("/zero: quaternion", 0), 0u);
}

TEST(JsonReader, Mat4RoundTrip) {
  glm::dmat4 m(1.0);
  m[3] = glm::dvec4(1, 2, 3, 1);
  m[0][1] = 0.5;
  const json j = jsonMat4RowMajor(m);
  EXPECT_EQ(j[0][3], 1.0) << "row-major: translation in the last column";
  EXPECT_EQ(JsonReader(j).mat4RowMajor(), m);
}
