// Validation of every client message before it may touch state (pure: no sockets, no scene).
#include <cmath>
#include <string>

#include <gtest/gtest.h>

#include "protocol/frame_header.h"
#include "protocol/messages.h"

namespace lensroom::protocol {
namespace {

ProtocolError refused(const std::string& text, Limits limits = {}) {
  const ParseResult r = parseClientMessage(text, limits);
  EXPECT_FALSE(r.message.has_value()) << text;
  return r.error;
}

template <typename T>
T accepted(const std::string& text) {
  const ParseResult r = parseClientMessage(text);
  EXPECT_TRUE(r.message.has_value()) << text << " -> " << r.error.message;
  if (!r.message) return T{};
  EXPECT_TRUE(std::holds_alternative<T>(r.message->body)) << text;
  return std::get<T>(r.message->body);
}

TEST(Messages, HelloIsParsed) {
  const auto h =
      accepted<Hello>(R"({"type":"hello","protocol":1,"token":"abc","name":"Dr A","seq":0})");
  EXPECT_EQ(h.protocol, 1);
  EXPECT_EQ(h.token, "abc");
  EXPECT_EQ(h.name, "Dr A");
}

TEST(Messages, SyntaxErrorsAreBadJson) {
  EXPECT_EQ(refused("{\"type\":").code, ErrorCode::BadJson);
  EXPECT_EQ(refused("").code, ErrorCode::BadJson);
  // JSON has no NaN or Infinity literals: a sender that writes them sends broken JSON.
  EXPECT_EQ(refused(R"({"type":"lens_pose","position":[NaN,0,0],"orientation":[1,0,0,0]})").code,
            ErrorCode::BadJson);
  EXPECT_EQ(
      refused(R"({"type":"lens_pose","position":[Infinity,0,0],"orientation":[1,0,0,0]})").code,
      ErrorCode::BadJson);
}

TEST(Messages, ShapeErrors) {
  EXPECT_EQ(refused("[1,2]").code, ErrorCode::BadMessage);
  EXPECT_EQ(refused(R"({"seq":1})").code, ErrorCode::BadMessage);
  EXPECT_EQ(refused(R"({"type":7})").code, ErrorCode::BadMessage);
  const auto e = refused(R"({"type":"teleport"})");
  EXPECT_EQ(e.code, ErrorCode::UnknownType);
  EXPECT_EQ(e.field, "/type");
}

TEST(Messages, ErrorsNameTheField) {
  auto e = refused(R"({"type":"lens_pose","position":[0,"x",0],"orientation":[1,0,0,0]})");
  EXPECT_EQ(e.code, ErrorCode::BadField);
  EXPECT_EQ(e.field, "/position/1");
  e = refused(R"({"type":"lens_pose","position":[0,0],"orientation":[1,0,0,0]})");
  EXPECT_EQ(e.field, "/position");
  e = refused(R"({"type":"lens_pose","position":[0,0,0],"orientation":[1,0,0,0],"colour":1})");
  EXPECT_EQ(e.field, "/colour");  // unknown members are refused, not ignored
  e = refused(R"({"type":"viewport","width":0,"height":10})");
  EXPECT_EQ(e.field, "/width");
  e = refused(R"({"type":"set_assignment","region":"focus","mode":"volum"})");
  EXPECT_EQ(e.field, "/mode");
  e = refused(R"({"type":"set_assignment","region":"middle"})");
  EXPECT_EQ(e.field, "/region");
  e = refused(R"({"type":"sculpt","action":"explode"})");
  EXPECT_EQ(e.field, "/action");
  e = refused(R"({"type":"subscribe","views":["self",3]})");
  EXPECT_EQ(e.field, "/views/1");
  e = refused(R"({"type":"take_control"})");
  EXPECT_EQ(e.field, "/target");
}

TEST(Messages, RangesAndFiniteness) {
  // 1e999 overflows a double: refused whether the parser calls it an error or infinity.
  const auto e = refused(R"({"type":"lens_pose","position":[1e999,0,0],"orientation":[1,0,0,0]})");
  EXPECT_TRUE(e.code == ErrorCode::BadJson || e.code == ErrorCode::BadField) << e.message;
  EXPECT_EQ(refused(R"({"type":"lens_pose","position":[2e5,0,0],"orientation":[1,0,0,0]})").field,
            "/position/0");
  EXPECT_EQ(refused(R"({"type":"slice_scroll","depth":1.5})").field, "/depth");
  EXPECT_EQ(refused(R"({"type":"slice_scroll","delta":0.1,"depth":0.5})").code,
            ErrorCode::BadField);
  EXPECT_EQ(refused(R"({"type":"trace","w_user":-0.1})").field, "/w_user");
  EXPECT_EQ(refused(R"({"type":"camera","fov_y_deg":0})").field, "/fov_y_deg");
  EXPECT_EQ(refused(R"({"type":"camera","up":[0,0,0]})").field, "/up");
  EXPECT_EQ(refused(R"({"type":"viewport","width":100000,"height":10})").field, "/width");
  EXPECT_EQ(refused(R"({"type":"sculpt","action":"save","seq":-1})").field, "/seq");
}

TEST(Messages, QuaternionsMustBeUnitWithinTolerance) {
  // Within 1e-3 of unit length: accepted and renormalised exactly.
  const auto p =
      accepted<LensPose>(R"({"type":"lens_pose","position":[0,0,0],"orientation":[1.0005,0,0,0]})");
  EXPECT_NEAR(glm::length(p.orientation), 1.0, 1e-15);  // renormalised to rounding
  const auto e = refused(R"({"type":"lens_pose","position":[0,0,0],"orientation":[2,0,0,0]})");
  EXPECT_EQ(e.code, ErrorCode::BadQuaternion);
  EXPECT_EQ(e.field, "/orientation");
  EXPECT_EQ(refused(R"({"type":"lens_pose","position":[0,0,0],"orientation":[0,0,0,0]})").code,
            ErrorCode::BadQuaternion);
  // A wrong element type is a field error, not a norm error.
  EXPECT_EQ(refused(R"({"type":"lens_pose","position":[0,0,0],"orientation":[1,0,"0",0]})").code,
            ErrorCode::BadField);
}

TEST(Messages, StringLengthsAreCapped) {
  Limits l;
  l.maxStringBytes = 8;
  const auto e = refused(R"({"type":"hello","protocol":1,"token":"123456789"})", l);
  EXPECT_EQ(e.code, ErrorCode::BadField);
  EXPECT_EQ(e.field, "/token");
  EXPECT_TRUE(parseClientMessage(R"({"type":"hello","protocol":1,"token":"12345678"})", l).message);
}

TEST(Messages, SeqIsReportedEvenWhenTheMessageIsRefused) {
  const ParseResult r =
      parseClientMessage(R"({"type":"viewport","seq":42,"width":"w","height":1})");
  ASSERT_FALSE(r.message);
  ASSERT_TRUE(r.seq);
  EXPECT_EQ(*r.seq, 42);
  const auto j = errorMessage(r.error, r.seq);
  EXPECT_EQ(j["type"], "error");
  EXPECT_EQ(j["code"], "bad_field");
  EXPECT_EQ(j["field"], "/width");
  EXPECT_EQ(j["seq"], 42);
}

TEST(Messages, EveryTypeParses) {
  accepted<LensNudge>(R"({"type":"lens_nudge","translate_mm":[0,0,1]})");
  accepted<SliceScroll>(R"({"type":"slice_scroll","delta":-0.1})");
  accepted<SetAssignment>(
      R"({"type":"set_assignment","region":"focus","mode":"slice","subvolume":[0.2,0.4]})");
  accepted<SetPreset>(R"({"type":"set_preset","name":"focus-context"})");
  accepted<TraceSettings>(
      R"({"type":"trace","span_s":2,"paused":true,"enabled":true,"w_user":0.3,"distance_weight":false})");
  EXPECT_EQ(
      accepted<TraceSettings>(R"({"type":"trace","distance_falloff_mm":80})").distanceFalloffMm,
      80.0);
  EXPECT_EQ(refused(R"({"type":"trace","distance_falloff_mm":0})").field, "/distance_falloff_mm");
  accepted<Sculpt>(R"({"type":"sculpt","action":"undo"})");
  accepted<CameraSet>(R"({"type":"camera","view":"birdseye","eye":[0,-300,0],"target":[0,0,0]})");
  accepted<ViewportSet>(R"({"type":"viewport","width":64,"height":48})");
  accepted<Subscribe>(R"({"type":"subscribe","views":["self","birdseye"]})");
  accepted<TakeControl>(R"({"type":"take_control","target":"surgeon"})");
  accepted<ReleaseControl>(R"({"type":"release_control","target":"surgeon"})");
  const auto l = accepted<LockDof>(R"({"type":"lock","target":"surgeon","depth_only":true})");
  EXPECT_TRUE(l.depthOnly);
  accepted<CopyLens>(R"({"type":"copy_lens","target":"surgeon"})");
  EXPECT_TRUE(accepted<CopyLens>(R"({"type":"copy_lens","target":"surgeon","assignment":true})")
                  .assignment);
  const auto shape =
      accepted<LensShape>(R"({"type":"lens_shape","shape":"sphere","size_mm":[10,12,30]})");
  EXPECT_EQ(shape.shape, "sphere");
  EXPECT_EQ(shape.sizeMm, glm::dvec3(10, 12, 30));
  EXPECT_EQ(refused(R"({"type":"lens_shape"})").message, "/: needs shape or size_mm");
  EXPECT_EQ(refused(R"({"type":"lens_shape","shape":"cube"})").field, "/shape");
  EXPECT_EQ(refused(R"({"type":"lens_shape","size_mm":[10,0,10]})").field, "/size_mm/1");
  EXPECT_EQ(refused(R"({"type":"lens_shape","size_mm":[10,1e5,10]})").field, "/size_mm/1");
  EXPECT_EQ(
      accepted<SliceHistorySettings>(R"({"type":"slice_history","target":"sur","span_s":4.5})")
          .spanS,
      4.5);
  EXPECT_EQ(refused(R"({"type":"slice_history"})").field, "/span_s");
  EXPECT_EQ(refused(R"({"type":"slice_history","span_s":-1})").field, "/span_s");
  EXPECT_EQ(refused(R"({"type":"slice_history","span_s":2,"entries":[]})").field, "/entries");
  EXPECT_EQ(refused(R"({"type":"lock","target":"s","depth_only":true,"rotation":[true,true,true]})")
                .field,
            "/depth_only");
}

TEST(FrameHeader, RoundTripsAndRefusesGarbage) {
  FrameHeader h;
  h.viewId = 3;
  h.flags = kFrameFullQuality;
  h.frameNumber = 1234567890123ull;
  h.lastInputSeq = 77;
  h.sessionTimeUs = -5;
  h.renderMs = 1.5f;
  h.lensFraction = 0.25f;
  h.width = 640;
  h.height = 480;
  h.quality = 85;
  h.payloadBytes = 3;
  std::vector<std::uint8_t> msg;
  encodeFrameHeader(h, msg);
  ASSERT_EQ(msg.size(), kFrameHeaderBytes);
  msg.insert(msg.end(), {1, 2, 3});
  std::size_t off = 0;
  const auto d = decodeFrameHeader(msg.data(), msg.size(), &off);
  ASSERT_TRUE(d);
  EXPECT_EQ(off, kFrameHeaderBytes);
  EXPECT_EQ(d->viewId, 3u);
  EXPECT_EQ(d->frameNumber, 1234567890123ull);
  EXPECT_EQ(d->lastInputSeq, 77);
  EXPECT_EQ(d->sessionTimeUs, -5);
  EXPECT_EQ(d->renderMs, 1.5f);
  EXPECT_EQ(d->lensFraction, 0.25f);
  EXPECT_EQ(d->width, 640);
  EXPECT_EQ(d->height, 480);
  EXPECT_EQ(d->codec, Codec::Jpeg);
  std::string why;
  EXPECT_FALSE(decodeFrameHeader(msg.data(), msg.size() - 1, &off, &why));  // payload cut short
  EXPECT_FALSE(decodeFrameHeader(msg.data(), 4, &off, &why));
  msg[0] ^= 0xff;
  EXPECT_FALSE(decodeFrameHeader(msg.data(), msg.size(), &off, &why));
  EXPECT_NE(why.find("magic"), std::string::npos);
}

}  // namespace
}  // namespace lensroom::protocol
