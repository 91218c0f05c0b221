// NRRD (.nrrd, or a .nhdr header with detached data) through teem's nrrd library, which handles the
// encodings (raw, gzip, bzip2, ascii) and byte order. World space from "space directions" and
// "space origin", converted to RAS from the named space; without them, diag(spacings).
#include <fmt/core.h>

#include <cstdlib>
#include <fstream>
#include <memory>
#include <mutex>
#include <string>

#include <teem/nrrd.h>

#include "renderer/core/io/detail.h"

namespace fs = std::filesystem;

namespace lensroom::io {

namespace {
struct NrrdDeleter {
  void operator()(Nrrd* n) const { nrrdNuke(n); }
};
struct IoDeleter {
  void operator()(NrrdIoState* n) const { nrrdIoStateNix(n); }
};

std::string biffMessage() {
  char* err = biffGetDone(NRRD);
  std::string msg = err ? err : "unknown error";
  std::free(err);
  // teem's trace lists the call chain, outermost first; the innermost line says what is wrong.
  while (!msg.empty() && (msg.back() == '\n' || msg.back() == ' ')) msg.pop_back();
  const auto nl = msg.find_last_of('\n');
  return nl == std::string::npos ? msg : msg.substr(nl + 1);
}

bool voxelTypeFor(int type, VoxelType& out) {
  switch (type) {
    case nrrdTypeUChar:
      out = VoxelType::UInt8;
      return true;
    case nrrdTypeChar:
      out = VoxelType::Int8;
      return true;
    case nrrdTypeUShort:
      out = VoxelType::UInt16;
      return true;
    case nrrdTypeShort:
      out = VoxelType::Int16;
      return true;
    case nrrdTypeUInt:
      out = VoxelType::UInt32;
      return true;
    case nrrdTypeInt:
      out = VoxelType::Int32;
      return true;
    case nrrdTypeFloat:
      out = VoxelType::Float32;
      return true;
    case nrrdTypeDouble:
      out = VoxelType::Float64;
      return true;
    default:
      return false;
  }
}
// teem copies header lines into fixed-size buffers on the stack: a crafted long line overflows
// one (found by the nrrd fuzz target). Every header line, up to the blank line that ends the
// header (or the whole of a detached .nhdr), must be short before teem sees the file.
constexpr std::size_t kMaxNrrdHeaderLine = 512;
void checkHeaderLines(const fs::path& path) {
  std::ifstream in(path, std::ios::binary);
  std::string line;
  int n = 0;
  while (std::getline(in, line)) {
    ++n;
    // teem also reads plain text tables, PNM, VTK and PNG through nrrdLoad (its text reader leaks
    // on malformed input, found by the nrrd fuzz target): only a NRRD header may reach it.
    // The magic line holds the magic only (teem leaks on "NRRD0004" followed by more).
    if (n == 1) {
      if (!line.empty() && line.back() == '\r') line.pop_back();
      if (line.size() != 8 || line.compare(0, 7, "NRRD000") != 0 || line[7] < '1' || line[7] > '5')
        fail(path, "not a NRRD file: the first line must be the magic NRRD0001 to NRRD0005 alone");
      continue;
    }
    if (line.size() > kMaxNrrdHeaderLine) {
      fail(path, fmt::format("NRRD header line {} has {} characters (at most {})", n, line.size(),
                             kMaxNrrdHeaderLine));
    }
    if (line.empty() || line == "\r") return;  // the data follow
    if (n > 4096) fail(path, "NRRD header of more than 4096 lines");
  }
  if (n == 0) fail(path, "not a NRRD file: empty");
}

}  // namespace

// teem leaks memory in its header field parsers on malformed headers (the nrrd fuzz target finds
// a new one every few minutes) and has overflowed a stack buffer on a long line: the load runs in
// a child process, where neither can reach the server.
LoadedVolume loadNrrd(const fs::path& path, const LoadOptions& options) {
  fileSizeOrFail(path);
  checkHeaderLines(path);
  return loadInChildProcess(path, "NRRD reader (teem)", options.memoryBudgetBytes,
                            [&] { return loadNrrdInProcess(path, options); });
}

LoadedVolume loadNrrdInProcess(const fs::path& path, const LoadOptions& options) {
  fileSizeOrFail(path);
  checkHeaderLines(path);
  // teem's biff error stack is global: one load at a time.
  static std::mutex teemLock;
  std::lock_guard<std::mutex> lock(teemLock);

  // Header first: the budget is checked before teem allocates the data.
  std::unique_ptr<Nrrd, NrrdDeleter> header(nrrdNew());
  std::unique_ptr<NrrdIoState, IoDeleter> nio(nrrdIoStateNew());
  nrrdIoStateSet(nio.get(), nrrdIoStateSkipData, AIR_TRUE);
  if (nrrdLoad(header.get(), path.string().c_str(), nio.get()))
    fail(path, "not a readable NRRD header: " + biffMessage());
  const Nrrd* h = header.get();
  VoxelType type;
  if (!voxelTypeFor(h->type, type))
    fail(path, fmt::format("unsupported NRRD type {}", airEnumStr(nrrdType, h->type)));
  if (h->dim != 3)
    fail(path, fmt::format("{}-dimensional NRRD: a scalar 3D volume is expected", h->dim));
  const std::int64_t n[3] = {static_cast<std::int64_t>(h->axis[0].size),
                             static_cast<std::int64_t>(h->axis[1].size),
                             static_cast<std::int64_t>(h->axis[2].size)};
  // teem holds the file's samples while they are converted to float.
  const std::size_t peak = checkGrid(path, n[0], n[1], n[2], 1, options, nrrdTypeSize[h->type]);

  glm::dmat4 worldFromVoxel(1.0);
  std::string space;
  if (h->spaceDim > 0) {
    if (h->spaceDim != 3) fail(path, fmt::format("space dimension {} (3 expected)", h->spaceDim));
    for (int a = 0; a < 3; ++a) {
      const double* d = h->axis[a].spaceDirection;
      worldFromVoxel[a] = glm::dvec4(d[0], d[1], d[2], 0.0);
      if (!std::isfinite(d[0]) || !std::isfinite(d[1]) || !std::isfinite(d[2]))
        fail(path, fmt::format("axis {} has no valid space direction", a));
    }
    const double* o = h->spaceOrigin;
    const bool hasOrigin = std::isfinite(o[0]) && std::isfinite(o[1]) && std::isfinite(o[2]);
    worldFromVoxel[3] = hasOrigin ? glm::dvec4(o[0], o[1], o[2], 1.0) : glm::dvec4(0, 0, 0, 1);
    glm::dmat4 rasFromSpace(1.0);
    switch (h->space) {
      case nrrdSpaceRightAnteriorSuperior:
        space = "RAS";
        break;
      case nrrdSpaceLeftAnteriorSuperior:
        space = "LAS";
        rasFromSpace[0][0] = -1;
        break;
      case nrrdSpaceLeftPosteriorSuperior:
      case nrrdSpaceScannerXYZ:
        space = "LPS";
        rasFromSpace[0][0] = -1;
        rasFromSpace[1][1] = -1;
        break;
      default:
        space = "unnamed space (taken as RAS)";
        break;
    }
    worldFromVoxel = rasFromSpace * worldFromVoxel;
    space = "space directions in " + space + (hasOrigin ? "" : ", no origin (0 assumed)");
  } else {
    for (int a = 0; a < 3; ++a) {
      const double s = h->axis[a].spacing;
      if (std::isnan(s)) {
        worldFromVoxel[a][a] = 1.0;
        space = "no space directions or spacings: 1 mm assumed";
        continue;
      }
      if (!(s > 0.0) || !std::isfinite(s))
        fail(path, fmt::format("axis {} spacing is {}: must be a positive finite length", a, s));
      worldFromVoxel[a][a] = s;
    }
    if (space.empty()) space = "spacings only (no orientation: axes taken as RAS)";
  }
  checkWorldFromVoxel(path, worldFromVoxel, "space directions");

  std::unique_ptr<Nrrd, NrrdDeleter> full(nrrdNew());
  if (nrrdLoad(full.get(), path.string().c_str(), nullptr))
    fail(path, "NRRD data could not be read: " + biffMessage());
  if (full->type != h->type || full->dim != 3 || full->axis[0].size != h->axis[0].size ||
      full->axis[1].size != h->axis[1].size || full->axis[2].size != h->axis[2].size || !full->data)
    fail(path, "NRRD changed between header and data read");

  Volume v;
  v.dims = glm::ivec3(static_cast<int>(n[0]), static_cast<int>(n[1]), static_cast<int>(n[2]));
  v.worldFromVoxel = worldFromVoxel;
  v.storedType = type;
  v.voxels.resize(v.voxelCount());
  convertSamples(type, full->data, v.voxels.size(), v.voxels.data(), false, 1.0, 0.0);
  v.updateRange();
  LoadedVolume out;
  out.frames.push_back(std::move(v));
  out.peakBytes = peak;
  out.notes.push_back("NRRD, world from " + space);
  return out;
}

}  // namespace lensroom::io
