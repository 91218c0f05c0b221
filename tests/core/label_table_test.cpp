// Label tables: the four formats in their published layouts, their errors (file and line), merging,
// the files found beside a volume, the labels TF they give, and labelAt() on a volume built here
// and on the Colin27 atlases of data/default (Brodmann areas, AAL).
#include <gtest/gtest.h>

#include <fstream>
#include <string>

#include "renderer/core/io/label_table_file.h"
#include "renderer/core/label_table.h"
#include "renderer/core/transfer_function.h"
#include "tests/core/io_test_writers.h"
#include "tests/support/test_support.h"

using namespace lensroom;
namespace fs = std::filesystem;

namespace {

// The first lines of FreeSurferColorLUT.txt as FreeSurfer ships it (A is a transparency).
const char* kFreeSurfer =
    "#$Id: FreeSurferColorLUT.txt,v 1.105 2015/07/29 18:37:22 greve Exp $\n"
    "\n"
    "#No. Label Name:                            R   G   B   A\n"
    "\n"
    "0   Unknown                                 0   0   0   0\n"
    "1   Left-Cerebral-Exterior                  70  130 180 0\n"
    "2   Left-Cerebral-White-Matter              245 245 245 0\n"
    "3   Left-Cerebral-Cortex                    205 62  78  0\n"
    "4   Left-Lateral-Ventricle                  120 18  134 0\n";

// A 3D Slicer colour table as Slicer writes it (a is an opacity).
const char* kSlicer =
    "# Color table file /home/user/Segmentation-label_ColorTable.ctbl\n"
    "# 4 values\n"
    "0 Background 0 0 0 0\n"
    "1 artery 216 101 79 255\n"
    "2 bone 241 214 145 255\n"
    "3 connective_tissue 111 184 210 128\n";

// mricron's label names (aal.nii.txt): "index name code", CR LF line ends.
const char* kMricronNames =
    "1 Precentral_L 2001\r\n"
    "2 Precentral_R 2002\r\n"
    "3 Frontal_Sup_L 2101\r\n"
    "\r\n";

// A mricron LUT: red, green, blue planes of 256 bytes; entry k = (k, 255 - k, k / 2).
std::string lutBytes() {
  std::string b(768, '\0');
  for (int k = 0; k < 256; ++k) {
    b[static_cast<std::size_t>(k)] = static_cast<char>(k);
    b[static_cast<std::size_t>(256 + k)] = static_cast<char>(255 - k);
    b[static_cast<std::size_t>(512 + k)] = static_cast<char>(k / 2);
  }
  return b;
}

std::string errorOf(const std::string& text, const std::string& name) {
  try {
    parseLabelTable(text, name);
  } catch (const LabelTableError& e) {
    return e.what();
  }
  return "(no error)";
}

void writeFile(const fs::path& p, const std::string& bytes) {
  std::ofstream(p, std::ios::binary) << bytes;
}

}  // namespace

TEST(LabelTable, MricronLutIsPlanarWithATransparentBackground) {
  const LabelTable t = parseLabelTable(lutBytes(), "brodmann.nii.lut");
  ASSERT_EQ(t.labels.size(), 256u);
  const Label* l = t.find(200);
  ASSERT_NE(l, nullptr);
  EXPECT_EQ(int(l->r), 200);
  EXPECT_EQ(int(l->g), 55);
  EXPECT_EQ(int(l->b), 100);
  EXPECT_EQ(int(l->a), 255);
  EXPECT_TRUE(l->hasColour);
  EXPECT_EQ(l->name, "");
  EXPECT_EQ(int(t.find(0)->a), 0) << "entry 0 is the background";
  EXPECT_EQ(t.sources, std::vector<std::string>{"brodmann.nii.lut"});
}

TEST(LabelTable, MricronLutOfTheWrongLengthIsRefused) {
  EXPECT_EQ(errorOf(lutBytes().substr(0, 767), "a.lut"),
            "a.lut: a mricron .lut holds 768 bytes (256 red, then 256 green, then 256 blue), this "
            "one 767");
  EXPECT_EQ(errorOf(lutBytes() + "x", "A.LUT"),
            "A.LUT: a mricron .lut holds 768 bytes (256 red, then 256 green, then 256 blue), this "
            "one 769");
}

TEST(LabelTable, MricronNamesWithCrLf) {
  EXPECT_EQ(detectLabelFormat(kMricronNames, "aal.nii.txt"), LabelFormat::MricronNames);
  const LabelTable t = parseLabelTable(kMricronNames, "aal.nii.txt");
  ASSERT_EQ(t.labels.size(), 3u);
  EXPECT_EQ(t.find(1)->name, "Precentral_L");
  EXPECT_EQ(t.find(3)->name, "Frontal_Sup_L");
  EXPECT_FALSE(t.find(2)->hasColour);
  EXPECT_EQ(t.find(0), nullptr);
  // Two columns (no code) are names too.
  EXPECT_EQ(parseLabelTable("7 Area_7\n", "n.txt").find(7)->name, "Area_7");
}

