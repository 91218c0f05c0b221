#pragma once
// Which view to render next, and at which quality. Pure bookkeeping over explicit session times
// (no clock read here), so that it is tested without threads or a renderer.
//
//  * Only dirty views render; a view nobody subscribes to stays dirty until someone does.
//  * Continuous input (poses, nudges, camera drags, scrolls) renders at interactive quality; once
//    no continuous input has touched the view for `refineDelayUs`, one full-quality frame follows.
//  * Inputs between frames coalesce: a dirty view is one pending render whatever the number of
//    inputs that dirtied it (the snapshot shows the latest state: latest pose wins).
//  * An animating view (trace fading, sub-volume shrinking, 4D playing) stays dirty until the
//    session says it has stopped, re-rendering at most every `animationIntervalUs`.
//  * At most one render per view at a time.
//  * A view changed by a discrete input of its own user (a mode, a preset, a sculpt step: not
//    continuous; markDirty's `first`) goes before the others, so that the change is on screen one
//    frame after it, at most once per `discretePriorityIntervalUs`; otherwise, and among equals,
//    the oldest request first. Other views the change touches (the bird's-eye view) wait their
//    turn, so that a view that moves waits for one such frame, not for every view the change
//    touched. While other views move, that first frame is at interactive quality (a full-quality
//    one follows as after motion), so the change shows after one quick frame.
//
// Threading: not thread-safe; the server guards it with Shared::mutex (server/server.h).
#include <cstdint>
#include <functional>
#include <map>
#include <optional>

#include "renderer/core/time.h"
#include "server/session.h"

namespace lensroom::server {

struct SchedulerConfig {
  TimeUs refineDelayUs = 150'000;       // full quality this long after the last continuous input
  TimeUs animationIntervalUs = 33'333;  // animations re-render at most at 30 frames/s
  // A view goes first (markDirty's `first`) at most this often: a client sending discrete inputs
  // without pause gains one frame per interval, never the render thread.
  TimeUs discretePriorityIntervalUs = 1'000'000;
};

struct RenderJob {
  ViewId view = 0;
  bool fullQuality = true;
  TimeUs timeUs = 0;              // the session time the frame shows
  std::uint64_t frameNumber = 0;  // per view, from 1
};

class Scheduler {
 public:
  explicit Scheduler(SchedulerConfig c = {}) : config_(c) {}

  // An accepted input changed what the view shows. continuous: a pose, nudge, drag or scroll.
  // first: a discrete change (a mode, a preset, a sculpt step) made by the view's own user, who
  // waits for it: the view goes before the others (see the class comment).
  void markDirty(ViewId view, TimeUs t, bool continuous, bool first = false);

  // The next render among views for which `subscribed(view)` holds, the oldest request first; or
  // nothing, with *wakeAtUs set to the time something becomes due (INT64_MAX: nothing pending).
  std::optional<RenderJob> next(TimeUs now, const std::function<bool(ViewId)>& subscribed,
                                TimeUs* wakeAtUs);
  // The render of `job` finished; `stillAnimating`: the session's animating(view, job.timeUs).
  void finished(const RenderJob& job, bool stillAnimating);

  // Continuous input has touched the view after session time t (a frame started at t is stale).
  bool movedSince(ViewId v, TimeUs t) const;
  bool dirty(ViewId v) const;
  bool busy(ViewId v) const;
  std::uint64_t framesStarted(ViewId v) const;

 private:
  struct ViewState {
    bool dirty = false;
    bool rendering = false;
    bool needsRefine = false;  // the last frame was interactive
    bool animating = false;
    bool discrete = false;              // dirtied by a discrete input since its last render began
    TimeUs lastPriorityUs = INT64_MIN;  // when it last went first for a discrete change
    TimeUs dirtySinceUs = 0;
    TimeUs lastContinuousUs = INT64_MIN;
    TimeUs refineSinceUs = 0;  // when the interactive frame a refinement follows was started
    TimeUs notBeforeUs = 0;    // animation pacing
    std::uint64_t frames = 0;
  };
  SchedulerConfig config_;
  std::map<ViewId, ViewState> views_;
};

}  // namespace lensroom::server
