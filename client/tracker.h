#pragma once
// Tracker input: 6-DOF poses from an OpenIGTLink server (PLUS, navigation systems: TRANSFORM and
// POSITION messages) or from a recorded pose file, mapped into the scene by a calibration
// transform. Lost tracking (no pose for a set time) is reported, so the HUD shows it instead of a
// silently frozen lens.
#include <atomic>
#include <chrono>
#include <cstdint>
#include <mutex>
#include <optional>
#include <string>
#include <thread>
#include <vector>

#include <glm/glm.hpp>
#include <glm/gtc/quaternion.hpp>

namespace lensroom::client {

using TrackerClock = std::chrono::steady_clock;

struct TrackerPose {
  glm::dvec3 position{0.0};                    // mm
  glm::dquat orientation{1.0, 0.0, 0.0, 0.0};  // unit
  std::int64_t deviceTimeUs = 0;               // the tracker's clock (OpenIGTLink time stamp)
};

// Scene from tracker: a rigid 4x4 (rotation + translation; a scale in the matrix is removed from
// the orientation, and applied to positions).
struct Calibration {
  glm::dmat4 sceneFromTracker{1.0};
  TrackerPose apply(const TrackerPose& p) const;
};
// 16 numbers, row major (the way a matrix is written down), separated by spaces, commas or
// newlines; '#' starts a comment. The bottom row must be 0 0 0 1.
std::optional<Calibration> parseCalibration(const std::string& text, std::string* why = nullptr);
std::optional<Calibration> loadCalibration(const std::string& path, std::string* why = nullptr);

// A 4x4 from a tracker's row-major matrix (OpenIGTLink's TRANSFORM) to a pose; the rotation part
// is orthonormalised first (trackers send float matrices).
TrackerPose poseFromMatrix(const glm::dmat4& m);

// One OpenIGTLink message as read from the stream: its header (kIgtlHeaderBytes) and the body
// that header announced. A TRANSFORM or POSITION of `device` ("" any) with a body size its
// specification allows, a valid CRC and a finite pose gives `pose` (uncalibrated); one that fails
// any of that gives `dropped` (why); any other message gives neither.
inline constexpr std::size_t kIgtlHeaderBytes = 58;
struct IgtlMessage {
  std::optional<TrackerPose> pose;
  std::optional<std::string> dropped;
};
IgtlMessage decodeIgtlMessage(const std::uint8_t* header, const std::uint8_t* body,
                              std::size_t bodyBytes, const std::string& device);
// The body size an OpenIGTLink header announces (the header is kIgtlHeaderBytes long).
std::uint64_t igtlBodyBytes(const std::uint8_t* header);

// Lost-tracking watch: lost when no pose came for `timeoutS` (or none ever came).
struct TrackingWatch {
  double timeoutS = 0.5;
  std::optional<TrackerClock::time_point> last;
  bool lost(TrackerClock::time_point now) const;
  // "tracking", "TRACKING LOST (no pose for 1.2 s)", "TRACKING LOST (no pose yet)".
  std::string describe(TrackerClock::time_point now) const;
};

class TrackerSource {
 public:
  virtual ~TrackerSource() = default;
  // The newest pose since the last call, calibrated into the scene; nothing when none came.
  virtual std::optional<TrackerPose> poll(TrackerClock::time_point now) = 0;
  // For the HUD: source and tracking state.
  virtual std::string status(TrackerClock::time_point now) const = 0;
  virtual bool lost(TrackerClock::time_point now) const = 0;
};

// Connects to an OpenIGTLink server (host:port) and reads TRANSFORM and POSITION messages on its
// own thread (reconnecting every second while the server is away). `device`: only messages of
// this device name count ("" any).
class IgtlTracker : public TrackerSource {
 public:
  IgtlTracker(std::string host, int port, Calibration calibration, double timeoutS,
              std::string device = "");
  ~IgtlTracker() override;
  std::optional<TrackerPose> poll(TrackerClock::time_point now) override;
  std::string status(TrackerClock::time_point now) const override;
  bool lost(TrackerClock::time_point now) const override;
  std::uint64_t messagesReceived() const { return received_.load(); }
  // TRANSFORM and POSITION messages dropped: a body size the specification does not allow, a CRC
  // mismatch, or numbers that are no pose (non-finite, a degenerate rotation). status() counts
  // them, lastDrop() says why the newest was dropped.
  std::uint64_t messagesRejected() const { return rejected_.load(); }
  std::string lastDrop() const;

 private:
  void run();
  bool readSome(int fd, void* data, std::size_t n);
  void drop(const std::string& why);

  std::string host_;
  int port_;
  Calibration calibration_;
  std::string device_;
  std::atomic<bool> stop_{false};
  std::atomic<std::uint64_t> received_{0}, rejected_{0};
  mutable std::mutex mutex_;
  std::optional<TrackerPose> newest_;  // guarded by mutex_
  TrackingWatch watch_;                // guarded by mutex_
  bool connected_ = false;             // guarded by mutex_
  std::string lastDrop_;               // guarded by mutex_
  std::thread thread_;
};

// A recorded pose file: one pose per line, "t_s x y z qw qx qy qz" (seconds from the start, mm,
// a unit quaternion), '#' comments; times non-decreasing. Played back in real time, looping; a gap
// longer than the timeout in the recording shows as lost tracking, as it did when recorded.
struct RecordedPose {
  double timeS = 0;
  TrackerPose pose;
};
std::optional<std::vector<RecordedPose>> parsePoseFile(const std::string& text,
                                                       std::string* why = nullptr);

class PoseFileTracker : public TrackerSource {
 public:
  PoseFileTracker(std::vector<RecordedPose> poses, Calibration calibration, double timeoutS);
  std::optional<TrackerPose> poll(TrackerClock::time_point now) override;
  std::string status(TrackerClock::time_point now) const override;
  bool lost(TrackerClock::time_point now) const override;

 private:
  std::vector<RecordedPose> poses_;
  Calibration calibration_;
  TrackingWatch watch_;
  std::optional<TrackerClock::time_point> start_;
  std::size_t next_ = 0;
  double loopS_ = 0;
  int loop_ = 0;
};

}  // namespace lensroom::client
