#pragma once
// Label tables: what each id of a label map is called and which colour it is shown in, parsed from
// the files atlases come with (docs/scene-format.md, "Label tables"). Pure parsing of bytes already
// read (renderer/core/io/label_table_file.h reads files and finds them beside a volume).
//  - mricron .lut: exactly 768 bytes, 256 red then 256 green then 256 blue (planar); colours only.
//  - mricron names (NAME.nii.txt): lines "index name [code]"; names only.
//  - FreeSurfer (FreeSurferColorLUT.txt): "#" comments, lines "id name R G B A", A = transparency
//    (0 opaque).
//  - 3D Slicer colour table (.ctbl, or .txt whose first line begins "# Color table file"): "#"
//    comments, lines "id name r g b a", a = opacity (255 opaque).
// Id 0 is the background: the labels TF preset leaves it transparent and labelAt() never reports
// it. Bad input throws LabelTableError "<source>:<line>: <what>" (or "<source>: <what>").
#include <cstdint>
#include <map>
#include <stdexcept>
#include <string>
#include <string_view>
#include <vector>

namespace lensroom {

class LabelTableError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

// Ids are whole numbers a float sample holds exactly (volumes hold float samples).
constexpr int kMaxLabelId = (1 << 24) - 1;

struct Label {
  std::string name;  // "" when no file named it
  std::uint8_t r = 0, g = 0, b = 0;
  std::uint8_t a = 255;    // opacity, 255 opaque (FreeSurfer's transparency already inverted)
  bool hasColour = false;  // false: a file gave only the name (mricron .nii.txt)
  bool operator==(const Label&) const = default;
};

struct LabelTable {
  std::map<int, Label> labels;       // id -> label
  std::vector<std::string> sources;  // the files it came from, in merge order

  const Label* find(int id) const;
  bool operator==(const LabelTable&) const = default;
};

enum class LabelFormat { MricronLut, MricronNames, FreeSurfer, Slicer };
const char* labelFormatName(LabelFormat f);

// The format of a file from its name and first bytes: ".lut" -> mricron LUT; ".ctbl", or a first
// line beginning "# Color table file" -> Slicer; otherwise by the columns of the first data line:
// 2 or 3 -> mricron names, 6 -> FreeSurfer. Throws LabelTableError when none fits.
LabelFormat detectLabelFormat(std::string_view bytes, const std::string& sourceName);

LabelTable parseMricronLut(std::string_view bytes, const std::string& sourceName);
LabelTable parseLabelText(std::string_view text, LabelFormat format, const std::string& sourceName);
// detectLabelFormat, then the parser for it.
LabelTable parseLabelTable(std::string_view bytes, const std::string& sourceName);

// Merges `from` into `into`: each id takes its name from the first table that names it and its
// colour from the first that colours it (so ["aal.nii.lut", "aal.nii.txt"] gives colours from the
// first and names from the second).
void mergeLabelTable(LabelTable& into, const LabelTable& from);

}  // namespace lensroom
