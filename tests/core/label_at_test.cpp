// labelAt(): the label under a world point, on a volume built here and on the Colin27 atlases of
// data/default (Brodmann areas with their colour table, AAL with its names), loaded through scene
// files that find the tables beside the volumes.
#include <gtest/gtest.h>

#include <map>
#include <optional>
#include <string>

#include "renderer/core/label_table.h"
#include "renderer/core/scene_file.h"
#include "renderer/core/transfer_function.h"
#include "testkit/scenes.h"
#include "tests/support/test_support.h"

using namespace lensroom;
namespace fs = std::filesystem;

// labelAt on a volume built here: ids i + 10 j on a 2 mm grid moved by a registration.
TEST(LabelAt, NearestVoxelAndItsName) {
  Dataset d;
  d.id = "seg";
  Volume v = test::makeVolume(4, [](int i, int j, int) { return i + 10.0 * j; });
  v.worldFromVoxel = glm::dmat4(2.0);
  v.worldFromVoxel[3] = glm::dvec4(0.0, 0.0, 0.0, 1.0);
  d.frames.push_back(std::make_shared<const Volume>(v));
  d.registration = glm::dmat4(1.0);
  d.registration[3] = glm::dvec4(100.0, 0.0, 0.0, 1.0);  // +100 mm in x
  d.labels = std::make_shared<const LabelTable>(parseLabelTable("12 TwelveArea\n", "n.txt"));
  // Voxel (2, 1, 0) is world (104, 2, 0): id 12, named.
  EXPECT_EQ(labelAt(d, {104.0, 2.0, 0.0}, 0), (LabelHit{12, "TwelveArea"}));
  EXPECT_EQ(labelAt(d, {104.9, 2.9, -0.9}, 0), (LabelHit{12, "TwelveArea"})) << "still nearest";
  // Half way between voxels 2 and 3 along i rounds up (as the labels TF samples).
  EXPECT_EQ(labelAt(d, {105.0, 2.0, 0.0}, 0), (LabelHit{13, ""})) << "13 has no name";
  EXPECT_EQ(labelAt(d, {100.0, 0.0, 0.0}, 0), std::nullopt) << "id 0 is the background";
  EXPECT_EQ(labelAt(d, {4.0, 2.0, 0.0}, 0), std::nullopt) << "where the registration moved it from";
  EXPECT_EQ(labelAt(d, {107.1, 2.0, 0.0}, 0), std::nullopt) << "beyond the last voxel centre + 1/2";
  EXPECT_EQ(labelAt(d, {106.9, 2.0, 0.0}, 0), (LabelHit{13, ""}));
  Dataset none;
  EXPECT_EQ(labelAt(none, {0.0, 0.0, 0.0}, 0), std::nullopt);
}

TEST(LabelAt, FollowsTheFrameShownAtTime) {
  Dataset d;
  d.id = "4d";
  for (int f = 1; f <= 3; ++f) {
    d.frames.push_back(
        std::make_shared<const Volume>(test::makeVolume(4, [f](int, int, int) { return f; })));
  }
  d.frameRateHz = 1.0;
  const glm::dvec3 p(d.frames[0]->worldFromVoxel * glm::dvec4(1, 1, 1, 1));
  EXPECT_EQ(labelAt(d, p, 0)->id, 1);
  EXPECT_EQ(labelAt(d, p, 2'500'000)->id, 3);
}

