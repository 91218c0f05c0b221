#include "client/still.h"

#include <algorithm>
#include <cinttypes>
#include <cstdio>
#include <system_error>

#include "client/hud.h"
#include "client/png_codec.h"
#include "protocol/version.h"

namespace lensroom::client {

std::string formatSessionTime(std::int64_t us) {
  const bool negative = us < 0;
  const std::uint64_t u =
      negative ? 0 - static_cast<std::uint64_t>(us) : static_cast<std::uint64_t>(us);
  const std::uint64_t ms = u / 1000, s = ms / 1000;
  char b[64];
  std::snprintf(b, sizeof b, "%s%" PRIu64 ":%02u:%02u.%03u", negative ? "-" : "", s / 3600,
                static_cast<unsigned>(s / 60 % 60), static_cast<unsigned>(s % 60),
                static_cast<unsigned>(ms % 1000));
  return b;
}

std::vector<std::string> stillCaption(const StillInfo& info) {
  const protocol::FrameHeader& h = info.header;
  std::string who = info.userName.empty() ? info.userId : info.userName;
  if (!info.userName.empty() && info.userName != info.userId) who += " [" + info.userId + "]";
  if (!info.role.empty()) who += " (" + info.role + ")";
  std::string codec;
  if (h.codec == protocol::Codec::Png) {
    codec = "PNG lossless";
  } else {
    codec = "JPEG q" + std::to_string(h.quality) + (info.chromaSubsampled ? " 4:2:0" : " 4:4:4") +
            " (lossy)";
  }
  const bool full = (h.flags & protocol::kFrameFullQuality) != 0;
  const bool preview = (h.flags & protocol::kFramePreview) != 0;
  return {
      "Lensroom still saved by " + who,
      "view " + info.view + "  session time " + formatSessionTime(h.sessionTimeUs) + "  frame " +
          std::to_string(h.frameNumber) + "  " + std::to_string(h.width) + "x" +
          std::to_string(h.height),
      std::string(full      ? "full quality"
                  : preview ? "preview (CPU reference, interactive)"
                            : "interactive quality") +
          ", " + codec,
  };
}

namespace {
// The lines broken at spaces so that each fits `width` pixels where it can (a word longer than
// the width stays whole and is cut at the edge).
std::vector<std::string> wrapped(const std::vector<std::string>& lines, float width, float scale) {
  std::vector<std::string> out;
  for (const std::string& l : lines) {
    std::string cur;
    std::size_t at = 0;
    while (at <= l.size()) {
      const std::size_t sp = std::min(l.find(' ', at), l.size());
      const std::string word = l.substr(at, sp - at);
      const std::string next = cur.empty() ? word : cur + " " + word;
      if (!cur.empty() && textWidth(next, scale) > width) {
        out.push_back(cur);
        cur = word;
      } else {
        cur = next;
      }
      at = sp + 1;
    }
    out.push_back(cur);
  }
  return out;
}
}  // namespace

DecodedImage withCaption(const DecodedImage& frame, const std::vector<std::string>& caption) {
  const float scale = frame.width >= 384 ? 2.0f : 1.0f;
  const std::vector<std::string> lines =
      wrapped(caption, static_cast<float>(frame.width) - 6 * scale, scale);
  const int line = static_cast<int>(10.0f * scale);
  const int strip = line * static_cast<int>(lines.size()) + static_cast<int>(6 * scale);
  DecodedImage out;
  out.width = frame.width;
  out.height = frame.height + strip;
  out.chromaSubsampled = frame.chromaSubsampled;
  out.rgba.assign(static_cast<std::size_t>(out.width) * out.height * 4, 0);
  std::copy(frame.rgba.begin(), frame.rgba.end(), out.rgba.begin());
  auto fill = [&](int x0, int y0, int x1, int y1, std::uint8_t v) {
    x0 = std::max(x0, 0);
    y0 = std::max(y0, frame.height);
    x1 = std::min(x1, out.width);
    y1 = std::min(y1, out.height);
    for (int y = y0; y < y1; ++y) {
      for (int x = x0; x < x1; ++x) {
        std::uint8_t* p = &out.rgba[(static_cast<std::size_t>(y) * out.width + x) * 4];
        p[0] = p[1] = p[2] = v;
        p[3] = 255;
      }
    }
  };
  fill(0, frame.height, out.width, out.height, 24);
  // The HUD's text is axis-aligned quads, two triangles each: fill each quad's box.
  std::vector<HudVertex> quads;
  float y = static_cast<float>(frame.height) + 3 * scale;
  for (const auto& l : lines) {
    appendText(quads, 3 * scale, y, l, Rgba{1, 1, 1, 1}, scale);
    y += static_cast<float>(line);
  }
  for (std::size_t i = 0; i + 5 < quads.size(); i += 6) {
    float x0 = quads[i].x, x1 = quads[i].x, y0 = quads[i].y, y1 = quads[i].y;
    for (std::size_t k = i; k < i + 6; ++k) {
      x0 = std::min(x0, quads[k].x);
      x1 = std::max(x1, quads[k].x);
      y0 = std::min(y0, quads[k].y);
      y1 = std::max(y1, quads[k].y);
    }
    fill(static_cast<int>(x0), static_cast<int>(y0), static_cast<int>(x1), static_cast<int>(y1),
         235);
  }
  return out;
}

namespace {
std::string fileSafe(const std::string& s) {
  std::string r;
  for (char c : s) {
    const bool ok = (c >= 'a' && c <= 'z') || (c >= 'A' && c <= 'Z') || (c >= '0' && c <= '9') ||
                    c == '_' || c == '-';
    r += ok ? c : '_';
  }
  return r.empty() ? "_" : r;
}
}  // namespace

std::string stillFileName(const StillInfo& info) {
  return "lensroom-" + fileSafe(info.userId) + "-" + fileSafe(info.view) + "-" +
         std::to_string(info.header.sessionTimeUs / 1000) + ".png";
}

bool saveStill(const std::filesystem::path& dir, const DecodedImage& frame, const StillInfo& info,
               std::filesystem::path* written, std::string* why) {
  std::error_code ec;
  if (!dir.empty()) std::filesystem::create_directories(dir, ec);
  if (ec) {
    if (why) *why = dir.string() + ": " + ec.message();
    return false;
  }
  const std::vector<std::string> lines = stillCaption(info);
  std::string description;
  for (const auto& l : lines) description += (description.empty() ? "" : "\n") + l;
  const std::filesystem::path path = dir / stillFileName(info);
  if (written) *written = path;
  return writePng(
      path, withCaption(frame, lines),
      {{"Title", "Lensroom view " + info.view},
       {"Author", info.userName.empty() ? info.userId : info.userName},
       {"Description", description},
       {"Software", std::string("Lensroom ") + std::string(protocol::projectVersion())}},
      why);
}

}  // namespace lensroom::client
