// InVesalius projects (.inv3): a gzip'd tar holding main.plist (an XML property list that names
// the volume file, its numpy dtype, its shape in z, y, x order and the spacing in x, y, z) and that
// raw volume (matrix.dat, C order, little-endian as numpy writes it on x86). Read with libarchive.
#include <archive.h>
#include <archive_entry.h>
#include <fmt/core.h>

#include <memory>
#include <cctype>
#include <cstdlib>
#include <string>
#include <vector>

#include "renderer/core/io/detail.h"

namespace fs = std::filesystem;

namespace lensroom::io {

namespace {
struct ArchiveDeleter {
  void operator()(archive* a) const { archive_read_free(a); }
};

std::string baseName(const std::string& entry) {
  const auto slash = entry.find_last_of('/');
  return slash == std::string::npos ? entry : entry.substr(slash + 1);
}

// The text between <tag> and </tag> right after "<key>name</key>" inside `xml`, or "". The
// values read here (strings, flat arrays, the matrix dict) hold no nested element of their tag.
std::string plistValue(const std::string& xml, const std::string& key, const std::string& tag) {
  const std::string keyText = "<key>" + key + "</key>";
  const std::size_t k = xml.find(keyText);
  if (k == std::string::npos) return {};
  std::size_t at = k + keyText.size();
  while (at < xml.size() && std::isspace(static_cast<unsigned char>(xml[at]))) ++at;
  const std::string open = "<" + tag + ">", close = "</" + tag + ">";
  if (xml.compare(at, open.size(), open) != 0) return {};
  at += open.size();
  const std::size_t end = xml.find(close, at);
  return end == std::string::npos ? std::string() : xml.substr(at, end - at);
}

std::vector<double> plistNumbers(const std::string& body, const fs::path& path, const char* what) {
  std::vector<double> out;
  std::size_t at = 0;
  while ((at = body.find('<', at)) != std::string::npos) {
    const std::size_t close = body.find('>', at);
    if (close == std::string::npos) break;
    const std::string tag = body.substr(at + 1, close - at - 1);
    at = close + 1;
    if (tag != "integer" && tag != "real") continue;
    const std::size_t end = body.find('<', at);
    const std::string s = body.substr(at, end == std::string::npos ? std::string::npos : end - at);
    char* stop = nullptr;
    const double v = std::strtod(s.c_str(), &stop);
    if (stop == s.c_str()) fail(path, fmt::format("main.plist: {} entry '{}' is not a number", what, s));
    out.push_back(v);
  }
  return out;
}
}  // namespace

LoadedVolume loadInv3(const fs::path& path, const LoadOptions& options) {
  fileSizeOrFail(path);
  std::unique_ptr<archive, ArchiveDeleter> a(archive_read_new());
  archive_read_support_filter_all(a.get());
  archive_read_support_format_tar(a.get());
  if (archive_read_open_filename(a.get(), path.string().c_str(), 1 << 16) != ARCHIVE_OK)
    fail(path, fmt::format("not a readable InVesalius project (tar.gz): {}",
                           archive_error_string(a.get()) ? archive_error_string(a.get()) : "?"));
  std::string plist;
  std::vector<char> matrix;
  std::string matrixEntry;
  archive_entry* entry = nullptr;
  int r;
  while ((r = archive_read_next_header(a.get(), &entry)) == ARCHIVE_OK) {
    const char* name = archive_entry_pathname(entry);
    const std::string base = baseName(name ? name : "");
    const la_int64_t size = archive_entry_size(entry);
    std::vector<char>* sink = nullptr;
    std::vector<char> text;
    if (base == "main.plist") {
      if (size < 0 || size > (1 << 20)) fail(path, "main.plist is missing a size or over 1 MiB");
      sink = &text;
    } else if (base == "matrix.dat") {
      if (size < 0 || static_cast<double>(size) > static_cast<double>(options.memoryBudgetBytes))
        fail(path, fmt::format("matrix.dat of {} bytes exceeds the memory budget", size));
      sink = &matrix;
      matrixEntry = name;
    } else {
      continue;  // masks, surfaces, measurements
    }
    sink->resize(static_cast<std::size_t>(size));
    std::size_t got = 0;
    while (got < sink->size()) {
      const la_ssize_t n = archive_read_data(a.get(), sink->data() + got, sink->size() - got);
      if (n < 0) fail(path, fmt::format("{}: {}", base, archive_error_string(a.get())));
      if (n == 0) break;
      got += static_cast<std::size_t>(n);
    }
    if (got != sink->size())
      fail(path, fmt::format("{} is truncated: {} of {} bytes", base, got, sink->size()));
    if (sink == &text) plist.assign(text.begin(), text.end());
  }
  if (r != ARCHIVE_EOF)
    fail(path, fmt::format("corrupt archive: {}",
                           archive_error_string(a.get()) ? archive_error_string(a.get()) : "?"));
  if (plist.empty()) fail(path, "no main.plist in the project");

  const std::string matrixDict = plistValue(plist, "matrix", "dict");
  if (matrixDict.empty()) fail(path, "main.plist has no matrix entry");
  const std::string dtype = plistValue(matrixDict, "dtype", "string");
  const std::string fileName = plistValue(matrixDict, "filename", "string");
  const auto shape = plistNumbers(plistValue(matrixDict, "shape", "array"), path, "shape");
  const auto spacing = plistNumbers(plistValue(plist, "spacing", "array"), path, "spacing");
  if (fileName != "matrix.dat")
    fail(path, fmt::format("main.plist names volume file '{}'; matrix.dat expected", fileName));
  if (matrix.empty() && matrixEntry.empty()) fail(path, "no matrix.dat in the project");
  if (shape.size() != 3) fail(path, fmt::format("matrix shape has {} entries, 3 expected", shape.size()));
  if (spacing.size() != 3) fail(path, fmt::format("spacing has {} entries, 3 expected", spacing.size()));
  for (int d = 0; d < 3; ++d)
    if (!(spacing[static_cast<std::size_t>(d)] > 0.0) || !std::isfinite(spacing[static_cast<std::size_t>(d)]))
      fail(path, fmt::format("spacing[{}] is {}: must be a positive finite length", d, spacing[static_cast<std::size_t>(d)]));
  VoxelType type;
  if (dtype == "uint8") type = VoxelType::UInt8;
  else if (dtype == "int8") type = VoxelType::Int8;
  else if (dtype == "int16") type = VoxelType::Int16;
  else if (dtype == "uint16") type = VoxelType::UInt16;
  else if (dtype == "int32") type = VoxelType::Int32;
  else if (dtype == "float32") type = VoxelType::Float32;
  else if (dtype == "float64") type = VoxelType::Float64;
  else fail(path, "unsupported matrix dtype '" + dtype + "'");

  const auto nz = static_cast<std::int64_t>(shape[0]), ny = static_cast<std::int64_t>(shape[1]),
             nx = static_cast<std::int64_t>(shape[2]);
  checkGrid(path, nx, ny, nz, 1, options);
  const std::size_t count = static_cast<std::size_t>(nx) * static_cast<std::size_t>(ny) *
                            static_cast<std::size_t>(nz);
  if (matrix.size() != count * bytesPerSample(type))
    fail(path, fmt::format("matrix.dat holds {} bytes; shape {}x{}x{} of {} needs {}", matrix.size(),
                           nz, ny, nx, dtype, count * bytesPerSample(type)));

  Volume v;
  v.dims = glm::ivec3(static_cast<int>(nx), static_cast<int>(ny), static_cast<int>(nz));
  v.storedType = type;
  v.voxels.resize(count);
  convertSamples(type, matrix.data(), count, v.voxels.data(), false, 1.0, 0.0);
  v.updateRange();
  // InVesalius keeps no patient position: the grid is centred on the world origin, with i towards
  // the left and j, k towards anterior, superior (LAS), as in the shared converted CT.
  const glm::dvec3 s(spacing[0], spacing[1], spacing[2]);
  v.worldFromVoxel = glm::dmat4(1.0);
  v.worldFromVoxel[0][0] = -s.x;
  v.worldFromVoxel[1][1] = s.y;
  v.worldFromVoxel[2][2] = s.z;
  const glm::dvec3 half = glm::dvec3(v.dims - 1) * 0.5;
  v.worldFromVoxel[3] = glm::dvec4(half.x * s.x, -half.y * s.y, -half.z * s.z, 1.0);
  LoadedVolume out;
  out.frames.push_back(std::move(v));
  out.notes.push_back(fmt::format("InVesalius project, modality {}: no patient position stored, "
                                  "grid centred on the origin (LAS)",
                                  plistValue(plist, "modality", "string")));
  return out;
}

}  // namespace lensroom::io