namespace {

// An atlas of data/default (deploy/prepare-data.sh) loaded through a scene, its table found beside
// it; nullopt (skip) where the data is not prepared.
std::optional<Scene> atlasScene(const std::string& file) {
  const fs::path p = test::sourceDir() / "data/default" / file;
  if (!fs::exists(p)) return std::nullopt;
  const nlohmann::json doc = {{"datasets", {{{"id", "atlas"}, {"path", p.string()}}}},
                              {"regions",
                               {{"context", {{"mode", "hidden"}}},
                                {"focus", {{"mode", "hidden"}}},
                                {"trace", {{"mode", "hidden"}}},
                                {"sculpt", {{"mode", "hidden"}}}}}};
  return sceneFromJson(doc, "/");
}

// The centre of a voxel of `id` whose 26 neighbours all hold it too (deep inside the area), and the
// most common non-zero id when `id` is 0.
std::optional<glm::dvec3> insideArea(const Volume& v, int* id) {
  if (*id == 0) {
    std::map<int, int> count;
    for (float x : v.voxels) {
      if (x > 0.5f) ++count[static_cast<int>(x + 0.5f)];
    }
    int best = 0;
    for (const auto& [k, n] : count) {
      if (best == 0 || n > count[best]) best = k;
    }
    *id = best;
  }
  for (int k = 1; k + 1 < v.dims.z; ++k) {
    for (int j = 1; j + 1 < v.dims.y; ++j) {
      for (int i = 1; i + 1 < v.dims.x; ++i) {
        bool all = true;
        for (int c = 0; c < 27 && all; ++c) {
          all =
              static_cast<int>(v.at(i + c % 3 - 1, j + c / 3 % 3 - 1, k + c / 9 - 1) + 0.5f) == *id;
        }
        if (all) return glm::dvec3(v.worldFromVoxel * glm::dvec4(i, j, k, 1.0));
      }
    }
  }
  return std::nullopt;
}

}  // namespace

TEST(LabelAt, BrodmannAreaWithItsLutFoundBeside) {
  const auto s = atlasScene("brodmann.nii.gz");
  if (!s || !fs::exists(test::sourceDir() / "data/default/brodmann.nii.lut")) {
    LENSROOM_SKIP_OR_FAIL_IN_CI("data/default/brodmann.nii.gz and .lut (deploy/prepare-data.sh)");
  }
  const Dataset& d = s->datasets[0];
  ASSERT_NE(d.labels, nullptr) << "brodmann.nii.lut beside it";
  ASSERT_FALSE(d.notes.empty());
  EXPECT_EQ(d.notes.back(), "labels from brodmann.nii.lut (found beside the volume)");
  int id = 0;
  const auto inside = insideArea(*d.frames[0], &id);
  ASSERT_TRUE(inside) << "an area with an interior voxel";
  ASSERT_GT(id, 0);
  // Off the voxel centre by less than half a voxel (1 mm grid): still that area.
  const auto hit = labelAt(d, *inside + glm::dvec3(0.4, -0.3, 0.45), 0);
  ASSERT_TRUE(hit);
  EXPECT_EQ(hit->id, id);
  EXPECT_EQ(hit->name, "") << "Brodmann's LUT carries colours, no names";
  // The labels TF preset of that dataset takes the LUT's colour for the area.
  const Label* l = d.labels->find(id);
  ASSERT_NE(l, nullptr);
  const glm::dvec4 c = labelTransferFunction(*d.labels).evaluate(id);
  EXPECT_DOUBLE_EQ(c.r, l->r / 255.0);
  EXPECT_EQ(labelAt(d, glm::dvec3(d.worldFromVoxel(0) * glm::dvec4(0, 0, 0, 1)), 0), std::nullopt)
      << "the corner voxel is background";
  EXPECT_EQ(labelAt(d, {0.0, 0.0, 1000.0}, 0), std::nullopt) << "outside the volume";
}

TEST(LabelAt, AalAreaNamedByItsTextFile) {
  const auto s = atlasScene("aal.nii.gz");
  if (!s || !fs::exists(test::sourceDir() / "data/default/aal.nii.txt")) {
    LENSROOM_SKIP_OR_FAIL_IN_CI("data/default/aal.nii.gz and .txt (deploy/prepare-data.sh)");
  }
  const Dataset& d = s->datasets[0];
  ASSERT_NE(d.labels, nullptr);
  EXPECT_EQ(d.notes.back(), "labels from aal.nii.lut, aal.nii.txt (found beside the volume)");
  EXPECT_EQ(d.labels->labels.size(), 256u) << "the LUT's 256 entries, 116 of them named";
  int id = 1;  // the first line of aal.nii.txt: 1 Precentral_L
  const auto inside = insideArea(*d.frames[0], &id);
  ASSERT_TRUE(inside);
  const auto hit = labelAt(d, *inside, 0);
  ASSERT_TRUE(hit);
  EXPECT_EQ(*hit, (LabelHit{1, "Precentral_L"}));
  // Precentral_L is a left-hemisphere area: x < 0 in RAS.
  EXPECT_LT(inside->x, 0.0);
}
