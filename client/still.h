#pragma once
// A saved view for reading (F12): the frame's pixels as they came from the server (no HUD over
// them), a caption strip below them naming who saved it, the view and the session time and how
// the frame was encoded, and the same words in the PNG's text chunks.
#include <cstdint>
#include <filesystem>
#include <string>
#include <vector>

#include "client/jpeg_decoder.h"  // DecodedImage
#include "protocol/frame_header.h"

namespace lensroom::client {

struct StillInfo {
  std::string userId, userName, role;
  std::string view;  // as the client names it: "self", "birdseye" or a user id
  protocol::FrameHeader header = {};
  bool chromaSubsampled = false;  // the JPEG's chroma (DecodedImage::chromaSubsampled)
};

// "h:mm:ss.mmm" of a session time in microseconds (negative: "-" in front).
std::string formatSessionTime(std::int64_t us);
// The caption's lines: who (name, id, role), the view, session time and frame number, and the
// encoding ("full quality, PNG lossless", or "interactive, JPEG q85 4:2:0 (lossy)").
std::vector<std::string> stillCaption(const StillInfo& info);
// The frame with a dark strip below it holding the caption in white (the HUD's font, at twice
// its size from 384 pixels wide), each line broken at spaces to fit the frame's width.
DecodedImage withCaption(const DecodedImage& frame, const std::vector<std::string>& caption);
// "lensroom-<user>-<view>-<session time in ms>.png", the names reduced to [A-Za-z0-9_-].
std::string stillFileName(const StillInfo& info);
// Writes withCaption(frame) to dir / stillFileName(info) (dir made when missing). False (and
// *why) on failure; *written names the file.
bool saveStill(const std::filesystem::path& dir, const DecodedImage& frame, const StillInfo& info,
               std::filesystem::path* written, std::string* why);

}  // namespace lensroom::client
