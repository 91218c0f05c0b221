// The bird's-eye view's lens outlines (client/outline.h) from a real session's state message:
// each outline lies at the pixels its lens's pose projects to under the renderer's own camera
// convention (renderer/core pixelRay), with its owner's name, colour, controller and locks.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <cstring>
#include <fstream>
#include <iostream>
#include <set>
#include <sstream>

#include <glm/gtc/quaternion.hpp>

#include "client/outline.h"
#include "renderer/core/camera.h"
#include "server/default_scene.h"
#include "server/server.h"
#include "tests/support/test_support.h"

namespace lensroom::client {
namespace {

server::ServerConfig config() {
  server::ServerConfig c;
  c.users = {{"rad", "Radiologist", "radiologist", "token-radiologist-0001"},
             {"sur", "Surgeon", "surgeon", "token-surgeon-00000001"},
             {"obs", "Observer", "observer", "token-observer-0000001"}};
  return c;
}

nlohmann::json sessionState() {
  const server::Session s = server::sessionForConfig(config(), server::builtinScene(16, 64));
  return s.stateJson(0);
}

Camera coreCamera(const nlohmann::json& c) {
  Camera cam;
  cam.projection =
      c.at("projection") == "orthographic" ? Projection::Orthographic : Projection::Perspective;
  auto v3 = [&](const char* k) {
    const auto& a = c.at(k);
    return glm::dvec3(a.at(0).get<double>(), a.at(1).get<double>(), a.at(2).get<double>());
  };
  cam.eye = v3("eye");
  cam.target = v3("target");
  cam.up = v3("up");
  cam.fovYDegrees = c.at("fov_y_deg").get<double>();
  cam.orthoHeightMm = c.at("ortho_height_mm").get<double>();
  return cam;
}

// The world corners of a box lens as the state gives it.
std::vector<glm::dvec3> boxCorners(const nlohmann::json& lens) {
  auto v3 = [&](const char* k) {
    const auto& a = lens.at(k);
    return glm::dvec3(a.at(0).get<double>(), a.at(1).get<double>(), a.at(2).get<double>());
  };
  const auto& q = lens.at("orientation");
  const glm::dmat3 r = glm::mat3_cast(glm::dquat(q.at(0).get<double>(), q.at(1).get<double>(),
                                                 q.at(2).get<double>(), q.at(3).get<double>()));
  std::vector<glm::dvec3> out;
  for (double x : {-0.5, 0.5})
    for (double y : {-0.5, 0.5})
      for (double z : {-0.5, 0.5})
        out.push_back(v3("position") + r * (glm::dvec3(x, y, z) * v3("size")));
  return out;
}

// For each projection: every box corner is an end point of its outline, at the window pixel whose
// renderer ray passes through that corner.
TEST(LensOutlines, LieWhereTheLensPosesProjectUnderTheRenderersCamera) {
  for (const char* projection : {"perspective", "orthographic"}) {
    SCOPED_TRACE(projection);
    nlohmann::json state = sessionState();
    state["birdseye"]["camera"]["projection"] = projection;
    // Off the view axis and turned, so that no mirror image of an outline is the outline.
    double k = 1.0;
    for (auto& u : state["users"]) {
      if (!u.contains("lens") || !u["lens"].is_object()) continue;
      u["lens"]["shape"] = "box";
      u["lens"]["position"] = {9.0 * k, -3.0 * k, 6.0 * k};
      const glm::dquat q = glm::normalize(glm::dquat(0.8, 0.3 * k, -0.4, 0.2));
      u["lens"]["orientation"] = {q.w, q.x, q.y, q.z};
      k = -1.5;
    }
    const int w = 320, h = 200;  // the frame; drawn at a rect of another size and place
    const Rect rect{40, 30, 480, 300};
    const auto outlines = lensOutlines(state, static_cast<double>(w) / h, rect);
    ASSERT_EQ(outlines.size(), 2u) << "rad's and sur's lenses (the observer has none)";
    const Camera cam = coreCamera(state["birdseye"]["camera"]);
    for (const LensOutline& o : outlines) {
      SCOPED_TRACE(o.owner);
      EXPECT_EQ(o.segments.size(), 24u) << "12 edges";
      const nlohmann::json* lens = nullptr;
      for (const auto& u : state["users"])
        if (u["id"] == o.owner) lens = &u["lens"];
      ASSERT_NE(lens, nullptr);
      for (const glm::dvec3& corner : boxCorners(*lens)) {
        bool found = false;
        for (const glm::dvec2& e : o.segments) {
          // The window point back to the frame's pixel coordinates, then the renderer's ray.
          const double px = (e.x - rect.x) / rect.w * w - 0.5,
                       py = (e.y - rect.y) / rect.h * h - 0.5;
          const Ray ray = pixelRay(cam, w, h, px, py);
          const glm::dvec3 d = corner - ray.origin;
          const double off = glm::length(d - glm::dot(d, ray.direction) * ray.direction);
          if (off < 1e-6 * (1.0 + glm::length(d))) found = true;
        }
        EXPECT_TRUE(found) << "corner (" << corner.x << ", " << corner.y << ", " << corner.z
                           << ") is no end point of the outline";
      }
    }
  }
}

TEST(LensOutlines, NameTheirOwnersControllersAndLocks) {
  nlohmann::json state = sessionState();
  for (auto& u : state["users"]) {
    if (u["id"] == "sur") {
      u["controller"] = "rad";
      u["locks"]["depth_only"] = true;
    }
  }
  const auto outlines = lensOutlines(state, 1.0, Rect{0, 0, 256, 256});
  ASSERT_EQ(outlines.size(), 2u);
  std::set<std::string> labels;
  for (const auto& o : outlines) labels.insert(o.label);
  EXPECT_TRUE(labels.count("Radiologist")) << *labels.begin();
  EXPECT_TRUE(labels.count("Surgeon <- rad [locked]")) << *labels.rbegin();
  const Rgba a = outlines[0].colour, b = outlines[1].colour;
  EXPECT_FALSE(a.r == b.r && a.g == b.g && a.b == b.b) << "one colour per owner";
  // Drawn: the lines and the label in the owner's colour.
  std::vector<HudVertex> v;
  appendOutlines(v, outlines);
  const auto inColour = std::count_if(v.begin(), v.end(), [&](const HudVertex& x) {
    return x.r == a.r && x.g == a.g && x.b == a.b;
  });
  EXPECT_GE(inColour, static_cast<long>(6 * outlines[0].segments.size() / 2));
}

TEST(LensOutlines, SkipWhatCannotBeShown) {
  nlohmann::json state = sessionState();
  for (auto& u : state["users"]) {
    if (u["id"] == "rad") u["lens"]["enabled"] = false;
  }
  EXPECT_EQ(lensOutlines(state, 1.0, Rect{0, 0, 64, 64}).size(), 1u) << "a disabled lens";
  // Behind a perspective eye: nothing is drawn, and the label has nowhere to go.
  nlohmann::json behind = sessionState();
  auto& cam = behind["birdseye"]["camera"];
  cam["projection"] = "perspective";
  const nlohmann::json eye = cam["eye"], target = cam["target"];
  for (int i = 0; i < 3; ++i) {
    cam["target"][i] = 2.0 * eye[i].get<double>() - target[i].get<double>();
  }
  for (const auto& o : lensOutlines(behind, 1.0, Rect{0, 0, 64, 64})) {
    EXPECT_TRUE(o.segments.empty()) << o.owner;
    EXPECT_FALSE(o.visible) << o.owner;
  }
  // A state without users, camera or lenses in the expected form draws nothing and throws nothing.
  for (const char* bad :
       {R"({})", R"({"users":3,"birdseye":{}})",
        R"({"users":[{"id":"x","lens":"box"}],"birdseye":{"camera":1}})",
        R"({"users":[{"id":"x","lens":{"size":"big"}}],"birdseye":{"camera":{}}})"}) {
    SCOPED_TRACE(bad);
    EXPECT_NO_THROW((void)lensOutlines(nlohmann::json::parse(bad), 1.0, Rect{0, 0, 8, 8}));
  }
}

// The table of cases that web/outline.js is held to as well (tests/web/outline_cases.json, run in
// the browser by tests/web/outline_cases.js): each case's state, aspect and rect, and the outlines
// drawn from them. LENSROOM_WRITE_OUTLINE_CASES=1 rewrites every case's expect from this drawer.
using Ordered = nlohmann::ordered_json;

constexpr double kCaseTolerancePx = 1e-6;

Ordered caseJson(const LensOutline& o) {
  Ordered segments = Ordered::array();
  for (const glm::dvec2& p : o.segments) segments.push_back({p.x, p.y});
  return Ordered{{"owner", o.owner},
                 {"label", o.label},
                 {"colour", {o.colour.r, o.colour.g, o.colour.b, o.colour.a}},
                 {"visible", o.visible},
                 {"anchor", {o.anchor.x, o.anchor.y}},
                 {"segments", segments}};
}

// JSON on one line: [1, 2], {"x": 0, "y": 0}.
std::string inlineJson(const Ordered& j) {
  if (!j.is_structured()) return j.dump();
  std::string s = j.is_array() ? "[" : "{";
  bool first = true;
  for (auto it = j.begin(); it != j.end(); ++it) {
    if (!first) s += ", ";
    first = false;
    if (j.is_object()) s += Ordered(it.key()).dump() + ": ";
    s += inlineJson(it.value());
  }
  return s + (j.is_array() ? "]" : "}");
}

// The table as people edit it: what fits stays on one line, a list of points has two a line (the
// segments' pairs).
void writeJson(std::ostream& os, const Ordered& j, int indent) {
  const std::string one = inlineJson(j);
  if (!j.is_structured() || j.empty() || indent + one.size() <= 100) {
    os << one;
    return;
  }
  const std::string pad(indent, ' '), in(indent + 2, ' ');
  const bool points = j.is_array() && std::all_of(j.begin(), j.end(), [](const Ordered& e) {
                        return e.is_array() && e.size() == 2 && e[0].is_number();
                      });
  os << (j.is_array() ? "[\n" : "{\n");
  std::size_t i = 0;
  for (auto it = j.begin(); it != j.end(); ++it, ++i) {
    if (i > 0) os << (points && i % 2 == 1 ? ", " : ",\n");
    if (!(points && i % 2 == 1)) os << in;
    if (j.is_object()) os << Ordered(it.key()).dump() << ": ";
    writeJson(os, it.value(), indent + 2);
  }
  os << "\n" << pad << (j.is_array() ? "]" : "}");
}

// A window point as the table writes it, every digit (a failure shows what differed).
std::string pointJson(const glm::dvec2& p) {
  return inlineJson(Ordered{p.x, p.y});
}

bool near(const Ordered& expect, double actual) {
  return expect.is_number() && std::abs(expect.get<double>() - actual) <= kCaseTolerancePx;
}
bool nearPoint(const Ordered& expect, const glm::dvec2& actual) {
  return expect.is_array() && expect.size() == 2 && near(expect[0], actual.x) &&
         near(expect[1], actual.y);
}

TEST(OutlineCases, EveryCaseOfTheSharedTableIsDrawnAsListed) {
  const std::filesystem::path path = test::sourceDir() / "tests" / "web" / "outline_cases.json";
  const std::string text = test::readFile(path);
  ASSERT_FALSE(text.empty()) << path << " cannot be read (LENSROOM_SOURCE_DIR?)";
  Ordered table = Ordered::parse(text);
  ASSERT_TRUE(table.contains("cases") && table["cases"].is_array()) << path;
  EXPECT_GE(table["cases"].size(), 8u);
  const char* w = std::getenv("LENSROOM_WRITE_OUTLINE_CASES");
  const bool write = w != nullptr && std::strcmp(w, "1") == 0;
  std::set<std::string> names;
  for (Ordered& c : table["cases"]) {
    const std::string name = c.value("name", "");
    SCOPED_TRACE(name);
    EXPECT_TRUE(names.insert(name).second) << name << ": a second case of this name";
    const Ordered& r = c.at("rect");
    for (const char* k : {"x", "y", "w", "h"}) {
      const double v = r.at(k).get<double>();
      EXPECT_EQ(static_cast<double>(static_cast<float>(v)), v)
          << name << ": rect." << k << " is no float (the client's Rect is), so the drawers differ";
    }
    const Rect rect{r.at("x").get<float>(), r.at("y").get<float>(), r.at("w").get<float>(),
                    r.at("h").get<float>()};
    const auto outlines = lensOutlines(nlohmann::json::parse(c.at("state").dump()),
                                       c.at("aspect").get<double>(), rect);
    if (write) {
      Ordered expect = Ordered::array();
      for (const LensOutline& o : outlines) expect.push_back(caseJson(o));
      c["expect"] = expect;
      continue;
    }
    const Ordered& expect = c.at("expect");
    if (outlines.size() != expect.size()) {
      ADD_FAILURE() << name << ": " << outlines.size() << " outlines, the table lists "
                    << expect.size();
      continue;
    }
    for (std::size_t i = 0; i < outlines.size(); ++i) {
      const LensOutline& o = outlines[i];
      const Ordered& e = expect[i];
      const std::string what = name + ": outline " + std::to_string(i) + " (" + o.owner + ")";
      EXPECT_EQ(o.owner, e.value("owner", "")) << what;
      EXPECT_EQ(o.label, e.value("label", "")) << what;
      EXPECT_EQ(o.visible, e.value("visible", !o.visible)) << what;
      const Ordered colour = e.value("colour", Ordered());
      EXPECT_TRUE(colour.is_array() && colour.size() == 4 && near(colour[0], o.colour.r) &&
                  near(colour[1], o.colour.g) && near(colour[2], o.colour.b) &&
                  near(colour[3], o.colour.a))
          << what << ": colour " << inlineJson(colour);
      EXPECT_TRUE(nearPoint(e.value("anchor", Ordered()), o.anchor))
          << what << ": anchor " << pointJson(o.anchor) << ", the table lists "
          << inlineJson(e.value("anchor", Ordered()));
      const Ordered segments = e.value("segments", Ordered::array());
      if (segments.size() != o.segments.size()) {
        ADD_FAILURE() << what << ": " << o.segments.size() << " segment ends, the table lists "
                      << segments.size();
        continue;
      }
      for (std::size_t k = 0; k < segments.size(); ++k) {
        EXPECT_TRUE(nearPoint(segments[k], o.segments[k]))
            << what << ": segment end " << k << " " << pointJson(o.segments[k])
            << ", the table lists " << inlineJson(segments[k]);
      }
    }
  }
  if (write) {
    std::ostringstream os;
    writeJson(os, table, 0);
    os << "\n";
    std::ofstream(path, std::ios::binary) << os.str();
    std::cout << "rewrote the expected outlines of " << path << "\n";
  }
}

}  // namespace
}  // namespace lensroom::client
