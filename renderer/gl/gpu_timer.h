#pragma once
// GPU time of a stretch of GL commands through GL_TIME_ELAPSED queries (ARB_timer_query, core in
// 3.3). begin()/end() bracket the work; elapsedMs() waits for the result. One query in flight per
// timer; queries do not nest.
#include <GL/glcorearb.h>

#include "renderer/gl/gl_objects.h"

namespace lensroom::gl {

class GpuTimer {
 public:
  GpuTimer() : query_(makeQuery(GL_TIME_ELAPSED)) {}
  void begin() { glBeginQuery(GL_TIME_ELAPSED, query_.id()); }
  void end() {
    glEndQuery(GL_TIME_ELAPSED);
    pending_ = true;
  }
  bool ready() const {
    if (!pending_) return false;
    GLint available = GL_FALSE;
    glGetQueryObjectiv(query_.id(), GL_QUERY_RESULT_AVAILABLE, &available);
    return available == GL_TRUE;
  }
  // Milliseconds between begin() and end(); waits for the GPU. 0 when nothing was timed.
  double elapsedMs() {
    if (!pending_) return 0.0;
    GLuint64 ns = 0;
    glGetQueryObjectui64v(query_.id(), GL_QUERY_RESULT, &ns);
    pending_ = false;
    return static_cast<double>(ns) * 1e-6;
  }

 private:
  Query query_;
  bool pending_ = false;
};

}  // namespace lensroom::gl
