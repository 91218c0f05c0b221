#pragma once
// The binary frame message (protocol/README.md, "Frames"): a small versioned little-endian header,
// then the encoded image. Clients skip `headerBytes` to reach the payload, so later versions may
// append fields without breaking v1 readers.
#include <cstdint>
#include <optional>
#include <string>
#include <vector>

namespace lensroom::protocol {

inline constexpr std::uint32_t kFrameMagic = 0x4d46524c;  // "LRFM" in little-endian byte order
inline constexpr std::uint16_t kFrameHeaderVersion = 1;
inline constexpr std::size_t kFrameHeaderBytes = 96;  // v1 size
// The largest frame side (pixels) either end allows: a server's max_viewport_side is at most this,
// and a client refuses a frame beyond it before decoding (the header's u16 could say 65535).
inline constexpr int kMaxFrameSide = 16384;

// 1: baseline JPEG (libjpeg-turbo), quality 1..100; 2: PNG, 8-bit RGB, lossless (quality 0).
enum class Codec : std::uint16_t { Jpeg = 1, Png = 2 };

enum FrameFlags : std::uint32_t {
  kFrameFullQuality = 1u << 0,  // rendered at full quality (else interactive: lower res / step)
  kFrameDepthValid = 1u << 1,   // the depth-tool numbers are meaningful
  // Drawn by the server's CPU reference while the GL shader variant for this view builds
  // (interactive quality; a full-quality GL frame follows once the variant is built).
  kFramePreview = 1u << 2,
};

struct FrameHeader {
  std::uint32_t viewId = 0;  // as listed in welcome "views"
  std::uint32_t flags = 0;
  std::uint64_t frameNumber = 0;   // per view, increasing
  std::int64_t lastInputSeq = -1;  // the receiver's last applied input seq (-1: none yet)
  std::int64_t sessionTimeUs = 0;  // the session time the frame shows
  float renderMs = 0, encodeMs = 0, queueMs = 0;  // server timings
  // Depth tool (renderer/core/depth_tool.h).
  float contextDepthMm = 0, lensStart = 0, lensEnd = 0, lensFraction = 0;
  float subvolumeStart = 0, subvolumeEnd = 0;
  std::uint16_t width = 0, height = 0;
  Codec codec = Codec::Jpeg;
  std::uint16_t quality = 0;  // the codec's quality setting (JPEG 1..100; PNG 0)
  std::uint32_t payloadBytes = 0;
};

// Appends the header (kFrameHeaderBytes) to `out`.
void encodeFrameHeader(const FrameHeader& h, std::vector<std::uint8_t>& out);
// Reads a header from the start of a binary message; nothing (and *why) when it is not one: short,
// bad magic, an unknown major version, or a payload length that does not match the message.
std::optional<FrameHeader> decodeFrameHeader(const std::uint8_t* data, std::size_t size,
                                             std::size_t* payloadOffset,
                                             std::string* why = nullptr);

}  // namespace lensroom::protocol
