#include "server/store.h"

#include "renderer/core/io/dicomweb.h"
#include "renderer/core/io/secondary_capture.h"
#include "server/log.h"

namespace lensroom::server {

std::variant<StoreTarget, std::string> storeTargetFor(const Scene& scene,
                                                      const std::string& viewUser,
                                                      const std::string& storeUrl) {
  const Dataset* d = nullptr;
  auto withStudy = [&](const std::string& id) -> const Dataset* {
    const Dataset* x = scene.findDataset(id);
    return x && !x->study.studyInstanceUid.empty() ? x : nullptr;
  };
  if (!viewUser.empty()) {
    for (const User& u : scene.users) {
      if (u.id != viewUser) continue;
      d = withStudy(u.regions[Region::Context].dataset);
      if (!d) d = withStudy(u.regions[Region::Focus].dataset);
    }
  }
  for (const auto& x : scene.datasets) {
    if (!d && !x.study.studyInstanceUid.empty()) d = &x;
  }
  if (!d) {
    return std::string(
        "no DICOM study to store into: no dataset of the scene came from DICOM (a Secondary "
        "Capture goes into the study of the data it shows)");
  }
  StoreTarget t;
  t.study = d->study;
  t.dataset = d->id;
  if (!storeUrl.empty()) {
    t.baseUrl = storeUrl;
  } else if (isDicomwebUrl(d->path)) {
    t.baseUrl = d->path;  // dicomwebStore cuts it to its BASE
  } else {
    return "no PACS to store into: dataset " + d->id +
           " was not loaded over DICOMweb and the config names no dicomweb.store_url";
  }
  return t;
}

StoreWorker::StoreWorker(StoreSettings settings, Done done)
    : settings_(std::move(settings)), done_(std::move(done)), thread_([this] { run(); }) {}

StoreWorker::~StoreWorker() {
  {
    std::lock_guard<std::mutex> lock(mutex_);
    stop_ = true;
  }
  wake_.notify_all();
  thread_.join();
}

void StoreWorker::submit(StoreJob job, Image image) {
  {
    std::lock_guard<std::mutex> lock(mutex_);
    jobs_.emplace_back(std::move(job), std::move(image));
  }
  wake_.notify_one();
}

void StoreWorker::run() {
  std::unique_lock<std::mutex> lock(mutex_);
  while (true) {
    wake_.wait(lock, [&] { return stop_ || !jobs_.empty(); });
    if (stop_) return;
    auto [job, image] = std::move(jobs_.front());
    jobs_.pop_front();
    const std::string study = job.target.study.studyInstanceUid;
    const std::string series = seriesOfStudy_[study];
    lock.unlock();
    StoreOutcome out;
    const auto t0 = std::chrono::steady_clock::now();
    try {
      const SecondaryCapture sc =
          makeSecondaryCapture(image, job.target.study, settings_.seriesDescription, series);
      out.sopInstanceUid = dicomwebStore(job.target.baseUrl, study, sc.bytes, settings_.credentials,
                                         settings_.connectTimeout, settings_.timeout);
      out.seriesInstanceUid = sc.seriesInstanceUid;
      logger().info("stored view {} in study {} ({} bytes, {:.1f} s): SOP instance {}",
                    job.viewName, study, sc.bytes.size(),
                    std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count(),
                    out.sopInstanceUid);
    } catch (const std::exception& e) {
      out.error = e.what();
      logger().warn("store of view {} in study {} failed: {}", job.viewName, study, out.error);
    }
    lock.lock();
    if (out.error.empty()) seriesOfStudy_[study] = out.seriesInstanceUid;
    lock.unlock();
    done_(job, out);
    lock.lock();
  }
}

}  // namespace lensroom::server
