#include "server/replay.h"

#include <algorithm>
#include <map>
#include <set>

#include "renderer/core/reference_renderer.h"

namespace lensroom::server {

namespace {

std::string rec(std::uint64_t n) {
  return "record " + std::to_string(n) + ": ";
}

struct Prepared {
  JournalHeader header;
  std::unique_ptr<Session> session;
  std::set<std::uint64_t> trips;
};

Prepared prepare(const JournalReadResult& j) {
  if (j.records.empty()) {
    throw JournalError(j.tailError ? *j.tailError + " (no readable session header)"
                                   : "the journal is empty");
  }
  Prepared p;
  p.header = parseJournalHeader(j.records.front());
  p.session = std::make_unique<Session>(sessionFromHeader(p.header));
  p.trips = scanRestores(j.records);
  if (j.records.front().number > 0) {
    // A continuation segment: the session starts as its checkpoint (the earlier records are gone).
    if (j.records.size() < 2)
      throw JournalError(rec(j.records.front().number + 1) + "no checkpoint");
    try {
      p.session->restoreCheckpoint(parseCheckpoint(j.records[1]), p.header.sceneDir);
    } catch (const JournalError&) {
      throw;
    } catch (const std::exception& e) {
      throw JournalError(rec(j.records[1].number) + "bad checkpoint: " + e.what());
    }
    std::erase_if(p.trips, [&](std::uint64_t t) { return t < j.records.front().number; });
  }
  return p;
}

}  // namespace

std::unique_ptr<Session> sessionAt(const JournalReadResult& j, TimeUs t) {
  Prepared p = prepare(j);
  JournalApplier applier(*p.session, p.header.sceneDir, p.trips);
  for (std::size_t i = 1; i < j.records.size() && j.records[i].timeUs <= t; ++i)
    applier.apply(j.records[i]);
  return std::move(p.session);
}

ReplayResult replayJournal(const std::filesystem::path& path, const ReplayOptions& options) {
  return replayRecords(readJournalChain(path), options);
}

ReplayResult replayRecords(const JournalReadResult& j, const ReplayOptions& options) {
  Prepared p = prepare(j);
  ReplayResult out;
  out.header = p.header;
  out.tailError = j.tailError;
  Session& session = *p.session;

  // The views asked for, by id.
  std::vector<ViewId> views;
  if (options.views.empty()) {
    views = session.viewIds();
  } else {
    for (const auto& name : options.views) {
      std::optional<ViewId> v;
      for (ViewId id : session.viewIds()) {
        if (session.viewName(id) == name) v = id;
      }
      if (!v)
        throw JournalError("no view \"" + name +
                           "\" in this session (views: birdseye and the lens users)");
      if (std::find(views.begin(), views.end(), *v) == views.end()) views.push_back(*v);
    }
  }
  std::sort(views.begin(), views.end());

  // Extra frame times.
  std::set<TimeUs> at(options.at.begin(), options.at.end());
  if (options.everyUs > 0 && j.records.size() > 1) {
    for (TimeUs t = j.records[1].timeUs; t <= j.records.back().timeUs; t += options.everyUs)
      at.insert(t);
  }

  std::unique_ptr<Renderer> renderer =
      options.renderer ? options.renderer() : std::make_unique<ReferenceRenderer>();
  RenderSettings settings;
  settings.step = options.step.value_or(p.header.render.value("step", 0.5));
  settings.resolutionScale = 1.0;  // full quality: what a view settles on

  std::uint64_t lastApplied = 0;
  auto render = [&](const std::vector<ViewId>& which, TimeUs t) {
    for (ViewId v : views) {
      if (std::find(which.begin(), which.end(), v) == which.end()) continue;
      const RenderResult r = renderer->render(session.snapshot(v, t), settings);
      out.frames.push_back({v, session.viewName(v), lastApplied, t, r.image, r.depth});
    }
  };

  JournalApplier applier(session, p.header.sceneDir, p.trips);
  std::set<ViewId> dirty;
  auto atIt = at.begin();
  for (std::size_t i = 1; i < j.records.size(); ++i) {
    const JournalRecord& r = j.records[i];
    // Frames asked for before this record's time show the state before it.
    while (atIt != at.end() && *atIt < r.timeUs) render(views, *atIt++);
    for (ViewId v : applier.apply(r)) dirty.insert(v);
    if (i == 1 && j.records.front().number > 0) {
      for (ViewId v : session.viewIds()) dirty.insert(v);  // the checkpoint it starts from
    }
    lastApplied = r.number;
    if (r.kind == RecordKind::Input) ++out.records;
    out.endUs = r.timeUs;
    const bool lastAtThisTime = i + 1 == j.records.size() || j.records[i + 1].timeUs > r.timeUs;
    if (!lastAtThisTime) continue;
    // At t itself: an `at` frame shows every record up to t (and stands for the record frame).
    const bool atNow = atIt != at.end() && *atIt == r.timeUs;
    if (atNow) {
      render(views, *atIt++);
    } else if (options.everyRecord && !dirty.empty()) {
      render(std::vector<ViewId>(dirty.begin(), dirty.end()), r.timeUs);
    }
    dirty.clear();
  }
  while (atIt != at.end()) render(views, *atIt++);
  out.session = std::move(p.session);
  return out;
}

}  // namespace lensroom::server
