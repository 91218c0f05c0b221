#include "client/meeting/contact_sheet.h"

#include <filesystem>

#include <OpenImageIO/imagebuf.h>
#include <OpenImageIO/imagebufalgo.h>

namespace lensroom::client::meeting {
namespace {

namespace OIIO = OIIO_NAMESPACE;

// A full path keeps OpenImageIO from searching; "" lets it pick a system font.
std::string captionFont() {
  const char* dejavu = "/usr/share/fonts/truetype/dejavu/DejaVuSans.ttf";
  return std::filesystem::exists(dejavu) ? dejavu : "";
}

}  // namespace

bool writeContactSheet(const std::string& path, const SheetLayout& layout,
                       const std::vector<std::string>& columnNames,
                       const std::vector<SheetRow>& rows, std::string* why) {
  auto fail = [&](const std::string& w) {
    if (why) *why = w;
    return false;
  };
  OIIO::ImageSpec spec(layout.width(), layout.height(), 3, OIIO::TypeDesc::UINT8);
  OIIO::ImageBuf sheet(spec);
  const float background[3] = {0.12f, 0.12f, 0.13f};
  OIIO::ImageBufAlgo::fill(sheet, background);
  const std::string font = captionFont();
  bool captioned = true;
  auto text = [&](int x, int y, const std::string& s, int size, const float(&colour)[3],
                  int shadow = 0) {
    if (!captioned) return;
    if (!OIIO::ImageBufAlgo::render_text(sheet, x, y, s, size, font, colour,
                                         OIIO::ImageBufAlgo::TextAlignX::Left,
                                         OIIO::ImageBufAlgo::TextAlignY::Baseline, shadow)) {
      captioned = false;  // no font: the grid still tells the story through the file names
    }
  };
  const float white[3] = {1, 1, 1}, grey[3] = {0.75f, 0.75f, 0.75f}, note[3] = {0.9f, 0.8f, 0.3f};
  for (int c = 0; c < layout.columns && c < static_cast<int>(columnNames.size()); ++c) {
    text(layout.cellX(c), SheetLayout::kHeader - 7, columnNames[static_cast<std::size_t>(c)], 15,
         white);
  }
  for (int r = 0; r < layout.rows && r < static_cast<int>(rows.size()); ++r) {
    const SheetRow& row = rows[static_cast<std::size_t>(r)];
    text(layout.cellX(0), layout.cellY(r) - 5, row.caption, 12, grey);
    for (int c = 0; c < layout.columns && c < static_cast<int>(row.cells.size()); ++c) {
      const SheetCell& cell = row.cells[static_cast<std::size_t>(c)];
      if (cell.file.empty()) continue;
      OIIO::ImageBuf frame(cell.file);
      if (!frame.read(0, 0, 0, 3, true, OIIO::TypeDesc::UINT8)) {
        return fail("contact sheet: cannot read " + cell.file + ": " + frame.geterror());
      }
      const OIIO::ImageBuf thumb =
          OIIO::ImageBufAlgo::fit(frame, "", 0.0f, "letterbox", false,
                                  OIIO::ROI(0, layout.thumb, 0, layout.thumb, 0, 1, 0, 3));
      if (thumb.has_error())
        return fail("contact sheet: cannot scale " + cell.file + ": " + thumb.geterror());
      if (!OIIO::ImageBufAlgo::paste(sheet, layout.cellX(c), layout.cellY(r), 0, 0, thumb)) {
        return fail("contact sheet: " + sheet.geterror());
      }
      for (const SheetLine& l : cell.lines) {
        const float colour[3] = {l.r, l.g, l.b};
        OIIO::ImageBufAlgo::render_line(sheet, layout.cellX(c) + static_cast<int>(l.x0),
                                        layout.cellY(r) + static_cast<int>(l.y0),
                                        layout.cellX(c) + static_cast<int>(l.x1),
                                        layout.cellY(r) + static_cast<int>(l.y1), colour, false,
                                        OIIO::ROI(layout.cellX(c), layout.cellX(c) + layout.thumb,
                                                  layout.cellY(r), layout.cellY(r) + layout.thumb));
      }
      for (const SheetLabel& l : cell.labels) {
        const float colour[3] = {l.r, l.g, l.b};
        text(layout.cellX(c) + static_cast<int>(l.x), layout.cellY(r) + static_cast<int>(l.y),
             l.text, 10, colour, 1);
      }
      if (cell.unchanged)
        text(layout.cellX(c) + 3, layout.cellY(r) + layout.thumb - 4, "unchanged", 10, note, 1);
    }
  }
  if (!sheet.write(path))
    return fail("contact sheet: cannot write " + path + ": " + sheet.geterror());
  if (!captioned && why)
    *why = "no TrueType font for the captions (apt-get install fonts-dejavu-core)";
  return true;
}

}  // namespace lensroom::client::meeting
