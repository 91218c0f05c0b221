#pragma once
// The demo's contact sheet: a grid of thumbnails, one row per step of the scripted meeting and one
// column per view, with the step's caption above each row and the view names on top.
#include <string>
#include <vector>

namespace lensroom::client::meeting {

// The grid's geometry in pixels (inline so that tests check the size without OpenImageIO).
struct SheetLayout {
  static constexpr int kPad = 6;       // between and around thumbnails
  static constexpr int kHeader = 26;   // the view names
  static constexpr int kCaption = 18;  // a step's caption, above its row
  int thumb = 128;                     // thumbnail side
  int columns = 0, rows = 0;
  int width() const { return kPad + columns * (thumb + kPad); }
  int height() const { return kHeader + rows * (kCaption + thumb + kPad); }
  int cellX(int column) const { return kPad + column * (thumb + kPad); }
  int cellY(int row) const { return kHeader + row * (kCaption + thumb + kPad) + kCaption; }
};

// A line drawn over a cell (the bird's-eye view's lens outlines), in the cell's pixels.
struct SheetLine {
  float x0 = 0, y0 = 0, x1 = 0, y1 = 0;
  float r = 1, g = 1, b = 1;
};
struct SheetLabel {
  float x = 0, y = 0;
  std::string text;
  float r = 1, g = 1, b = 1;
};

struct SheetCell {
  std::string file;        // an image (JPEG or PNG); empty: no frame of that view yet
  bool unchanged = false;  // the frame is the previous step's (the step did not change this view)
  std::vector<SheetLine> lines = {};  // over the thumbnail
  std::vector<SheetLabel> labels = {};
};

struct SheetRow {
  std::string caption;
  std::vector<SheetCell> cells;  // one per column
};

// Writes the sheet as PNG; false (and *why) when a frame cannot be read or the file not written.
// Captions need a TrueType font (fonts-dejavu-core); without one the grid is written uncaptioned
// and *why says so while true is returned.
bool writeContactSheet(const std::string& path, const SheetLayout& layout,
                       const std::vector<std::string>& columnNames,
                       const std::vector<SheetRow>& rows, std::string* why);

}  // namespace lensroom::client::meeting
