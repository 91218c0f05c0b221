// InVesalius projects (.inv3): a gzip'd tar holding main.plist (an XML property list that names
// the volume file, its numpy dtype, its shape in z, y, x order and the spacing in x, y, z) and that
// raw volume (matrix.dat, C order, little-endian as numpy writes it on x86). Read with libarchive.
#include <archive.h>
#include <archive_entry.h>
#include <fmt/core.h>

#include <algorithm>
#include <cctype>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <memory>
#include <optional>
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
    if (stop == s.c_str())
      fail(path, fmt::format("main.plist: {} entry '{}' is not a number", what, s));
    out.push_back(v);
  }
  return out;
}

// What main.plist says about matrix.dat, checked before a byte of it is allocated.
struct MatrixPlan {
  VoxelType type = VoxelType::UInt8;
  std::string dtype;
  std::int64_t nx = 0, ny = 0, nz = 0;
  std::size_t count = 0, bytes = 0, peak = 0;
  glm::dvec3 spacing{1.0};
};

MatrixPlan planFromPlist(const fs::path& path, const std::string& plist,
                         const LoadOptions& options) {
  const std::string matrixDict = plistValue(plist, "matrix", "dict");
  if (matrixDict.empty()) fail(path, "main.plist has no matrix entry");
  MatrixPlan m;
  m.dtype = plistValue(matrixDict, "dtype", "string");
  const std::string fileName = plistValue(matrixDict, "filename", "string");
  const auto shape = plistNumbers(plistValue(matrixDict, "shape", "array"), path, "shape");
  const auto spacing = plistNumbers(plistValue(plist, "spacing", "array"), path, "spacing");
  if (fileName != "matrix.dat")
    fail(path, fmt::format("main.plist names volume file '{}'; matrix.dat expected", fileName));
  if (shape.size() != 3)
    fail(path, fmt::format("matrix shape has {} entries, 3 expected", shape.size()));
  if (spacing.size() != 3)
    fail(path, fmt::format("spacing has {} entries, 3 expected", spacing.size()));
  for (int d = 0; d < 3; ++d)
    if (!(spacing[static_cast<std::size_t>(d)] > 0.0) ||
        !std::isfinite(spacing[static_cast<std::size_t>(d)]))
      fail(path, fmt::format("spacing[{}] is {}: must be a positive finite length", d,
                             spacing[static_cast<std::size_t>(d)]));
  for (double n : shape)
    if (!(n >= 1.0 && n <= 2147483647.0) || n != std::floor(n))
      fail(path, fmt::format("matrix shape entry {} is not a positive whole number", n));
  if (m.dtype == "uint8")
    m.type = VoxelType::UInt8;
  else if (m.dtype == "int8")
    m.type = VoxelType::Int8;
  else if (m.dtype == "int16")
    m.type = VoxelType::Int16;
  else if (m.dtype == "uint16")
    m.type = VoxelType::UInt16;
  else if (m.dtype == "int32")
    m.type = VoxelType::Int32;
  else if (m.dtype == "float32")
    m.type = VoxelType::Float32;
  else if (m.dtype == "float64")
    m.type = VoxelType::Float64;
  else
    fail(path, "unsupported matrix dtype '" + m.dtype + "'");
  m.nz = static_cast<std::int64_t>(shape[0]);
  m.ny = static_cast<std::int64_t>(shape[1]);
  m.nx = static_cast<std::int64_t>(shape[2]);
  m.peak = checkGrid(path, m.nx, m.ny, m.nz, 1, options);
  m.count = static_cast<std::size_t>(m.nx) * static_cast<std::size_t>(m.ny) *
            static_cast<std::size_t>(m.nz);
  m.bytes = m.count * bytesPerSample(m.type);
  m.spacing = {spacing[0], spacing[1], spacing[2]};
  return m;
}

// Only gzip (in-process zlib) and the tar format: libarchive's other filters include ones that
// run external programs, and nothing else is an InVesalius project.
std::unique_ptr<archive, ArchiveDeleter> openProject(const fs::path& path) {
  std::unique_ptr<archive, ArchiveDeleter> a(archive_read_new());
  archive_read_support_filter_gzip(a.get());
  archive_read_support_format_tar(a.get());
  if (archive_read_open_filename(a.get(), path.string().c_str(), 1 << 16) != ARCHIVE_OK)
    fail(path, fmt::format("not a readable InVesalius project (a gzip-compressed tar): {}",
                           archive_error_string(a.get()) ? archive_error_string(a.get()) : "?"));
  return a;
}

std::string archiveError(archive* a) {
  return archive_error_string(a) ? archive_error_string(a) : "?";
}

