#pragma once
// Asynchronous RGBA8 readback through a ring of pixel buffer objects: start() queues the copy of a
// framebuffer into the next PBO and returns at once; finish() maps the oldest PBO (waiting on its
// fence only if the GPU has not finished) and returns the image top row first. With two PBOs a
// render loop reads frame n while frame n+1 renders.
#include <GL/glcorearb.h>

#include <deque>
#include <optional>
#include <vector>

#include "renderer/core/image.h"
#include "renderer/gl/gl_objects.h"

namespace lensroom::gl {

class AsyncReadback {
 public:
  explicit AsyncReadback(int ring = 2);
  ~AsyncReadback();
  AsyncReadback(const AsyncReadback&) = delete;
  AsyncReadback& operator=(const AsyncReadback&) = delete;

  // Queues a copy of framebuffer `fbo`'s colour attachment 0 (w x h from (x, y), bottom row first
  // in GL). If every PBO is in flight, the oldest is finished first and dropped (newest wins).
  void start(GLuint fbo, int x, int y, int width, int height);
  void start(GLuint fbo, int width, int height) { start(fbo, 0, 0, width, height); }
  // The oldest queued frame, or nothing when none is queued. Blocks until that copy is done.
  std::optional<Image> finish();
  // True when the oldest queued copy has completed (finish() would not wait).
  bool ready() const;
  std::size_t pending() const { return inFlight_.size(); }

 private:
  struct Slot {
    Buffer pbo;
    std::size_t capacity = 0;
  };
  struct InFlight {
    std::size_t slot;
    int width, height;
    GLsync fence;
  };
  std::vector<Slot> slots_;
  std::deque<InFlight> inFlight_;
  std::size_t next_ = 0;
};

}  // namespace lensroom::gl
