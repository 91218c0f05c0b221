#include "renderer/gl/readback.h"

#include <cstring>
#include <stdexcept>

namespace lensroom::gl {
namespace {

// GL rows run bottom to top; Image rows top to bottom.
void copyFlipped(const std::uint8_t* src, Image& out) {
  const std::size_t row = static_cast<std::size_t>(out.width) * 4;
  for (int y = 0; y < out.height; ++y) {
    std::memcpy(&out.rgba[static_cast<std::size_t>(y) * row],
                src + static_cast<std::size_t>(out.height - 1 - y) * row, row);
  }
}

}  // namespace

AsyncReadback::AsyncReadback(int ring) {
  if (ring < 1) throw std::invalid_argument("AsyncReadback: ring must hold at least one PBO");
  slots_.resize(static_cast<std::size_t>(ring));
  for (Slot& s : slots_) s.pbo = makeBuffer();
}

AsyncReadback::~AsyncReadback() {
  for (InFlight& f : inFlight_) glDeleteSync(f.fence);
}

void AsyncReadback::start(GLuint fbo, int x, int y, int width, int height) {
  if (inFlight_.size() == slots_.size()) {
    // Every PBO is busy: drop the oldest frame (the newer one supersedes it).
    glDeleteSync(inFlight_.front().fence);
    inFlight_.pop_front();
  }
  const std::size_t slot = next_;
  next_ = (next_ + 1) % slots_.size();
  Slot& s = slots_[slot];
  const std::size_t bytes = static_cast<std::size_t>(width) * static_cast<std::size_t>(height) * 4;
  if (s.capacity < bytes) {
    glNamedBufferData(s.pbo.id(), static_cast<GLsizeiptr>(bytes), nullptr, GL_STREAM_READ);
    s.capacity = bytes;
  }
  glBindFramebuffer(GL_READ_FRAMEBUFFER, fbo);
  glNamedFramebufferReadBuffer(fbo, GL_COLOR_ATTACHMENT0);
  glBindBuffer(GL_PIXEL_PACK_BUFFER, s.pbo.id());
  glPixelStorei(GL_PACK_ALIGNMENT, 1);
  glReadPixels(x, y, width, height, GL_RGBA, GL_UNSIGNED_BYTE, nullptr);
  glBindBuffer(GL_PIXEL_PACK_BUFFER, 0);
  GLsync fence = glFenceSync(GL_SYNC_GPU_COMMANDS_COMPLETE, 0);
  glFlush();
  inFlight_.push_back({slot, width, height, fence});
}

bool AsyncReadback::ready() const {
  if (inFlight_.empty()) return false;
  GLint status = GL_UNSIGNALED;
  glGetSynciv(inFlight_.front().fence, GL_SYNC_STATUS, 1, nullptr, &status);
  return status == GL_SIGNALED;
}

std::optional<Image> AsyncReadback::finish() {
  if (inFlight_.empty()) return std::nullopt;
  InFlight f = inFlight_.front();
  inFlight_.pop_front();
  glClientWaitSync(f.fence, GL_SYNC_FLUSH_COMMANDS_BIT, GLuint64{10} * 1000 * 1000 * 1000);
  glDeleteSync(f.fence);
  const std::size_t bytes =
      static_cast<std::size_t>(f.width) * static_cast<std::size_t>(f.height) * 4;
  const void* p = glMapNamedBufferRange(slots_[f.slot].pbo.id(), 0, static_cast<GLsizeiptr>(bytes),
                                        GL_MAP_READ_BIT);
  if (p == nullptr) throw std::runtime_error("AsyncReadback: glMapNamedBufferRange failed");
  Image out(f.width, f.height);
  copyFlipped(static_cast<const std::uint8_t*>(p), out);
  glUnmapNamedBuffer(slots_[f.slot].pbo.id());
  return out;
}

}  // namespace lensroom::gl