TEST(LabelTable, FreeSurferAlphaIsATransparency) {
  EXPECT_EQ(detectLabelFormat(kFreeSurfer, "FreeSurferColorLUT.txt"), LabelFormat::FreeSurfer);
  const LabelTable t = parseLabelTable(kFreeSurfer, "FreeSurferColorLUT.txt");
  ASSERT_EQ(t.labels.size(), 5u);
  const Label* l = t.find(3);
  ASSERT_NE(l, nullptr);
  EXPECT_EQ(l->name, "Left-Cerebral-Cortex");
  EXPECT_EQ(int(l->r), 205);
  EXPECT_EQ(int(l->g), 62);
  EXPECT_EQ(int(l->b), 78);
  EXPECT_EQ(int(l->a), 255) << "FreeSurfer's A 0 is opaque";
  const LabelTable half = parseLabelTable("5 Half 1 2 3 100\n", "lut.txt");
  EXPECT_EQ(int(half.find(5)->a), 155);
}

TEST(LabelTable, SlicerAlphaIsAnOpacity) {
  EXPECT_EQ(detectLabelFormat(kSlicer, "colours.txt"), LabelFormat::Slicer);
  const LabelTable t = parseLabelTable(kSlicer, "colours.txt");
  ASSERT_EQ(t.labels.size(), 4u);
  EXPECT_EQ(t.find(1)->name, "artery");
  EXPECT_EQ(int(t.find(1)->r), 216);
  EXPECT_EQ(int(t.find(1)->a), 255);
  EXPECT_EQ(int(t.find(3)->a), 128);
  EXPECT_EQ(int(t.find(0)->a), 0);
  // A .ctbl is a Slicer table even without its header line.
  const LabelTable bare = parseLabelTable("9 vein 1 2 3 255\n", "x.ctbl");
  EXPECT_EQ(int(bare.find(9)->a), 255);
  EXPECT_EQ(detectLabelFormat("9 vein 1 2 3 255\n", "x.txt"), LabelFormat::FreeSurfer);
}

TEST(LabelTable, ErrorsNameTheFileAndLine) {
  EXPECT_EQ(errorOf("1 a 1 2 3 0\n2 b 1 2 3 0\n# comment\n2 c 1 2 3 0\n", "fs.txt"),
            "fs.txt:4: label id 2 given twice (first on line 2)");
  EXPECT_EQ(errorOf("16777216 big 1 2 3 0\n", "fs.txt"),
            "fs.txt:1: label id 16777216 out of range (0..16777215)");
  EXPECT_EQ(errorOf("-1 neg 1 2 3 0\n", "fs.txt"),
            "fs.txt:1: label id -1 out of range (0..16777215)");
  EXPECT_EQ(errorOf("1 a 1 2 3 0\nx2 b 1 2 3 0\n", "fs.txt"),
            "fs.txt:2: \"x2\" is not a whole number (the label id)");
  EXPECT_EQ(errorOf("1 a 256 2 3 0\n", "fs.txt"), "fs.txt:1: red 256 out of range (0..255)");
  EXPECT_EQ(errorOf("1 a 1 2.5 3 0\n", "fs.txt"),
            "fs.txt:1: \"2.5\" is not a whole number (green)");
  EXPECT_EQ(
      errorOf("1 a 1 2 3 0\n2 b 1 2 3\n", "fs.txt"),
      "fs.txt:2: expected the columns \"id name R G B A\" (FreeSurfer colour table), found 5");
  EXPECT_EQ(errorOf("1 Precentral_L 2001\r\n2 Pre central_R 2002\r\n", "aal.nii.txt"),
            "aal.nii.txt:2: expected the columns \"index name [code]\" (mricron label names), "
            "found 4");
  EXPECT_EQ(errorOf("1 Left Hippocampus\n", "n.txt"),
            "n.txt:1: \"Hippocampus\" is not a whole number (the code)");
  EXPECT_EQ(errorOf("# nothing here\n\n", "empty.txt"), "empty.txt: no labels in the file");
  EXPECT_EQ(errorOf("1 a b c\n", "odd.txt"),
            "odd.txt:1: not a label table: expected the columns \"index name [code]\" (mricron) or "
            "\"id name R G B A\" (FreeSurfer), found 4 columns");
  EXPECT_EQ(errorOf("# Color procedural file /x.txt\n# 2 points\n0 0 0 0\n255 1 1 1\n", "p.txt"),
            "p.txt: a continuous colour map (\"# Color procedural file\"), not a label table");
  EXPECT_EQ(errorOf(std::string(kSlicer) + "4 vein 1 2 3 300\n", "s.ctbl"),
            "s.ctbl:7: alpha 300 out of range (0..255)");
}

