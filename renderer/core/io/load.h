#pragma once
// Loading volumes from files: one entry point that picks the format from the path
// (NIfTI .nii/.nii.gz, DICOM directory or DICOMDIR, NRRD .nrrd/.nhdr, image stacks, InVesalius
// .inv3), or a DICOM series retrieved from a PACS over DICOMweb (dicomweb://, see dicomweb.h and
// docs/dicomweb.md). Bad input is normal: every failure throws LoadError naming the file and what
// is wrong, and no partial dataset is ever returned.
#include <chrono>
#include <cstddef>
#include <filesystem>
#include <functional>
#include <optional>
#include <stdexcept>
#include <string>
#include <vector>

#include <glm/glm.hpp>

#include "renderer/core/study_info.h"
#include "renderer/core/volume.h"

namespace lensroom {

class LoadError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

// A load refused from its header because it would hold more than LoadOptions::memoryBudgetBytes.
class BudgetError : public LoadError {
 public:
  BudgetError(const std::string& what, std::size_t neededBytes, std::size_t budgetBytes)
      : LoadError(what), needed(neededBytes), budget(budgetBytes) {}
  std::size_t needed, budget;
};

// Credentials for a DICOMweb server, given by the configuration (never in a URL). They apply to
// the requests under `urlPrefix` ("dicomweb://pacs.example:8042/dicom-web", or the same with
// dicomwebs://, http:// or https://): same scheme, host and port, and a path under the prefix's
// path at a '/' boundary; the longest matching prefix wins. HTTP Basic when `user` is set, else
// `Authorization: Bearer` when `bearerToken` is set, else nothing is sent. Never shown in errors,
// notes or logs.
struct DicomwebCredential {
  std::string urlPrefix;
  std::string user, password;
  std::string bearerToken;
};

struct LoadOptions {
  // 4D files: which volume to load (default the first), or all of them.
  int frame = 0;
  bool allFrames = false;
  // DICOM with several series: choose by SeriesInstanceUID or by index in the listing.
  std::string seriesUid;
  std::optional<int> seriesIndex;
  // DICOM: only list the series (LoadedVolume::series), decode nothing; frames stay empty.
  bool listSeriesOnly = false;
  // Image stacks carry no spacing: the caller gives it (mm).
  std::optional<glm::dvec3> stackSpacing;
  // A load that would hold more than this many bytes at once (the float samples, plus the file's
  // raw samples while they are converted) is refused from the header, before allocating.
  std::size_t memoryBudgetBytes = std::size_t{4} << 30;
  // Optional registration (4x4 JSON matrix or ITK affine .tfm/.txt, see transform_io.h): when set,
  // every frame's worldFromVoxel becomes referenceFromMoving * worldFromVoxel.
  std::filesystem::path registrationFile;
  // DICOMweb (dicomweb:// and dicomwebs:// paths): credentials by URL prefix, and per request the
  // time to connect and the time for the whole request (answer included).
  std::vector<DicomwebCredential> dicomwebCredentials;
  std::chrono::milliseconds dicomwebConnectTimeout{10'000};
  std::chrono::milliseconds dicomwebTimeout{600'000};
  // What a long load is doing, a line at a time ("decoding DICOM files: 120 of 512 (23 %)"), at
  // most about once a second, from the loading thread (DICOM decoding also from its child
  // process's progress). Unset: nothing is reported.
  std::function<void(const std::string& line)> progress;
};

struct LoadedVolume {
  std::vector<Volume> frames;       // one for 3D data; several for 4D with allFrames
  std::string format;               // "nifti", "dicom", "dicomweb", "nrrd", "stack", "inv3"
  std::vector<std::string> notes;   // what the loader decided ("4D file: loaded volume 0 of 20")
  std::vector<std::string> series;  // DICOM: every series found (uid and description)
  std::string seriesUid;            // DICOM: the series that was loaded
  StudyInfo study;                  // DICOM: patient, study and series of the loaded series
  // The registration applied (referenceFromMoving, RAS mm), when options.registrationFile was set.
  std::optional<glm::dmat4> registration;
  // The most bytes of samples the load held at once (raw and float), as checked against the budget.
  std::size_t peakBytes = 0;
  // What the frames hold now (heldBytes of each).
  std::size_t bytes() const;
};

// Bytes a volume holds in memory: the sample buffer as allocated (its capacity) and the struct.
std::size_t heldBytes(const Volume& v);

// One memory budget shared by several loads (the datasets of a scene): each load may use what the
// earlier ones left, checked from its header before its data is read, and what it keeps is counted
// after it. `name` says in errors what set the budget (e.g. "memory_budget_mb 4096").
class MemoryBudget {
 public:
  explicit MemoryBudget(std::size_t bytes, std::string name = "the memory budget");
  // loadVolume with options.memoryBudgetBytes set to what is left. A load over it throws
  // LoadError "<path>: needs N MiB to load, but earlier datasets hold M MiB of <name> (K MiB)".
  LoadedVolume load(const std::filesystem::path& path, LoadOptions options);
  // Counts bytes held outside load() (e.g. volumes made in memory); throws like load() when over.
  void add(const std::string& what, std::size_t bytes);
  std::size_t used() const { return used_; }
  std::size_t total() const { return total_; }

 private:
  std::size_t total_, used_ = 0;
  std::string name_;
};

// The formats loadVolume recognises, from the path alone (no file is read): "nifti", "nrrd",
// "inv3", "dicom" (directory, DICOMDIR or .dcm), "stack" (directory of PNG/TIFF), "dicomweb"
// (a dicomweb:// or dicomwebs:// URL; nothing is requested), or "" if unknown.
std::string guessFormat(const std::filesystem::path& path);

LoadedVolume loadVolume(const std::filesystem::path& path, const LoadOptions& options = {});

}  // namespace lensroom
