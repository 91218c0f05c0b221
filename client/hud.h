#pragma once
// The HUD the client draws over the frame, as plain geometry: coloured triangles in window pixels
// (origin top left, y down), built on the CPU so that tests can check it without a window.
//  * the depth tool of the dissertation's Figure 3-6: a pie whose full turn is the context depth
//    along the view axis; the lens's share in dark grey, the sub-volume's share (between the
//    slice-history planes, inside the lens) in green;
//  * role and name, the lens acted on, who controls whose lens and which DOF are locked,
//    connection state, frame rate, input-to-frame latency, the last error, tracker state;
//  * the F1 key map.
#include <cstdint>
#include <string>
#include <vector>

namespace lensroom::client {

struct HudVertex {
  float x = 0, y = 0;  // window pixels, y down
  float r = 0, g = 0, b = 0, a = 0;
};

struct Rgba {
  float r, g, b, a;
};
// A rectangle in window pixels (origin top left, y down).
struct Rect {
  float x = 0, y = 0, w = 0, h = 0;
};
inline constexpr Rgba kPieContext{0.85f, 0.85f, 0.85f, 0.85f};  // the whole context depth
inline constexpr Rgba kPieLens{0.35f, 0.35f, 0.35f, 0.95f};     // dark grey: the lens
inline constexpr Rgba kPieSubvolume{0.1f, 0.8f, 0.2f, 1.0f};    // green: the sub-volume

// Arc extents of the pie in turns (0 = 12 o'clock, clockwise, 1 = a full turn).
struct PieArcs {
  float lensFrom = 0, lensTo = 0;  // lensStart, lensEnd clamped to [0, 1]
  float subFrom = 0, subTo = 0;    // inside the lens arc
};
// From the frame header's depth-tool numbers (fractions, see protocol/README.md "Frames").
PieArcs pieArcs(float lensStart, float lensEnd, float subvolumeStart, float subvolumeEnd);

// Appends a filled circular sector from turn `from` to `to` (segments of at most 1/64 turn).
void appendSector(std::vector<HudVertex>& out, float cx, float cy, float radius, float from,
                  float to, Rgba c);
void appendRect(std::vector<HudVertex>& out, float x, float y, float w, float h, Rgba c);
// Text with stb_easy_font's built-in font, `scale` times its 7-pixel glyphs; returns the width.
float appendText(std::vector<HudVertex>& out, float x, float y, const std::string& text, Rgba c,
                 float scale = 1.0f);
// Width and height in pixels of `text` as appendText draws it.
float textWidth(const std::string& text, float scale = 1.0f);
float textHeight(const std::string& text, float scale = 1.0f);

struct HudInfo {
  bool depthValid = false;
  float contextDepthMm = 0, lensStart = 0, lensEnd = 0, subvolumeStart = 0, subvolumeEnd = 0;
  std::string name, role;            // this user
  std::string view;                  // the view shown
  std::string acting;                // "own lens" or "lens of sur"
  std::vector<std::string> control;  // "rad controls sur (locked: depth only)", ...
  std::string patient;     // "patient DOE, JANE (12345)  2024-01-31 ..." (client/study_text.h)
  std::string label;       // "label 17: Brodmann area 17" under the acted-on lens's centre
  std::string connection;  // "connected", "reconnecting in 2 s", ...
  double fps = 0;          // frames shown per second
  double latencyMs = -1;   // input to frame showing it (-1: none measured yet)
  std::uint64_t decodeFailures = 0;
  std::string error;    // the last server error (shown for a while)
  std::string notice;   // the last local action's outcome ("saved FILE"), shown for a while
  std::string tracker;  // "", "tracking", "TRACKING LOST (2.1 s)"
};

// The HUD over a window of width x height pixels.
std::vector<HudVertex> buildHud(const HudInfo& info, int width, int height);
// The key-map overlay (F1).
std::vector<HudVertex> buildKeyMap(const std::vector<std::string>& lines, int width, int height);

// Where buildHud puts the pie (tests and the README describe it): centre and radius.
struct PiePlacement {
  float cx, cy, radius;
};
PiePlacement piePlacement(int width, int height);

}  // namespace lensroom::client