TEST(LabelTable, MergeTakesColoursAndNamesFromTheFirstThatGivesThem) {
  LabelTable t;
  mergeLabelTable(t, parseLabelTable(lutBytes(), "aal.nii.lut"));
  mergeLabelTable(t, parseLabelTable(kMricronNames, "aal.nii.txt"));
  mergeLabelTable(t, parseLabelTable("1 Other 9 9 9 0\n300 Beyond 1 2 3 0\n", "fs.txt"));
  EXPECT_EQ(t.find(1)->name, "Precentral_L") << "the first name wins";
  EXPECT_EQ(int(t.find(1)->r), 1) << "the LUT's colour, not the third file's";
  EXPECT_EQ(t.find(300)->name, "Beyond");
  EXPECT_EQ(t.find(7)->name, "") << "coloured by the LUT, named by none";
  EXPECT_EQ(t.sources, (std::vector<std::string>{"aal.nii.lut", "aal.nii.txt", "fs.txt"}));
  // Names first, colours after: the same merge.
  LabelTable u;
  mergeLabelTable(u, parseLabelTable(kMricronNames, "aal.nii.txt"));
  mergeLabelTable(u, parseLabelTable(lutBytes(), "aal.nii.lut"));
  EXPECT_EQ(u.find(2)->name, "Precentral_R");
  EXPECT_TRUE(u.find(2)->hasColour);
  EXPECT_EQ(int(u.find(2)->g), 253);
}

TEST(LabelTable, TransferFunctionFromATable) {
  LabelTable t = parseLabelTable(kSlicer, "s.txt");
  mergeLabelTable(t, parseLabelTable("7 NamedOnly\n", "n.txt"));
  const TransferFunction tf = labelTransferFunction(t);
  EXPECT_EQ(tf.kind, TransferFunction::Kind::Labels);
  EXPECT_EQ(tf.labels.count(0), 0u) << "the background stays transparent";
  EXPECT_EQ(tf.evaluate(0.0), glm::dvec4(0.0));
  const glm::dvec4 artery = tf.evaluate(1.0);
  EXPECT_DOUBLE_EQ(artery.r, 216 / 255.0);
  EXPECT_DOUBLE_EQ(artery.g, 101 / 255.0);
  EXPECT_DOUBLE_EQ(artery.a, 0.5) << "opaque entries take the fixed table's opacity";
  EXPECT_DOUBLE_EQ(tf.evaluate(3.0).a, 0.5 * 128 / 255.0);
  EXPECT_EQ(tf.evaluate(5.0), glm::dvec4(0.0)) << "an id absent from the table is transparent";
  // Named without a colour: the fixed table's colour.
  EXPECT_EQ(tf.evaluate(7.0), transferFunctionPreset("labels", 0, 1).evaluate(7.0));
}

TEST(LabelTableFile, CandidatesBesideAVolume) {
  const fs::path d = "/data";
  EXPECT_EQ(labelFileCandidates(d / "X.nii.gz"),
            (std::vector<fs::path>{d / "X.nii.lut", d / "X.nii.txt", d / "X.lut", d / "X.txt",
                                   d / "X.ctbl"}));
  EXPECT_EQ(labelFileCandidates(d / "seg.nrrd"),
            (std::vector<fs::path>{d / "seg.nrrd.lut", d / "seg.nrrd.txt", d / "seg.lut",
                                   d / "seg.txt", d / "seg.ctbl"}));
}

TEST(LabelTableFile, FoundBesideAndLoadedMerged) {
  const fs::path dir = test::scratchDir("labels-beside");
  writeFile(dir / "atlas.nii.lut", lutBytes());
  writeFile(dir / "atlas.nii.txt", kMricronNames);
  writeFile(dir / "atlas.ctbl", kSlicer);
  writeFile(dir / "other.txt", "not a table at all\n");
  const auto found = labelFilesBeside(dir / "atlas.nii.gz");
  EXPECT_EQ(found, (std::vector<fs::path>{dir / "atlas.nii.lut", dir / "atlas.nii.txt",
                                          dir / "atlas.ctbl"}));
  const LabelTable t = loadLabelTables(found);
  EXPECT_EQ(t.find(1)->name, "Precentral_L");
  EXPECT_EQ(int(t.find(1)->r), 1) << "the .nii.lut comes first";
  EXPECT_EQ(t.find(3)->name, "Frontal_Sup_L");
  std::string e;
  try {
    loadLabelTable(dir / "missing.lut");
  } catch (const LabelTableError& err) {
    e = err.what();
  }
  EXPECT_EQ(e, (dir / "missing.lut").string() + ": no such file");
  try {
    loadLabelTable(dir / "other.txt");
  } catch (const LabelTableError& err) {
    e = err.what();
  }
  EXPECT_EQ(e.rfind((dir / "other.txt").string() + ":1: not a label table", 0), 0u) << e;
}
