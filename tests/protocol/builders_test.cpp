// The typed client messages and their wire form: toJson() is the inverse of the parser, for every
// message type, with every member set and with none, and for every seed of the fuzz corpus.
#include <filesystem>
#include <fstream>
#include <sstream>

#include <gtest/gtest.h>

#include "protocol/messages.h"
#include "tests/support/json_numbers.h"
#include "tests/support/test_support.h"

namespace lensroom::protocol {
namespace {

void expectRoundTrip(const Body& body, std::optional<std::int64_t> seq = std::nullopt) {
  const nlohmann::json j = toJson(body, seq);
  const ParseResult r = parseClientDocument(j);
  ASSERT_TRUE(r.message) << j.dump() << " -> " << r.error.message;
  EXPECT_EQ(r.message->type, messageTypeName(body));
  EXPECT_EQ(r.message->seq, seq);
  EXPECT_TRUE(r.message->body == body) << j.dump();
}

TEST(Builders, EveryMessageWithEveryMemberRoundTrips) {
  const Target t = "sur";
  expectRoundTrip(
      Hello{.protocol = kProtocolVersion, .token = "token-radiologist-0001", .name = "Dr A"}, 0);
  expectRoundTrip(LensPose{.target = t,
                           .position = {1.5, -2, 300},
                           .orientation = {0.5, 0.5, -0.5, 0.5},
                           .deviceTimeUs = 123456789},
                  7);
  expectRoundTrip(LensNudge{.target = t, .translateMm = {1, 2, 3}, .rotateRad = {0.1, -0.2, 0.3}},
                  8);
  expectRoundTrip(SliceScroll{.target = t, .delta = -0.25, .depth = std::nullopt});
  expectRoundTrip(SliceScroll{.target = std::nullopt, .delta = std::nullopt, .depth = 0.75});
  expectRoundTrip(SetAssignment{.target = t,
                                .region = "focus",
                                .mode = "subvolume",
                                .dataset = "ct",
                                .transferFunction = "bone",
                                .sliceDepth = 0.5,
                                .subvolume = std::array<double, 2>{0.25, 0.75},
                                .subvolumeFromHistory = true,
                                .chromadepth = false,
                                .shading = true},
                  9);
  expectRoundTrip(SetPreset{.target = t,
                            .name = "focus-slice",
                            .context = "mri",
                            .contextTf = "ctx",
                            .focus = "ct",
                            .focusTf = "bone"});
  expectRoundTrip(TraceSettings{.target = t,
                                .spanS = 3,
                                .paused = true,
                                .enabled = false,
                                .wUser = 0.35,
                                .distanceWeight = true,
                                .distanceFalloffMm = 80.0});
  for (auto a :
       {Sculpt::Action::Save, Sculpt::Action::Undo, Sculpt::Action::Redo, Sculpt::Action::Clear}) {
    expectRoundTrip(Sculpt{.action = a});
  }
  expectRoundTrip(CameraSet{.view = "birdseye",
                            .projection = "orthographic",
                            .eye = glm::dvec3(0, -500, 0),
                            .target = glm::dvec3(0.0),
                            .up = glm::dvec3(0, 0, 1),
                            .fovYDeg = 40.0,
                            .orthoHeightMm = 250.0});
  expectRoundTrip(ViewportSet{.view = "self", .width = 640, .height = 480});
  expectRoundTrip(Subscribe{.views = {"self", "birdseye", "sur"}});
  expectRoundTrip(Subscribe{});
  expectRoundTrip(TakeControl{.target = "sur"});
  expectRoundTrip(ReleaseControl{.target = "sur"});
  expectRoundTrip(LockDof{.target = "sur",
                          .translation = {true, false, true},
                          .rotation = {false, true, false},
                          .depthOnly = false});
  expectRoundTrip(LockDof{.target = "sur", .translation = {}, .rotation = {}, .depthOnly = true});
  expectRoundTrip(CopyLens{.target = "sur"});
  expectRoundTrip(CopyLens{.target = "sur", .assignment = true});
  expectRoundTrip(LensShape{.shape = "box"});
  expectRoundTrip(SliceHistorySettings{.spanS = 0.0});
  expectRoundTrip(SliceHistorySettings{.target = "sur", .spanS = 6.5});
  expectRoundTrip(LensShape{.target = "sur", .shape = "sphere", .sizeMm = glm::dvec3(4, 5, 6)});
}

TEST(Builders, MembersAtTheirDefaultsAreLeftOut) {
  EXPECT_EQ(toJson(LensNudge{.target = std::nullopt, .translateMm = {0, 0, 1}, .rotateRad = {}}),
            nlohmann::json::parse(R"({"type":"lens_nudge","translate_mm":[0.0,0.0,1.0]})"));
  EXPECT_EQ(toJson(LensNudge{.target = std::nullopt, .translateMm = {}, .rotateRad = {0, 0, 0.5}}),
            nlohmann::json::parse(R"({"type":"lens_nudge","rotate_rad":[0.0,0.0,0.5]})"));
  // A nudge of nothing still says what it is: the parser needs one of the two.
  expectRoundTrip(LensNudge{});
  EXPECT_EQ(toJson(TraceSettings{.target = std::nullopt,
                                 .spanS = std::nullopt,
                                 .paused = std::nullopt,
                                 .enabled = true,
                                 .wUser = std::nullopt,
                                 .distanceWeight = std::nullopt},
                   3),
            nlohmann::json::parse(R"({"type":"trace","enabled":true,"seq":3})"));
  EXPECT_EQ(toJson(Hello{.protocol = kProtocolVersion, .token = "t", .name = ""}),
            nlohmann::json::parse(R"({"type":"hello","protocol":1,"token":"t"})"));
}

// Every valid message of the fuzz seed corpus parses, builds and parses again to the same wire
// form.
TEST(Builders, EverySeedOfTheCorpusRoundTrips) {
  const std::filesystem::path dir = test::sourceDir() / "tests/fuzz/corpus/client_message";
  int valid = 0;
  for (const auto& entry : std::filesystem::directory_iterator(dir)) {
    std::ifstream in(entry.path(), std::ios::binary);
    std::stringstream text;
    text << in.rdbuf();
    const ParseResult first = parseClientMessage(text.str());
    if (!first.message) continue;
    ++valid;
    const nlohmann::json built = toJson(first.message->body, first.message->seq);
    const ParseResult again = parseClientDocument(built);
    ASSERT_TRUE(again.message) << entry.path() << ": " << built.dump() << " -> "
                               << again.error.message;
    EXPECT_TRUE(test::nearlyEqual(toJson(again.message->body, again.message->seq), built))
        << entry.path();
    // What the sender wrote and what the builder writes mean the same (members at their defaults
    // may be left out).
    EXPECT_TRUE(test::nearlyEqual(
        toJson(first.message->body, first.message->seq),
        toJson(parseClientDocument(first.message->raw).message->body, first.message->seq)));
  }
  EXPECT_GE(valid, 10) << "the corpus has a seed of most message types";
}

}  // namespace
}  // namespace lensroom::protocol
