// The render and preview threads (server.h): which view to draw next, drawing it, previews while
// a GL variant builds, encoding, and publishing each frame to its subscribers.
#include <algorithm>
#include <cstdio>
#include <cstdlib>
#include <iostream>
#include <limits>
#include <set>

#include "renderer/core/frame_plan.h"
#include "renderer/core/reference_renderer.h"
#include "renderer/gl/gl_raycaster.h"
#include "server/jpeg.h"
#include "server/log.h"
#include "server/png.h"
#include "server/server.h"

namespace lensroom::server {

using Clock = std::chrono::steady_clock;

// A full-quality frame is drawn in bands of about this much render time (RenderServer::
// PieceFrame): what a view that moves waits, at most, for another view's full-quality frame.
constexpr double kPieceMs = 30.0;
// Thinner bands than this cost more in per-draw overhead than they save in waiting.
constexpr int kPieceMinRows = 8;
// How long a frame whose GL variant is building waits for the build before the preview thread
// draws it instead: a variant in the driver's shader cache builds in 10-70 ms on llvmpipe alone,
// 50-160 ms beside a meeting's frames and the other builder; a new one takes seconds. The wait
// holds nothing else up (other views render meanwhile), and a preview costs 0.3-0.5 s of a core.
constexpr auto kBuildWait = std::chrono::milliseconds(200);

// LENSROOM_RENDER_LOG=1: a line per draw of the render thread on stderr (when, which view, what,
// how long), to see what a view that waited was waiting for.
void renderLog(TimeUs now, ViewId view, const std::string& what, double ms) {
  static const bool on = std::getenv("LENSROOM_RENDER_LOG") != nullptr;
  if (on) {
    std::fprintf(stderr, "lensroom: render: %.1f ms: view %llu %s %.1f ms\n", now / 1000.0,
                 static_cast<unsigned long long>(view), what.c_str(), ms);
  }
}

// ---- render thread ------------------------------------------------------------------------

void RenderServer::renderMain() {
  std::unique_ptr<Renderer> renderer;
  try {
    renderer = factory_();
  } catch (const std::exception& e) {
    logger().critical("cannot create the renderer: {}", e.what());
  }
  // A renderer that builds variants in the background says when one is built: the views drawn
  // as previews meanwhile render again (full quality).
  if (renderer) {
    std::lock_guard<std::mutex> lock(shared_.mutex);
    shared_.rendererUp = true;
  }
  if (renderer) {
    renderer->setOnBuilt([this] {
      {
        std::lock_guard<std::mutex> lock(shared_.mutex);
        const TimeUs now = sessionNow();
        ++shared_.buildsFinished;
        for (ViewId v : shared_.awaitingBuild) shared_.scheduler.markDirty(v, now, false);
        shared_.awaitingBuild.clear();
      }
      shared_.renderWake.notify_all();
    });
  }
  bool prefetched = !renderer;  // at the first moment with nothing to render
  // Planned between frames, a few at a time, so that no frame waits long for the planning.
  std::deque<FrameSnapshot> toPrefetch;
  constexpr int kPrefetchPerTurn = 4;
  JpegEncoder encoder;
  std::unique_lock<std::mutex> lock(shared_.mutex);
  // A finished render (frame nullptr: it failed) to its subscribers; called without the lock,
  // returns with it held.
  auto publish = [&](const RenderJob& j, std::shared_ptr<OutFrame> f, std::uint64_t builds) {
    // Read before the lock: the builder takes its own lock, and calls back into ours.
    std::optional<gl::GlRaycaster::CompileStats> compiles;
    if (const auto* gl = dynamic_cast<const gl::GlRaycaster*>(renderer.get()))
      compiles = gl->buildStats();
    lock.lock();
    if (compiles) {
      shared_.shaderPrograms = static_cast<std::uint64_t>(compiles->programs);
      shared_.shaderCompileSeconds = compiles->ms / 1000.0;
      shared_.shaderFirstDrawSeconds = compiles->firstDrawMs / 1000.0;
    }
    deliverFrame(j, std::move(f), false, builds);
    lock.unlock();
    wakeService();
    lock.lock();
  };
  std::deque<PieceFrame> pieces;  // full-quality frames being drawn, a band at a time
  // Views drawn since the last band: each view that is due gets one frame between two bands.
  std::set<ViewId> sinceBand;
  // Frames whose GL variant is building, until their build is done or kBuildWait is over.
  struct Waiting {
    PreviewJob p;
    Clock::time_point until;
    std::uint64_t builds;  // Shared::buildsFinished when last looked at
  };
  std::deque<Waiting> waiting;
  // A job whose renderer is ready (lock held, and held again on return): a full-quality frame
  // joins the pieces, drawn band by band between the other views' frames; an interactive frame
  // is drawn at once.
  auto start = [&](PreviewJob p) {
    if (p.job.fullQuality) {
      pieces.push_back({p.job, std::move(p.snapshot), std::move(p.frame), p.buildsBefore, {}, 0});
      return;
    }
    lock.unlock();
    bool ok = true;
    try {
      const RenderResult r = renderer->render(p.snapshot, renderSettings(false));
      renderLog(sessionNow(), p.job.view, "interactive", r.stats.ms);
      encodeFrame(r, p.job, false, encoder, *p.frame);
    } catch (const std::exception& e) {
      ok = false;
      logger().error("render of view {} failed: {}", p.job.view, e.what());
    }
    publish(p.job, ok ? std::move(p.frame) : nullptr, p.buildsBefore);
  };
  while (!shared_.stopRender) {
    if (renderer && prefetched && toPrefetch.empty()) {
      for (FrameSnapshot& f : framesToPrefetch(*renderer, false))
        toPrefetch.push_back(std::move(f));
    }
    if (!toPrefetch.empty()) {
      lock.unlock();
      for (int i = 0; i < kPrefetchPerTurn && !toPrefetch.empty(); ++i) {
        for (bool full : {false, true})
          renderer->prefetch(toPrefetch.front(), renderSettings(full));
        toPrefetch.pop_front();
      }
      lock.lock();
    }
    // A store_view first: its user is waiting for the answer.
    if (renderer && !shared_.storeJobs.empty() &&
        shared_.storeJobs.front().waitingForBuild != shared_.buildsFinished) {
      renderStore(*renderer, lock);
      continue;
    }
    const TimeUs now = sessionNow();
    TimeUs wake = 0;
    // A view renders only while some subscriber can take a new frame of it. A connection whose
    // slot for the view still holds an unsent frame (a slow or stalled reader) does not make the
    // view render again: the view stays dirty and renders, with the newest state, once a slot is
    // free (the service thread wakes this thread whenever it hands a frame to the socket).
    auto subscribed = [&](ViewId v) {
      for (const auto& [id, c] : shared_.conns) {
        if (!c.userId.empty() && std::find(c.views.begin(), c.views.end(), v) != c.views.end() &&
            c.slots.find(v) == c.slots.end()) {
          return true;
        }
      }
      return false;
    };
    // A frame whose GL variant was building is drawn here if the build is done within
    // kBuildWait (a variant in the driver's cache builds in 10-70 ms), else by the preview
    // thread; this thread goes on with the other views meanwhile.
    const auto clockNow = Clock::now();
    for (auto it = waiting.begin(); it != waiting.end();) {
      if (it->builds != shared_.buildsFinished) {
        it->builds = shared_.buildsFinished;
        lock.unlock();
        bool ready = true;  // a frame that cannot render says why in render()
        try {
          ready = renderer->prepare(it->p.snapshot, renderSettings(it->p.job.fullQuality));
        } catch (const std::exception&) {
        }
        lock.lock();
        if (ready) {
          start(std::move(it->p));
          it = waiting.erase(it);
          continue;
        }
      }
      if (clockNow >= it->until) {
        renderLog(sessionNow(), it->p.job.view, "to the preview thread", 0.0);
        shared_.previewJobs.push_back(std::move(it->p));
        shared_.previewWake.notify_one();
        it = waiting.erase(it);
        continue;
      }
      ++it;
    }
    // A piecewise frame whose view has moved since its snapshot is stale: dropped, and the view
    // renders again (at interactive quality while it moves).
    std::erase_if(pieces, [&](const PieceFrame& p) {
      if (!shared_.scheduler.movedSince(p.job.view, p.job.timeUs)) return false;
      shared_.scheduler.finished(p.job, false);
      metrics_.add("lensroom_frames_abandoned_total", {{"view", std::to_string(p.job.view)}});
      return true;
    });
    // Between two bands of a piecewise frame every view that is due gets one frame, so that a
    // view that moves waits for one band of another view's full-quality frame, not for the whole
    // of it, and the pieces still advance while several views move.
    std::optional<RenderJob> job;
    if (renderer && pieces.empty()) {
      sinceBand.clear();
      job = shared_.scheduler.next(now, subscribed, &wake);
    } else if (renderer) {
      job = shared_.scheduler.next(
          now, [&](ViewId v) { return subscribed(v) && sinceBand.count(v) == 0; }, &wake);
      if (job) sinceBand.insert(job->view);
    }
    if (!job && !pieces.empty()) {
      PieceFrame p = std::move(pieces.front());
      pieces.pop_front();
      lock.unlock();
      bool done = true, ok = true;
      try {
        const int from = p.rowsDone;
        const double before = p.result.stats.ms;
        done = drawPiece(*renderer, p);
        renderLog(sessionNow(), p.job.view,
                  fmt::format("band {}-{} of {}", from, p.rowsDone, p.result.image.height),
                  p.result.stats.ms - before);
        if (done) encodeFrame(p.result, p.job, false, encoder, *p.frame);
      } catch (const std::exception& e) {
        ok = false;
        logger().error("render of view {} failed: {}", p.job.view, e.what());
      }
      sinceBand.clear();
      if (done) {
        publish(p.job, ok ? std::move(p.frame) : nullptr, p.buildsBefore);
      } else {
        lock.lock();
        pieces.push_back(std::move(p));
      }
      continue;
    }
    if (!job && !prefetched) {
      prefetched = true;
      for (FrameSnapshot& f : framesToPrefetch(*renderer, true)) toPrefetch.push_back(std::move(f));
      continue;
    }
    if (!job && !toPrefetch.empty()) continue;
    if (!job) {
      auto until = wake == std::numeric_limits<TimeUs>::max()
                       ? Clock::time_point::max()
                       : epoch_ + std::chrono::microseconds(wake - startUs_);
      for (const Waiting& w : waiting) until = std::min(until, w.until);
      if (until == Clock::time_point::max() || !renderer) {
        shared_.renderWake.wait(lock);
      } else {
        shared_.renderWake.wait_until(lock, until);
      }
      continue;
    }
    PreviewJob p{*job, shared_.session.snapshot(job->view, job->timeUs),
                 std::make_shared<OutFrame>(), shared_.buildsFinished};
    for (const auto& [id, c] : shared_.conns) p.frame->seqs[id] = c.lastSeq;
    lock.unlock();
    bool ready = true;
    try {
      ready = renderer->prepare(p.snapshot, renderSettings(job->fullQuality));
    } catch (const std::exception&) {
    }
    lock.lock();
    if (!ready) {
      // Its GL variant is building on the renderer's builder thread.
      renderLog(sessionNow(), job->view, "waits for its variant", 0.0);
      waiting.push_back({std::move(p), Clock::now() + kBuildWait, shared_.buildsFinished});
      continue;
    }
    start(std::move(p));
  }
}

bool RenderServer::drawPiece(Renderer& renderer, PieceFrame& p) {
  RenderSettings s = renderSettings(true);
  const Viewport size = imageSize(p.snapshot.viewport, s.resolutionScale);
  // As many rows as kPieceMs allows at what each row of this view cost in its last full-quality
  // frame (a band's time spread over its rows). The cost varies down the image (the middle rows
  // cross the most volume), so a band is sized row by row. A row not drawn before is guessed at
  // the mean of those that were; with none, the band is an eighth of the frame.
  std::vector<double>& cost = pieceRowMs_[p.job.view];
  if (cost.size() != static_cast<std::size_t>(size.height))
    cost.assign(static_cast<std::size_t>(size.height), -1.0);
  double known = 0.0;
  int knownRows = 0;
  for (const double c : cost) {
    if (c >= 0.0) {
      known += c;
      ++knownRows;
    }
  }
  const int left = size.height - p.rowsDone;
  int rows = 0;
  if (knownRows == 0) {
    rows = std::max(1, size.height / 8);
  } else {
    const double mean = known / knownRows;
    double sum = 0.0;
    for (; rows < left; ++rows) {
      const double c = cost[static_cast<std::size_t>(p.rowsDone + rows)];
      const double guess = c >= 0.0 ? c : mean;
      if (rows >= kPieceMinRows && sum + guess > kPieceMs) break;
      sum += guess;
    }
  }
  rows = std::clamp(rows, std::min(left, kPieceMinRows), left);
  s.rowBegin = p.rowsDone;
  s.rowEnd = p.rowsDone + rows;
  const RenderResult band = renderer.render(p.snapshot, s);
  if (band.image.width != size.width || band.image.height != rows)
    throw std::logic_error("a band of the wrong size from the renderer");
  for (int r = s.rowBegin; r < s.rowEnd; ++r)
    cost[static_cast<std::size_t>(r)] = band.stats.ms / rows;
  RenderResult& whole = p.result;
  if (p.rowsDone == 0) {
    whole.image = Image(size.width, size.height);
    whole.depth = band.depth;
    whole.stats.width = size.width;
    whole.stats.height = size.height;
  }
  std::copy(band.image.rgba.begin(), band.image.rgba.end(),
            whole.image.rgba.begin() + static_cast<std::ptrdiff_t>(p.rowsDone) * size.width * 4);
  whole.stats.samples += band.stats.samples;
  whole.stats.ms += band.stats.ms;
  p.rowsDone += rows;
  return p.rowsDone == size.height;
}

void RenderServer::renderStore(Renderer& renderer, std::unique_lock<std::mutex>& lock) {
  StoreJob job = std::move(shared_.storeJobs.front());
  shared_.storeJobs.pop_front();
  // The view as it is now, at full quality: what its user sees once the input stops.
  const FrameSnapshot snap = shared_.session.snapshot(job.view, sessionNow());
  const std::uint64_t builds = shared_.buildsFinished;
  lock.unlock();
  std::optional<Image> image;
  std::string error;
  try {
    const RenderSettings settings = renderSettings(true);
    if (renderer.prepare(snap, settings)) image = renderer.render(snap, settings).image;
  } catch (const std::exception& e) {
    error = e.what();
  }
  lock.lock();
  if (image) {
    storeWorker_->submit(std::move(job), std::move(*image));
  } else if (!error.empty()) {
    logger().error("render of view {} for store_view failed: {}", job.viewName, error);
    StoreOutcome failed;
    failed.error = "the view could not be rendered: " + error;
    finishStore(job, failed);
    lock.unlock();
    wakeService();
    lock.lock();
  } else {
    // Its GL variant is building: taken again when a build finishes (onBuilt wakes this thread).
    job.waitingForBuild = builds;
    shared_.storeJobs.push_front(std::move(job));
  }
}

void RenderServer::previewMain() {
  // The exact CPU reference on one thread, leaving the other core to the render and the build.
  ReferenceRenderer preview;
  JpegEncoder encoder;
  std::unique_lock<std::mutex> lock(shared_.mutex);
  while (true) {
    shared_.previewWake.wait(lock,
                             [&] { return shared_.stopRender || !shared_.previewJobs.empty(); });
    if (shared_.stopRender) break;
    PreviewJob p = std::move(shared_.previewJobs.front());
    shared_.previewJobs.pop_front();
    lock.unlock();
    bool ok = true;
    try {
      RenderSettings settings = renderSettings(false);
      settings.threads = 1;
      encodeFrame(preview.render(p.snapshot, settings), p.job, true, encoder, *p.frame);
    } catch (const std::exception& e) {
      ok = false;
      logger().error("preview of view {} failed: {}", p.job.view, e.what());
    }
    lock.lock();
    deliverFrame(p.job, ok ? std::move(p.frame) : nullptr, true, p.buildsBefore);
    lock.unlock();
    wakeService();
    lock.lock();
  }
}

void RenderServer::encodeFrame(const RenderResult& result, const RenderJob& job, bool preview,
                               JpegEncoder& encoder, OutFrame& frame) const {
  const auto t0 = Clock::now();
  // Stills (full-quality frames) by still_codec; interactive frames and previews stay small.
  using S = ServerConfig::StillCodec;
  const bool still = job.fullQuality && !preview;
  const S codec = still ? config_.stillCodec : S::Jpeg;
  if (codec == S::Png) {
    frame.payload = encodePng(result.image);
  } else if (codec == S::Jpeg100) {
    frame.payload = encoder.encode(result.image, 100, false);
  } else {
    frame.payload = encoder.encode(result.image, config_.jpegQuality, config_.jpegSubsample);
  }
  const double encodeMs = std::chrono::duration<double, std::milli>(Clock::now() - t0).count();
  protocol::FrameHeader& h = frame.header;
  h.viewId = job.view;
  h.flags = (still ? protocol::kFrameFullQuality : 0u) |
            (result.depth.valid ? protocol::kFrameDepthValid : 0u) |
            (preview ? protocol::kFramePreview : 0u);
  h.frameNumber = job.frameNumber;
  h.sessionTimeUs = job.timeUs;
  h.renderMs = static_cast<float>(result.stats.ms);
  h.encodeMs = static_cast<float>(encodeMs);
  h.contextDepthMm = static_cast<float>(result.depth.contextDepthMm);
  h.lensStart = static_cast<float>(result.depth.lensStart);
  h.lensEnd = static_cast<float>(result.depth.lensEnd);
  h.lensFraction = static_cast<float>(result.depth.lensFraction);
  h.subvolumeStart = static_cast<float>(result.depth.subvolumeStart);
  h.subvolumeEnd = static_cast<float>(result.depth.subvolumeEnd);
  h.width = static_cast<std::uint16_t>(result.image.width);
  h.height = static_cast<std::uint16_t>(result.image.height);
  h.codec = codec == S::Png ? protocol::Codec::Png : protocol::Codec::Jpeg;
  h.quality = static_cast<std::uint16_t>(codec == S::Png       ? 0
                                         : codec == S::Jpeg100 ? 100
                                                               : config_.jpegQuality);
  h.payloadBytes = static_cast<std::uint32_t>(frame.payload.size());
  frame.readyAt = Clock::now();
}

void RenderServer::deliverFrame(const RenderJob& job, std::shared_ptr<OutFrame> frame, bool preview,
                                std::uint64_t buildsBefore) {
  shared_.scheduler.finished(job,
                             frame != nullptr && shared_.session.animating(job.view, job.timeUs));
  if (!frame) {
    ++shared_.rendersFailed;
    metrics_.add("lensroom_render_failures_total");
    return;
  }
  const char* quality = preview ? "preview" : job.fullQuality ? "full" : "interactive";
  metrics_.add("lensroom_frames_rendered_total",
               {{"quality", quality}, {"view", std::to_string(job.view)}});
  metrics_.observe("lensroom_render_seconds", {{"quality", quality}},
                   frame->header.renderMs / 1000.0);
  metrics_.observe("lensroom_encode_seconds", {{"quality", quality}},
                   frame->header.encodeMs / 1000.0);
  if (preview) {
    ++shared_.previewFrames;
    // A build that finished while the preview was drawn may be this view's: look again now.
    if (shared_.buildsFinished != buildsBefore)
      shared_.scheduler.markDirty(job.view, sessionNow(), false);
    else
      shared_.awaitingBuild.insert(job.view);
    shared_.renderWake.notify_one();
  }
  std::shared_ptr<const OutFrame> out = std::move(frame);
  shared_.lastFrame[job.view] = out;
  for (auto& [id, c] : shared_.conns) {
    if (c.userId.empty() || std::find(c.views.begin(), c.views.end(), job.view) == c.views.end())
      continue;
    auto& slot = c.slots[job.view];
    if (slot) {  // newest wins: the unsent older frame is dropped
      ++c.stats.framesReplaced;
      metrics_.add("lensroom_frames_dropped_total", {{"view", std::to_string(job.view)}});
    }
    slot = out;
  }
}

std::vector<FrameSnapshot> RenderServer::framesToPrefetch(const Renderer& renderer, bool first) {
  if (first) {
    shared_.prefetchFor.clear();  // the whole reachable set covers them
    return reachableFrames(shared_.session, sessionNow());
  }
  // One step ahead of the last change, once the builds the change itself needed are done: a
  // speculative build cannot be interrupted, so none starts while a frame still waits.
  if (shared_.prefetchFor.empty() || renderer.buildsPending() > 0) return {};
  const std::string user = shared_.prefetchFor.front();
  shared_.prefetchFor.erase(shared_.prefetchFor.begin());
  return nextFrames(shared_.session, user, sessionNow());
}

}  // namespace lensroom::server
