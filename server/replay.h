#pragma once
// Journal replay (`./lensroom replay`): re-runs a journal on its own session clock and
// renders the frames each view would show. No wall clock is read: the frames are a function of
// the journal and the options, so two replays give identical images.
//
// Which frames: for every view asked for, one full-quality frame at the session time of every
// record that may change that view's image (the state after every record up to that time), and
// one at every time in `at` (the state after every record with time <= t: what a live frame
// stamped with session time t showed). `everyUs` adds a frame every that many microseconds from
// the first record to the last (animations: a trace fading, a sub-volume shrinking).
#include <cstdint>
#include <filesystem>
#include <functional>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "renderer/core/image.h"
#include "renderer/core/renderer.h"
#include "server/durable.h"
#include "server/journal.h"
#include "server/session.h"

namespace lensroom::server {

struct ReplayOptions {
  std::vector<std::string> views;  // "birdseye" or user ids; empty: every view
  std::vector<TimeUs> at;          // extra frame times
  bool everyRecord = true;         // a frame per view after each record that dirtied it
  TimeUs everyUs = 0;              // > 0: also a frame every this many us
  std::optional<double> step;      // default: the journal header's render.step
  std::function<std::unique_ptr<Renderer>()> renderer;  // default: the CPU reference
};

struct ReplayFrame {
  ViewId view = 0;
  std::string viewName;
  std::uint64_t afterRecord = 0;  // the last record applied
  TimeUs timeUs = 0;
  Image image;
  DepthToolNumbers depth;
};

struct ReplayResult {
  JournalHeader header;
  std::vector<ReplayFrame> frames;   // in time order, views in id order within one time
  std::unique_ptr<Session> session;  // after the last record
  std::uint64_t records = 0;         // input records applied
  TimeUs endUs = 0;                  // time of the last record
  // The journal had a torn or corrupt tail: everything before it was replayed and this says
  // where it stopped (record number and why). Callers report it; the tool exits non-zero.
  std::optional<std::string> tailError;
};

// Replays `path`: a segment file, or a journal directory (its retained segments in order). A
// journal whose first retained segment is not journal.lrj starts from that segment's checkpoint.
// Throws JournalError (record number and reason) for a journal that cannot be
// read at all, is of a newer format or protocol, or holds a record that does not apply.
ReplayResult replayJournal(const std::filesystem::path& path, const ReplayOptions& options = {});
ReplayResult replayRecords(const JournalReadResult& journal, const ReplayOptions& options = {});

// The state of the session after every record with time <= t (no rendering).
std::unique_ptr<Session> sessionAt(const JournalReadResult& journal, TimeUs t);

}  // namespace lensroom::server
