#pragma once
// The scripted meeting of `./lensroom demo` without a display: a real lensroom-serve process on a
// free loopback port, a radiologist and a surgeon who act through protocol v1 (slice, sub-volume,
// trace, sculpt, authority), and the meeting-room screen (the observer) that records every frame
// of every view. Writes the frames (as received, step number in the name), the saved still, a
// contact sheet (the bird's-eye cells with the lens outlines the client draws), summary.json and
// meeting.log to the output directory.
//
// Threading: one thread does everything; each WebSocket runs its own service thread inside
// client/ws_connection.
#include <iosfwd>
#include <string>

namespace lensroom::client::meeting {

struct MeetingOptions {
  std::string serveBinary;         // lensroom-serve (default: beside this program)
  std::string scene;               // "": the server's default (scenes/default.json)
  std::string renderer;            // "": the server's default (gl, cpu without EGL)
  std::string stillCodec = "png";  // the server's full-quality frames (--still-codec)
  int width = 192, height = 192;   // every view's viewport
  int thumb = 128;                 // contact sheet thumbnail side
  std::string outDir = "out/demo";
  double stepTimeoutS = 60;  // a step that does not settle in this time is reported
  int quietMs = 400;         // a step has settled when no frame came for this long
};

// Runs the meeting; 0 when every step settled, every view got frames and the only errors were
// the ones the script provokes; 1 otherwise, also when it cannot start (what went wrong is
// printed).
int runMeeting(const MeetingOptions& options, std::ostream& out);

}  // namespace lensroom::client::meeting