// matrix.dat straight into float samples, 1 MiB at a time: its claimed size must be what the
// plist's shape needs, so a lying tar header cannot choose the allocation.
Volume readMatrix(const fs::path& path, archive* a, archive_entry* entry, const MatrixPlan& m) {
  const la_int64_t claimed = archive_entry_size_is_set(entry) ? archive_entry_size(entry) : -1;
  if (claimed < 0 || static_cast<std::uint64_t>(claimed) != m.bytes)
    fail(path,
         fmt::format("matrix.dat claims {} bytes but main.plist's shape {}x{}x{} of {} needs {}",
                     claimed, m.nz, m.ny, m.nx, m.dtype, m.bytes));
  Volume v;
  v.dims = glm::ivec3(static_cast<int>(m.nx), static_cast<int>(m.ny), static_cast<int>(m.nz));
  v.storedType = m.type;
  v.voxels.resize(m.count);
  const std::size_t sample = bytesPerSample(m.type);
  std::vector<char> chunk(std::size_t{1} << 20);  // a multiple of every sample size
  std::size_t done = 0;                           // bytes converted
  while (done < m.bytes) {
    const std::size_t want = std::min(chunk.size(), m.bytes - done);
    std::size_t got = 0;
    while (got < want) {
      const la_ssize_t n = archive_read_data(a, chunk.data() + got, want - got);
      if (n < 0) fail(path, "matrix.dat: " + archiveError(a));
      if (n == 0) break;
      got += static_cast<std::size_t>(n);
    }
    if (got != want)
      fail(path, fmt::format("matrix.dat is truncated: {} of {} bytes", done + got, m.bytes));
    convertSamples(m.type, chunk.data(), want / sample, v.voxels.data() + done / sample, false, 1.0,
                   0.0);
    done += want;
  }
  v.updateRange();
  return v;
}
}  // namespace

LoadedVolume loadInv3(const fs::path& path, const LoadOptions& options) {
  fileSizeOrFail(path);
  {
    // A clear refusal for the other compressions (xz, bzip2, zstd...), which openProject cannot
    // read.
    std::FILE* f = std::fopen(path.string().c_str(), "rb");
    unsigned char head[512] = {};
    const std::size_t n = f ? std::fread(head, 1, sizeof head, f) : 0;
    if (f) std::fclose(f);
    const bool gzip = n >= 2 && head[0] == 0x1f && head[1] == 0x8b;
    const bool tar = n >= 262 && std::memcmp(head + 257, "ustar", 5) == 0;
    if (!gzip && !tar)
      fail(path, fmt::format("not a gzip-compressed tar (starts with {:02x} {:02x} {:02x} {:02x}): "
                             "InVesalius projects are .tar.gz, and no other compression is read",
                             head[0], head[1], head[2], head[3]));
  }
  std::optional<MatrixPlan> plan;
  std::optional<Volume> volume;
  std::string plist;
  bool matrixSeen = false;
  // Usually main.plist comes first and one pass does; a matrix.dat before it is skipped (nothing
  // allocated) and read in a second pass once its shape is known.
  for (int pass = 0; pass < 2 && !volume; ++pass) {
    if (pass == 1 && !matrixSeen) break;
    auto a = openProject(path);
    archive_entry* entry = nullptr;
    int r;
    while ((r = archive_read_next_header(a.get(), &entry)) == ARCHIVE_OK) {
      const char* name = archive_entry_pathname(entry);
      const std::string base = baseName(name ? name : "");
      if (base == "main.plist" && pass == 0) {
        const la_int64_t size = archive_entry_size(entry);
        if (size < 0 || size > (1 << 20)) fail(path, "main.plist is missing a size or over 1 MiB");
        std::string text(static_cast<std::size_t>(size), '\0');
        std::size_t got = 0;
        while (got < text.size()) {
          const la_ssize_t n = archive_read_data(a.get(), text.data() + got, text.size() - got);
          if (n < 0) fail(path, "main.plist: " + archiveError(a.get()));
          if (n == 0) break;
          got += static_cast<std::size_t>(n);
        }
        if (got != text.size())
          fail(path, fmt::format("main.plist is truncated: {} of {} bytes", got, text.size()));
        plist = std::move(text);
        plan = planFromPlist(path, plist, options);
      } else if (base == "matrix.dat") {
        matrixSeen = true;
        if (plan) {
          volume = readMatrix(path, a.get(), entry, *plan);
          if (pass == 1) break;
        }
      }
      // Anything else (masks, surfaces, measurements) is skipped by the next header read.
    }
    if (!volume || pass == 0) {
      if (r != ARCHIVE_EOF && r != ARCHIVE_OK)
        fail(path, "corrupt archive: " + archiveError(a.get()));
    }
  }
  if (plist.empty()) fail(path, "no main.plist in the project");
  if (!matrixSeen) fail(path, "no matrix.dat in the project");
  if (!volume) fail(path, "matrix.dat could not be read");

  Volume v = std::move(*volume);
  // InVesalius keeps no patient position: the grid is centred on the world origin, with i towards
  // the left and j, k towards anterior, superior (LAS), as in the shared converted CT.
  const glm::dvec3 s = plan->spacing;
  v.worldFromVoxel = glm::dmat4(1.0);
  v.worldFromVoxel[0][0] = -s.x;
  v.worldFromVoxel[1][1] = s.y;
  v.worldFromVoxel[2][2] = s.z;
  const glm::dvec3 half = glm::dvec3(v.dims - 1) * 0.5;
  v.worldFromVoxel[3] = glm::dvec4(half.x * s.x, -half.y * s.y, -half.z * s.z, 1.0);
  LoadedVolume out;
  out.frames.push_back(std::move(v));
  out.peakBytes = plan->peak;
  out.notes.push_back(
      fmt::format("InVesalius project, modality {}: no patient position stored, "
                  "grid centred on the origin (LAS)",
                  plistValue(plist, "modality", "string")));
  return out;
}

}  // namespace lensroom::io
