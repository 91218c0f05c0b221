#include "renderer/core/io/load.h"

#include <fmt/core.h>

#include <algorithm>
#include <cctype>
#include <cstring>
#include <limits>
#include <system_error>

#include "renderer/core/io/detail.h"
#include "renderer/core/io/dicomweb.h"
#include "renderer/core/transform_io.h"

namespace fs = std::filesystem;

namespace lensroom {
namespace io {

namespace {
constexpr double kMiB = 1024.0 * 1024.0;
}

void fail(const fs::path& path, const std::string& what) {
  throw LoadError(fmt::format("{}: {}", path.string(), what));
}

std::uintmax_t fileSizeOrFail(const fs::path& path) {
  std::error_code ec;
  const auto status = fs::status(path, ec);
  if (ec || !fs::exists(status)) fail(path, "no such file");
  if (!fs::is_regular_file(status)) fail(path, "not a regular file");
  const auto size = fs::file_size(path, ec);
  if (ec) fail(path, "cannot read its size: " + ec.message());
  return size;
}

std::size_t checkGrid(const fs::path& path, std::int64_t nx, std::int64_t ny, std::int64_t nz,
                      std::int64_t frames, const LoadOptions& options,
                      std::size_t rawBytesPerSample) {
  constexpr std::int64_t kMaxAxis = std::numeric_limits<int>::max();
  if (nx < 1 || ny < 1 || nz < 1 || frames < 1)
    fail(path, fmt::format("invalid dimensions {}x{}x{} ({} frames): every size must be >= 1", nx,
                           ny, nz, frames));
  if (nx > kMaxAxis || ny > kMaxAxis || nz > kMaxAxis)
    fail(path, fmt::format("dimensions {}x{}x{} are too large", nx, ny, nz));
  // Product in double first: int64 could overflow for lying headers.
  const double samples = static_cast<double>(nx) * static_cast<double>(ny) *
                         static_cast<double>(nz) * static_cast<double>(frames);
  const double floats = samples * sizeof(float);
  const double bytes = floats + samples * static_cast<double>(rawBytesPerSample);
  const double budget = static_cast<double>(options.memoryBudgetBytes);
  if (bytes > budget) {
    const std::string raw =
        rawBytesPerSample ? fmt::format(" + {:.1f} MiB of the file's samples while converting",
                                        samples * static_cast<double>(rawBytesPerSample) / kMiB)
                          : std::string();
    throw BudgetError(
        fmt::format("{}: {}x{}x{} voxels x {} frame(s) need {:.1f} MiB to load ({:.1f} MiB as "
                    "float{}), over the memory budget of {:.1f} MiB",
                    path.string(), nx, ny, nz, frames, bytes / kMiB, floats / kMiB, raw,
                    budget / kMiB),
        bytes >= 1.8e19 ? std::numeric_limits<std::size_t>::max() : static_cast<std::size_t>(bytes),
        options.memoryBudgetBytes);
  }
  return static_cast<std::size_t>(bytes);
}

void checkWorldFromVoxel(const fs::path& path, const glm::dmat4& m, const char* where) {
  for (int c = 0; c < 4; ++c)
    for (int r = 0; r < 4; ++r)
      if (!std::isfinite(m[c][r])) fail(path, fmt::format("{}: non-finite entry", where));
  const glm::dmat3 a(m);
  const double scale = glm::length(a[0]) * glm::length(a[1]) * glm::length(a[2]);
  if (!(scale > 0.0) || std::abs(glm::determinant(a)) <= 1e-9 * scale)
    fail(path,
         fmt::format("{}: singular (an axis has zero length or two axes are parallel)", where));
}

std::size_t bytesPerSample(VoxelType type) {
  switch (type) {
    case VoxelType::UInt8:
    case VoxelType::Int8:
      return 1;
    case VoxelType::UInt16:
    case VoxelType::Int16:
      return 2;
    case VoxelType::UInt32:
    case VoxelType::Int32:
    case VoxelType::Float32:
      return 4;
    case VoxelType::Float64:
      return 8;
  }
  return 0;
}

namespace {
template <class T>
void convertTyped(const void* src, std::size_t n, float* dst, bool scaled, double slope,
                  double inter) {
  const auto* bytes = static_cast<const unsigned char*>(src);
  if (reinterpret_cast<std::uintptr_t>(src) % alignof(T) == 0) {
    const T* s = static_cast<const T*>(src);
    if (scaled) {
      for (std::size_t i = 0; i < n; ++i)
        dst[i] = static_cast<float>(static_cast<double>(s[i]) * slope + inter);
    } else {
      for (std::size_t i = 0; i < n; ++i) dst[i] = static_cast<float>(s[i]);
    }
    return;
  }
  for (std::size_t i = 0; i < n; ++i) {
    T v;
    std::memcpy(&v, bytes + i * sizeof(T), sizeof(T));
    dst[i] =
        scaled ? static_cast<float>(static_cast<double>(v) * slope + inter) : static_cast<float>(v);
  }
}
}  // namespace

void convertSamples(VoxelType type, const void* src, std::size_t n, float* dst, bool scaled,
                    double slope, double inter) {
  switch (type) {
    case VoxelType::UInt8:
      return convertTyped<std::uint8_t>(src, n, dst, scaled, slope, inter);
    case VoxelType::Int8:
      return convertTyped<std::int8_t>(src, n, dst, scaled, slope, inter);
    case VoxelType::UInt16:
      return convertTyped<std::uint16_t>(src, n, dst, scaled, slope, inter);
    case VoxelType::Int16:
      return convertTyped<std::int16_t>(src, n, dst, scaled, slope, inter);
    case VoxelType::UInt32:
      return convertTyped<std::uint32_t>(src, n, dst, scaled, slope, inter);
    case VoxelType::Int32:
      return convertTyped<std::int32_t>(src, n, dst, scaled, slope, inter);
    case VoxelType::Float32:
      return convertTyped<float>(src, n, dst, scaled, slope, inter);
    case VoxelType::Float64:
      return convertTyped<double>(src, n, dst, scaled, slope, inter);
  }
}

}  // namespace io

namespace {
std::string lower(std::string s) {
  std::transform(s.begin(), s.end(), s.begin(),
                 [](unsigned char c) { return static_cast<char>(std::tolower(c)); });
  return s;
}

bool isStackImage(const fs::path& p) {
  const std::string ext = lower(p.extension().string());
  return ext == ".png" || ext == ".tif" || ext == ".tiff";
}

// A directory is a stack when its regular files are PNG/TIFF images and nothing else visible.
bool isStackDirectory(const fs::path& dir) {
  std::error_code ec;
  bool any = false;
  for (const auto& e : fs::directory_iterator(dir, ec)) {
    if (!e.is_regular_file(ec)) continue;
    const std::string name = e.path().filename().string();
    if (!name.empty() && name[0] == '.') continue;
    if (!isStackImage(e.path())) return false;
    any = true;
  }
  return any;
}
}  // namespace

std::string guessFormat(const fs::path& path) {
  if (isDicomwebUrl(path.string())) return "dicomweb";
  const std::string name = lower(path.filename().string());
  auto endsWith = [&](const char* suffix) {
    const std::size_t n = std::strlen(suffix);
    return name.size() >= n && name.compare(name.size() - n, n, suffix) == 0;
  };
  std::error_code ec;
  if (fs::is_directory(path, ec)) return isStackDirectory(path) ? "stack" : "dicom";
  if (endsWith(".nii") || endsWith(".nii.gz") || endsWith(".hdr") || endsWith(".hdr.gz"))
    return "nifti";
  if (endsWith(".nrrd") || endsWith(".nhdr")) return "nrrd";
  if (endsWith(".inv3")) return "inv3";
  if (name == "dicomdir" || endsWith(".dcm") || endsWith(".dicom") || endsWith(".ima"))
    return "dicom";
  return "";
}

LoadedVolume loadVolume(const fs::path& path, const LoadOptions& options) {
  std::error_code ec;
  std::string format = guessFormat(path);
  if (format != "dicomweb" && !fs::exists(path, ec)) io::fail(path, "no such file or directory");
  if (format.empty() && fs::is_regular_file(path, ec)) {
    // Extension-less files are common for DICOM (every slice of CT5N): look for the DICM magic.
    std::FILE* f = std::fopen(path.string().c_str(), "rb");
    char magic[132] = {};
    if (f) {
      const std::size_t n = std::fread(magic, 1, sizeof magic, f);
      std::fclose(f);
      if (n == sizeof magic && std::memcmp(magic + 128, "DICM", 4) == 0) format = "dicom";
    }
  }
  LoadedVolume out;
  if (format == "nifti")
    out = io::loadNifti(path, options);
  else if (format == "dicom")
    out = io::loadDicom(path, options);
  else if (format == "dicomweb")
    out = io::loadDicomweb(path.string(), options);
  else if (format == "nrrd")
    out = io::loadNrrd(path, options);
  else if (format == "stack")
    out = io::loadStack(path, options);
  else if (format == "inv3")
    out = io::loadInv3(path, options);
  else
    io::fail(path,
             "unknown format (expected .nii, .nii.gz, .nrrd, .nhdr, .inv3, a DICOM file, "
             "directory or DICOMDIR, a directory of PNG/TIFF images, or a dicomweb:// URL)");
  out.format = format;
  for (const Volume& v : out.frames)
    io::checkWorldFromVoxel(path, v.worldFromVoxel, "worldFromVoxel");
  if (!options.registrationFile.empty()) {
    glm::dmat4 referenceFromMoving;
    try {
      referenceFromMoving = loadTransform(options.registrationFile);
    } catch (const TransformError& e) {
      throw LoadError(e.what());
    }
    for (Volume& v : out.frames) v.worldFromVoxel = referenceFromMoving * v.worldFromVoxel;
    out.registration = referenceFromMoving;
    out.notes.push_back("registration applied from " + options.registrationFile.string());
  }
  return out;
}

std::size_t heldBytes(const Volume& v) {
  return sizeof(Volume) + v.voxels.capacity() * sizeof(float);
}

std::size_t LoadedVolume::bytes() const {
  std::size_t n = 0;
  for (const Volume& v : frames) n += heldBytes(v);
  return n;
}

MemoryBudget::MemoryBudget(std::size_t bytes, std::string name)
    : total_(bytes), name_(std::move(name)) {}

namespace {
std::string mib(std::size_t bytes) {
  return fmt::format("{:.1f} MiB", static_cast<double>(bytes) / (1024.0 * 1024.0));
}
}  // namespace

LoadedVolume MemoryBudget::load(const fs::path& path, LoadOptions options) {
  const std::size_t left = total_ - used_;
  options.memoryBudgetBytes = std::min(options.memoryBudgetBytes, left);
  LoadedVolume out;
  try {
    out = loadVolume(path, options);
  } catch (const BudgetError& e) {
    throw LoadError(
        fmt::format("{}: needs {} to load, but earlier datasets hold {} of {} ({}); "
                    "refused before its data was read",
                    path.string(), mib(e.needed), mib(used_), name_, mib(total_)));
  }
  add(path.string(), out.bytes());
  return out;
}

void MemoryBudget::add(const std::string& what, std::size_t bytes) {
  if (bytes > total_ - used_)
    throw LoadError(fmt::format("{}: holds {}, but earlier datasets hold {} of {} ({})", what,
                                mib(bytes), mib(used_), name_, mib(total_)));
  used_ += bytes;
}

}  // namespace lensroom
