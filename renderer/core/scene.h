#pragma once
// The scene model: datasets, transfer functions, lights, users (lens, camera, regions, time
// state) and the session's sculpt region. Plain data; copying a Scene is cheap because volumes
// are shared, immutable (shared_ptr<const Volume>).
#include <map>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "renderer/core/camera.h"
#include "renderer/core/label_table.h"
#include "renderer/core/lens.h"
#include "renderer/core/regions.h"
#include "renderer/core/study_info.h"
#include "renderer/core/time.h"
#include "renderer/core/transfer_function.h"
#include "renderer/core/volume.h"

namespace lensroom {

// A dataset: one volume, or a time series (4D) that plays on the session clock.
// Frame shown at time t: floor((t - startUs) * frameRateHz / 1e6), wrapped modulo the frame
// count when `loop`, else clamped to [0, n-1]; t before startUs shows frame 0.
struct Dataset {
  std::string id;
  std::string path;     // as written in the scene file (for saving); or
  std::string phantom;  // a phantom generated in memory (renderer/core/phantoms.h)
  int phantomSize = 0;  // 0: the phantom's default grid
  int frame = 0;        // file option: which frame of a 4D file (without allFrames)
  std::vector<std::shared_ptr<const Volume>> frames;
  glm::dmat4 registration{1.0};  // applied after the file's worldFromVoxel (world <- file world)
  std::string registrationFile;  // as written in the scene file, when `registration` came from one
  double frameRateHz = 1.0;
  TimeUs startUs = 0;
  bool loop = true;
  bool allFrames = false;  // file option: load every frame of a 4D file
  StudyInfo study;         // from the file (DICOM); not part of the scene document
  // File options: the DICOM series by SeriesInstanceUID or by its index in the listing; the voxel
  // spacing (mm) of an image stack, which carries none.
  std::string seriesUid;
  std::optional<int> seriesIndex;
  std::optional<glm::dvec3> spacing;
  // Label names and colours (labelAt, the labels TF preset); null when there is none. From the
  // scene's `labels` files (labelFiles, as written; labelsGiven even when the list is empty), else
  // from the file itself (the loader's), else from files found beside the volume.
  std::shared_ptr<const LabelTable> labels;
  std::vector<std::string> labelFiles;
  bool labelsGiven = false;
  // What the load decided (the loader's notes, label files found beside the volume); not saved.
  std::vector<std::string> notes;

  int frameIndexAt(TimeUs t) const;
  const Volume& frameAt(TimeUs t) const;
  glm::dmat4 worldFromVoxel(TimeUs t) const { return registration * frameAt(t).worldFromVoxel; }
};

// The label of a dataset at a world point (mm, RAS) at session time t: the id of the nearest voxel
// (ties round half up, as the labels TF samples) and its name from the dataset's label table (""
// when the table names none, or there is no table). Nothing outside the grid, for id 0 (the
// background), for negative, non-finite or non-integer-range samples.
struct LabelHit {
  int id = 0;
  std::string name;
  bool operator==(const LabelHit&) const = default;
};
std::optional<LabelHit> labelAt(const Dataset& d, const glm::dvec3& world, TimeUs t);

// Phong lighting; directions in VIEW space pointing towards the light (default: a headlight).
struct Light {
  glm::dvec3 directionView{0.0, 0.0, 1.0};
  glm::dvec3 colour{1.0};
  bool operator==(const Light&) const = default;
};
struct Lighting {
  double ambient = 0.3;
  double diffuse = 0.7;
  double specular = 0.2;
  double shininess = 16.0;
  std::vector<Light> lights{Light{}};
  bool operator==(const Lighting&) const = default;
};

struct Viewport {
  int width = 256;
  int height = 256;
  bool operator==(const Viewport&) const = default;
};

struct User {
  std::string id = "main";
  std::string role = "radiologist";
  Lens lens;
  Camera camera;
  Viewport viewport;
  RegionSet regions;
  SliceHistory sliceHistory;
  LensHistory lensHistory;
  // Other users whose lenses this view shows, each with its owner's focus assignment (the
  // bird's-eye view of a meeting room shows every lens this way). Order = precedence where they
  // overlap (the first listed wins); all of them rank below this user's own lens and above its
  // sculpt, trace and context. A listed user whose lens is disabled shows nothing.
  std::vector<std::string> showsLensesOf;
};

struct SculptState {
  std::vector<Solid> saved;  // the sculpt region = union of these
  SculptMethod method = SculptMethod::Exact;
};

struct Scene {
  std::vector<Dataset> datasets;
  std::map<std::string, TransferFunction> transferFunctions;
  std::vector<User> users;  // at least one
  SculptState sculpt;
  Lighting lighting;
  glm::dvec3 background{0.0};
  double opacityReferenceMm = 1.0;  // TF opacities are per slab of this thickness
  TimeUs nowUs = 0;                 // the session clock reading this scene describes
  std::string presetName;           // the preset it was built from (informational)

  const Dataset* findDataset(const std::string& id) const;
  const TransferFunction* findTransferFunction(const std::string& id) const;
  const User* findUser(const std::string& id) const;
  User* findUser(const std::string& id);
  // The smallest voxel spacing (mm) over every frame of every dataset: the unit of the step.
  double finestSpacingMm() const;
  // Checks references (datasets, TFs, users) and returns "" or the first problem found.
  std::string validate() const;
};

// The region geometry a user sees at time t: focus = the lens solid when the lens is enabled (the
// region exists even when its mode is hidden: that is how carving works), lenses = the shown
// lenses (shownLensesAt), trace = the lens history's poses with the lens's shape and size (none
// when the history is disabled), sculpt = the session's saved solids.
RegionGeometry regionGeometryAt(const Scene& s, const User& u, TimeUs t);

// Another user's lens as a view shows it: the owner's lens solid (also the frame of its slice and
// sub-volume planes) and the owner's focus assignment at time t with the owner's slice history
// applied, rendered exactly as that owner's focus region would be.
struct ShownLens {
  std::string owner;
  Solid solid;
  Assignment assignment;
};
// The lenses `u` shows at time t (User::showsLensesOf, in its order), skipping disabled lenses.
// Throws std::invalid_argument for a listed user that is not in the scene (Scene::validate()
// reports it first).
std::vector<ShownLens> shownLensesAt(const Scene& s, const User& u, TimeUs t);

// The user's assignments with the slice history applied at time t (sliceDepth and sub-volume
// planes of every assignment with subvolumeFromHistory, when the history has entries).
RegionSet resolvedRegionsAt(const User& u, TimeUs t);

}  // namespace lensroom
