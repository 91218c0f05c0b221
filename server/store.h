#pragma once
// store_view: a view's full-quality image stored in the study it shows, as a DICOM Secondary
// Capture sent to the PACS over DICOMweb (STOW-RS). The service thread picks the study and the
// PACS (storeTargetFor) when the request arrives, the render thread renders the view, and the
// StoreWorker makes the object and sends it on its own thread, so no other view waits for the PACS.
// Every capture of a session into one study goes into one series ("Lensroom views").
#include <chrono>
#include <condition_variable>
#include <cstdint>
#include <deque>
#include <functional>
#include <limits>
#include <map>
#include <mutex>
#include <optional>
#include <string>
#include <thread>
#include <variant>
#include <vector>

#include "renderer/core/image.h"
#include "renderer/core/io/load.h"
#include "renderer/core/scene.h"

namespace lensroom::server {

// Where a view's image goes.
struct StoreTarget {
  std::string baseUrl;  // dicomweb[s]://HOST[:PORT]/BASE: the config's store_url, or the dataset's
  StudyInfo study;      // the study the view shows (its StudyInstanceUID is required)
  std::string dataset;  // the dataset that study came from
};

// The study of the dataset a view shows: the view's user's context dataset, else their focus
// dataset, else (and for the bird's-eye view, `viewUser` empty) the scene's first dataset with a
// DICOM study. The PACS: `storeUrl` when set, else that dataset's own dicomweb:// URL. Otherwise
// the reason there is none, for the error the client gets.
std::variant<StoreTarget, std::string> storeTargetFor(const Scene& scene,
                                                      const std::string& viewUser,
                                                      const std::string& storeUrl);

struct StoreJob {
  std::uint64_t conn = 0;  // the connection that asked
  std::optional<std::int64_t> seq;
  int view = 0;
  std::string viewName;
  StoreTarget target;
  // The renderer's background builds when this job last found its variant missing: it waits for
  // the next one (the render thread's bookkeeping).
  std::uint64_t waitingForBuild = std::numeric_limits<std::uint64_t>::max();
};

struct StoreSettings {
  std::vector<DicomwebCredential> credentials;
  std::string seriesDescription = "Lensroom views";
  std::chrono::milliseconds connectTimeout{10'000}, timeout{120'000};
};

struct StoreOutcome {
  std::string sopInstanceUid, seriesInstanceUid;  // when stored
  std::string error;                              // else why not
};

// One thread that makes and sends the Secondary Captures, in the order submitted.
class StoreWorker {
 public:
  using Done = std::function<void(const StoreJob&, const StoreOutcome&)>;
  StoreWorker(StoreSettings settings, Done done);
  ~StoreWorker();  // finishes the job in hand, drops the rest (their Done is not called)
  StoreWorker(const StoreWorker&) = delete;
  StoreWorker& operator=(const StoreWorker&) = delete;

  void submit(StoreJob job, Image image);

 private:
  void run();
  StoreSettings settings_;
  Done done_;
  std::mutex mutex_;
  std::condition_variable wake_;
  std::deque<std::pair<StoreJob, Image>> jobs_;
  bool stop_ = false;
  std::map<std::string, std::string> seriesOfStudy_;  // study UID -> this session's capture series
  std::thread thread_;
};

}  // namespace lensroom::server
