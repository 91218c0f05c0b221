// store_view end to end: a session served from a real PACS on loopback (Debian's Orthanc with its
// DICOMweb plugin, tests/core/orthanc_fixture.h), a view stored back into the study it shows as a
// Secondary Capture, found there with the pixels the user was sent; who may store, and the
// answers when there is no study or the PACS has gone.
#include <gtest/gtest.h>

#include <gdcmImageReader.h>

#include <sstream>

#include "client/png_codec.h"
#include "server/data_scene.h"
#include "tests/core/orthanc_fixture.h"
#include "tests/server/ws_test_util.h"
#include "tests/support/test_support.h"

namespace lensroom::test {
namespace {

using nlohmann::json;
namespace fs = std::filesystem;

const fs::path kCt5n =
    "/usr/lib/python3/dist-packages/pydicom/data/test_files/dicomdirtests/98892001/CT5N";
// CT5N's UIDs, read with pydicom (tests/core/io_dicom_test.cpp).
const std::string kStudy = "1.3.6.1.4.1.5962.1.1.0.0.0.1194734704.16302.0.1";
const std::string kSeries = "1.3.6.1.4.1.5962.1.1.0.0.0.1194734704.16302.0.6";

std::optional<json> waitFor(TestClient& c, const std::string& type, std::int64_t seq,
                            std::chrono::seconds timeout = std::chrono::seconds(60)) {
  return c.waitText(
      [&](const json& j) { return j.value("type", "") == type && j.value("seq", -1) == seq; },
      timeout);
}

// The RGB pixels of a stored instance, as Orthanc gives its file back.
std::vector<std::uint8_t> storedPixels(const Orthanc& pacs, const std::string& sopUid, int* w,
                                       int* h) {
  const PacsReply lookup = pacs.post("/tools/lookup", sopUid);
  EXPECT_EQ(lookup.status, 200) << lookup.body;
  const auto found = json::parse(lookup.body);
  if (found.size() != 1) return {};
  const PacsReply file = pacs.get("/instances/" + found[0].at("ID").get<std::string>() + "/file");
  EXPECT_EQ(file.status, 200);
  gdcm::ImageReader reader;
  std::istringstream in(file.body);
  reader.SetStream(in);
  if (!reader.Read()) return {};
  const gdcm::Image& img = reader.GetImage();
  *w = static_cast<int>(img.GetDimension(0));
  *h = static_cast<int>(img.GetDimension(1));
  std::vector<std::uint8_t> buf(img.GetBufferLength());
  img.GetBuffer(reinterpret_cast<char*>(buf.data()));
  return buf;
}

TEST(StoreView, AViewGoesIntoTheStudyItShowsWithThePixelsItsUserSaw) {
  if (!Orthanc::available()) LENSROOM_SKIP_OR_FAIL_IN_CI("Debian's orthanc and orthanc-dicomweb");
  if (!fs::exists(kCt5n)) LENSROOM_SKIP_OR_FAIL_IN_CI(kCt5n << " missing (python3-pydicom)");
  auto pacs = std::make_unique<Orthanc>();
  pacs->uploadAll(kCt5n);
  server::ServerConfig cfg = testConfig();
  cfg.stillCodec = server::ServerConfig::StillCodec::Png;  // lossless: the pixels as sent
  cfg.dicomweb.credentials = {pacs->credential()};
  // The session's data comes over DICOMweb with the config's credentials, as lensroom-serve
  // loads it.
  server::DataSceneArgs args;
  args.paths = {pacs->dicomweb() + "/studies/" + kStudy + "/series/" + kSeries};
  server::DataScene built = server::sceneFromData(args, server::budgetedDatasetLoader(cfg));
  ASSERT_EQ(built.scene.datasets.at(0).study.studyInstanceUid, kStudy);
  auto srv = std::make_unique<server::RenderServer>(
      cfg, std::move(built.scene), [] { return std::make_unique<ReferenceRenderer>(); });
  srv->start();

  TestClient rad(srv->port()), obs(srv->port());
  rad.hello("token-radiologist-0001");
  obs.hello("token-observer-0000001");
  rad.send({{"type", "viewport"}, {"width", 48}, {"height", 40}});
  rad.send({{"type", "subscribe"}, {"views", {"self"}}});
  const auto still = rad.waitFrame(
      [](const Frame& f) { return (f.header.flags & protocol::kFrameFullQuality) != 0; },
      std::chrono::seconds(60));
  ASSERT_TRUE(still);
  client::DecodedImage seen;
  ASSERT_TRUE(client::decodePng(still->jpeg.data(), still->jpeg.size(), seen));

  rad.send({{"type", "store_view"}, {"view", "self"}, {"seq", 7}});
  const auto stored = waitFor(rad, "stored", 7);
  ASSERT_TRUE(stored) << "no answer to store_view";
  EXPECT_EQ((*stored)["study_instance_uid"], kStudy);
  EXPECT_EQ((*stored)["view"], "rad");
  int w = 0, h = 0;
  const std::vector<std::uint8_t> px =
      storedPixels(*pacs, (*stored)["sop_instance_uid"].get<std::string>(), &w, &h);
  ASSERT_EQ(w, seen.width);
  ASSERT_EQ(h, seen.height);
  ASSERT_EQ(px.size(), std::size_t(w) * h * 3);
  std::size_t differ = 0;
  for (std::size_t i = 0; i < std::size_t(w) * h; ++i)
    for (int c = 0; c < 3; ++c) differ += px[i * 3 + c] != seen.rgba[i * 4 + c];
  EXPECT_EQ(differ, 0u) << "the stored image is not the frame the user was sent";

  // A second view of the session goes into the same series; the bird's-eye view may be stored.
  rad.send({{"type", "store_view"}, {"view", "birdseye"}, {"seq", 8}});
  const auto again = waitFor(rad, "stored", 8);
  ASSERT_TRUE(again);
  EXPECT_EQ((*again)["series_instance_uid"], (*stored)["series_instance_uid"]);
  EXPECT_NE((*again)["sop_instance_uid"], (*stored)["sop_instance_uid"]);

  // Observers only watch: refused, naming the rule, and nothing is sent to the PACS.
  obs.send({{"type", "store_view"}, {"view", "birdseye"}, {"seq", 3}});
  const auto denied = waitFor(obs, "error", 3, std::chrono::seconds(20));
  ASSERT_TRUE(denied);
  EXPECT_EQ((*denied)["code"], "denied");
  EXPECT_EQ((*denied)["rule"], "observer.store_view.session");

  // The PACS gone: the answer says so, and the session carries on.
  pacs.reset();
  rad.send({{"type", "store_view"}, {"seq", 9}});
  const auto failed = waitFor(rad, "error", 9);
  ASSERT_TRUE(failed);
  EXPECT_EQ((*failed)["code"], "store_failed");
  EXPECT_NE((*failed)["message"].get<std::string>().find("cannot connect"), std::string::npos)
      << failed->dump();
  rad.send({{"type", "lens_nudge"}, {"translate_mm", {1, 0, 0}}, {"seq", 10}});
  EXPECT_TRUE(rad.waitFrame([](const Frame&) { return true; }));
}

// A durable session restores its checkpoints (a restart, a replay) from the datasets it holds:
// a series from a PACS that wants credentials is not fetched again (the default loader has none).
TEST(StoreView, ACheckpointOfAPacsSessionRestoresWithoutThePacs) {
  if (!Orthanc::available()) LENSROOM_SKIP_OR_FAIL_IN_CI("Debian's orthanc and orthanc-dicomweb");
  if (!fs::exists(kCt5n)) LENSROOM_SKIP_OR_FAIL_IN_CI(kCt5n << " missing (python3-pydicom)");
  auto pacs = std::make_unique<Orthanc>();
  pacs->uploadAll(kCt5n);
  server::ServerConfig cfg = testConfig();
  cfg.dicomweb.credentials = {pacs->credential()};
  server::DataSceneArgs args;
  args.paths = {pacs->dicomweb() + "/studies/" + kStudy};
  server::Session s = server::sessionForConfig(
      cfg, server::sceneFromData(args, server::budgetedDatasetLoader(cfg)).scene);
  const json before = s.checkpointJson();
  pacs.reset();  // gone: a restore that fetched the series again would fail
  s.restoreCheckpoint(before, fs::current_path());
  EXPECT_EQ(s.checkpointJson(), before);
  EXPECT_EQ(s.scene().datasets.at(0).study.studyInstanceUid, kStudy);
}

TEST(StoreView, WithoutADicomStudyThereIsNothingToStoreInto) {
  auto srv = startServer();  // a phantom: no study, no PACS
  TestClient rad(srv->port());
  rad.hello("token-radiologist-0001");
  rad.send({{"type", "store_view"}, {"seq", 4}});
  const auto e = waitFor(rad, "error", 4, std::chrono::seconds(20));
  ASSERT_TRUE(e);
  EXPECT_EQ((*e)["code"], "unavailable");
  EXPECT_NE((*e)["message"].get<std::string>().find("no DICOM study to store into"),
            std::string::npos)
      << e->dump();
  rad.send({{"type", "store_view"}, {"view", "nobody"}, {"seq", 5}});
  const auto v = waitFor(rad, "error", 5, std::chrono::seconds(20));
  ASSERT_TRUE(v);
  EXPECT_EQ((*v)["code"], "unknown_view");
}

}  // namespace
}  // namespace lensroom::test
