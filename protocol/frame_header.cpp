#include "protocol/frame_header.h"

#include <bit>
#include <cstring>

namespace lensroom::protocol {
namespace {

template <typename T>
void put(std::vector<std::uint8_t>& out, T v) {
  std::uint8_t b[sizeof(T)];
  std::memcpy(b, &v, sizeof(T));
  // Little-endian on the wire; every machine this builds on is little-endian, checked here.
  static_assert(std::endian::native == std::endian::little, "big-endian hosts need byte swaps");
  out.insert(out.end(), b, b + sizeof(T));
}

template <typename T>
T get(const std::uint8_t* p) {
  T v;
  std::memcpy(&v, p, sizeof(T));
  return v;
}

}  // namespace

void encodeFrameHeader(const FrameHeader& h, std::vector<std::uint8_t>& out) {
  const std::size_t start = out.size();
  put<std::uint32_t>(out, kFrameMagic);                                    // 0
  put<std::uint16_t>(out, kFrameHeaderVersion);                            // 4
  put<std::uint16_t>(out, static_cast<std::uint16_t>(kFrameHeaderBytes));  // 6
  put<std::uint32_t>(out, h.viewId);                                       // 8
  put<std::uint32_t>(out, h.flags);                                        // 12
  put<std::uint64_t>(out, h.frameNumber);                                  // 16
  put<std::int64_t>(out, h.lastInputSeq);                                  // 24
  put<std::int64_t>(out, h.sessionTimeUs);                                 // 32
  put<float>(out, h.renderMs);                                             // 40
  put<float>(out, h.encodeMs);                                             // 44
  put<float>(out, h.queueMs);                                              // 48
  put<float>(out, h.contextDepthMm);                                       // 52
  put<float>(out, h.lensStart);                                            // 56
  put<float>(out, h.lensEnd);                                              // 60
  put<float>(out, h.lensFraction);                                         // 64
  put<float>(out, h.subvolumeStart);                                       // 68
  put<float>(out, h.subvolumeEnd);                                         // 72
  put<std::uint16_t>(out, h.width);                                        // 76
  put<std::uint16_t>(out, h.height);                                       // 78
  put<std::uint16_t>(out, static_cast<std::uint16_t>(h.codec));            // 80
  put<std::uint16_t>(out, h.quality);                                      // 82
  put<std::uint32_t>(out, h.payloadBytes);                                 // 84
  out.resize(start + kFrameHeaderBytes, 0);                                // 88..95 reserved, zero
}

std::optional<FrameHeader> decodeFrameHeader(const std::uint8_t* d, std::size_t size,
                                             std::size_t* payloadOffset, std::string* why) {
  auto fail = [&](const char* w) -> std::optional<FrameHeader> {
    if (why) *why = w;
    return std::nullopt;
  };
  if (size < 8) return fail("shorter than a frame header");
  if (get<std::uint32_t>(d) != kFrameMagic) return fail("bad magic (not a Lensroom frame)");
  if (get<std::uint16_t>(d + 4) != kFrameHeaderVersion) return fail("unknown frame header version");
  const std::size_t hb = get<std::uint16_t>(d + 6);
  if (hb < kFrameHeaderBytes || hb > size) return fail("header length out of range");
  FrameHeader h;
  h.viewId = get<std::uint32_t>(d + 8);
  h.flags = get<std::uint32_t>(d + 12);
  h.frameNumber = get<std::uint64_t>(d + 16);
  h.lastInputSeq = get<std::int64_t>(d + 24);
  h.sessionTimeUs = get<std::int64_t>(d + 32);
  h.renderMs = get<float>(d + 40);
  h.encodeMs = get<float>(d + 44);
  h.queueMs = get<float>(d + 48);
  h.contextDepthMm = get<float>(d + 52);
  h.lensStart = get<float>(d + 56);
  h.lensEnd = get<float>(d + 60);
  h.lensFraction = get<float>(d + 64);
  h.subvolumeStart = get<float>(d + 68);
  h.subvolumeEnd = get<float>(d + 72);
  h.width = get<std::uint16_t>(d + 76);
  h.height = get<std::uint16_t>(d + 78);
  h.codec = static_cast<Codec>(get<std::uint16_t>(d + 80));
  h.quality = get<std::uint16_t>(d + 82);
  h.payloadBytes = get<std::uint32_t>(d + 84);
  if (hb + h.payloadBytes != size) return fail("payload length does not match the message");
  if (payloadOffset) *payloadOffset = hb;
  return h;
}

}  // namespace lensroom::protocol
