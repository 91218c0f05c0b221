// The WADO-RS answer as renderer/core/io/dicomweb.cpp reads it: a multipart/related body from a
// PACS (or whoever answers in its place), fed in pieces of any size. Input: the boundary up to the
// first '\n', one byte choosing the piece size, then the body. Malformed bodies are a LoadError;
// anything else (a crash, a part's bytes delivered outside a part, more bytes out than in) is a
// bug.
#include <algorithm>
#include <cstdint>
#include <string>
#include <vector>

#include "renderer/core/io/dicomweb.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string input(reinterpret_cast<const char*>(data), size);
  const auto nl = input.find('\n');
  if (nl == std::string::npos || nl + 1 >= input.size()) return 0;
  const std::string boundary = input.substr(0, nl);
  const std::size_t piece = 1 + static_cast<unsigned char>(input[nl + 1]);
  const std::string body = input.substr(nl + 2);
  std::size_t out = 0, open = 0, ended = 0;
  bool inPart = false;
  try {
    lensroom::io::MultipartReader reader(
        boundary, {[&](std::size_t, const std::vector<std::pair<std::string, std::string>>& h) {
                     if (inPart) __builtin_trap();  // headers of a part while one is open
                     inPart = true;
                     ++open;
                     (void)h;
                   },
                   [&](const char*, std::size_t n) {
                     if (!inPart) __builtin_trap();  // bytes outside a part
                     out += n;
                   },
                   [&] {
                     if (!inPart) __builtin_trap();
                     inPart = false;
                     ++ended;
                   }});
    for (std::size_t at = 0; at < body.size(); at += piece) {
      reader.feed(body.data() + at, std::min(piece, body.size() - at));
    }
    if (reader.complete() && inPart) __builtin_trap();  // closed with a part still open
    if (reader.parts() != open) __builtin_trap();
  } catch (const lensroom::LoadError&) {
  }
  if (out > body.size()) __builtin_trap();  // more bytes out than came in
  return 0;
}
