// NIfTI-1 and NIfTI-2 (.nii, .nii.gz, .hdr/.img) through libnifti2, which reads both versions and
// either byte order. World space per the NIfTI rules: sform when sform_code > 0, else qform when
// qform_code > 0, else the ANALYZE fallback diag(pixdim) (all RAS+ mm; voxel indices are centres).
#include <fmt/core.h>

#include <algorithm>
#include <cstdlib>
#include <cstring>
#include <memory>
#include <mutex>
#include <vector>

#include <nifti2_io.h>
#include <zlib.h>

#include "renderer/core/io/detail.h"

namespace fs = std::filesystem;

namespace lensroom::io {

namespace {
struct NiftiDeleter {
  void operator()(nifti_image* nim) const { nifti_image_free(nim); }
};
using NiftiPtr = std::unique_ptr<nifti_image, NiftiDeleter>;

bool voxelTypeFor(int datatype, VoxelType& out) {
  switch (datatype) {
    case DT_UINT8:
      out = VoxelType::UInt8;
      return true;
    case DT_INT8:
      out = VoxelType::Int8;
      return true;
    case DT_UINT16:
      out = VoxelType::UInt16;
      return true;
    case DT_INT16:
      out = VoxelType::Int16;
      return true;
    case DT_UINT32:
      out = VoxelType::UInt32;
      return true;
    case DT_INT32:
      out = VoxelType::Int32;
      return true;
    case DT_FLOAT32:
      out = VoxelType::Float32;
      return true;
    case DT_FLOAT64:
      out = VoxelType::Float64;
      return true;
    default:
      return false;
  }
}

glm::dmat4 toGlm(const nifti_dmat44& m) {
  glm::dmat4 out(1.0);
  for (int r = 0; r < 4; ++r)
    for (int c = 0; c < 4; ++c) out[c][r] = m.m[r][c];
  return out;
}

bool endsWithGz(const std::string& s) {
  return s.size() >= 3 &&
         (s.compare(s.size() - 3, 3, ".gz") == 0 || s.compare(s.size() - 3, 3, ".GZ") == 0);
}
// The header's own pixdim[1..3] and version: libnifti replaces zero or NaN pixdim by 1 when it
// converts the header, which would hide a broken spacing.
struct RawHeader {
  int version = 1;
  double pixdim[4] = {0, 0, 0, 0};
};

RawHeader readRawHeader(const fs::path& path) {
  gzFile f = gzopen(path.string().c_str(), "rb");
  if (!f) fail(path, "cannot open");
  unsigned char h[540] = {};
  const int n = gzread(f, h, sizeof h);
  gzclose_r(f);
  if (n < 348)
    fail(path, fmt::format("file of {} bytes is too short for a NIfTI header", n < 0 ? 0 : n));
  auto swap = [](unsigned char* p, int size) { std::reverse(p, p + size); };
  std::int32_t size;
  std::memcpy(&size, h, 4);
  bool swapped = false;
  if (size != 348 && size != 540) {
    swap(h, 4);
    std::memcpy(&size, h, 4);
    swapped = true;
  }
  RawHeader r;
  if (size == 540 && n >= 540) {
    r.version = 2;
    for (int d = 1; d <= 3; ++d) {
      unsigned char* p = h + 104 + 8 * d;
      if (swapped) swap(p, 8);
      std::memcpy(&r.pixdim[d], p, 8);
    }
  } else if (size == 348) {
    for (int d = 1; d <= 3; ++d) {
      unsigned char* p = h + 76 + 4 * d;
      if (swapped) swap(p, 4);
      float v;
      std::memcpy(&v, p, 4);
      r.pixdim[d] = v;
    }
  } else {
    fail(path, fmt::format("not a NIfTI header (sizeof_hdr {} is neither 348 nor 540)", size));
  }
  return r;
}
}  // namespace

LoadedVolume loadNifti(const fs::path& path, const LoadOptions& options) {
  fileSizeOrFail(path);
  static std::once_flag quiet;
  // libnifti prints its own diagnostics to stderr; LoadError carries ours instead.
  std::call_once(quiet, [] { nifti_set_debug_level(0); });

  const RawHeader raw = readRawHeader(path);
  NiftiPtr nim(nifti_image_read(path.string().c_str(), 0));
  if (!nim) fail(path, "not a readable NIfTI header (corrupt, truncated or not NIfTI)");

  VoxelType type;
  if (!voxelTypeFor(nim->datatype, type))
    fail(path, fmt::format("unsupported NIfTI datatype {} ({}); supported: uint8, int8, int16, "
                           "uint16, int32, uint32, float32, float64",
                           nim->datatype, nifti_datatype_string(nim->datatype)));
  if (nim->nu > 1 || nim->nv > 1 || nim->nw > 1)
    fail(path, fmt::format("{}-dimensional data (dim 5..7 = {}, {}, {}); at most 4D is supported",
                           nim->ndim, nim->nu, nim->nv, nim->nw));
  const std::int64_t nt = nim->nt < 1 ? 1 : nim->nt;
  if (!options.allFrames && (options.frame < 0 || options.frame >= nt))
    fail(path,
         fmt::format("frame {} requested but the file holds {} volume(s)", options.frame, nt));
  const std::int64_t frames = options.allFrames ? nt : 1;
  // The file's samples are read whole, then converted: both are held at once.
  const std::size_t peak = checkGrid(path, nim->nx, nim->ny, nim->nz, frames, options,
                                     static_cast<std::size_t>(nim->nbyper));

  // World space.
  glm::dmat4 worldFromVoxel(1.0);
  std::string space;
  for (int d = 1; d <= 3; ++d)
    if (std::isnan(raw.pixdim[d])) fail(path, fmt::format("pixdim[{}] (spacing) is NaN", d));
  if (nim->sform_code > 0) {
    worldFromVoxel = toGlm(nim->sto_xyz);
    space = fmt::format("sform (code {})", nim->sform_code);
    checkWorldFromVoxel(path, worldFromVoxel, "sform");
  } else {
    // The qform and the fallback use pixdim, which libnifti silently replaces by 1 when <= 0.
    for (int d = 1; d <= 3; ++d)
      if (!(raw.pixdim[d] > 0.0) || !std::isfinite(raw.pixdim[d]))
        fail(path, fmt::format("pixdim[{}] (spacing) is {}: must be a positive finite length", d,
                               raw.pixdim[d]));
    if (nim->qform_code > 0) {
      worldFromVoxel = toGlm(nim->qto_xyz);
      space = fmt::format("qform (code {})", nim->qform_code);
    } else {
      worldFromVoxel = glm::dmat4(1.0);
      worldFromVoxel[0][0] = nim->dx;
      worldFromVoxel[1][1] = nim->dy;
      worldFromVoxel[2][2] = nim->dz;
      space = "no sform/qform: diag(pixdim), origin at voxel 0";
    }
    checkWorldFromVoxel(path, worldFromVoxel, "qform");
  }

  // Header lies: the data the header promises must fit in the file.
  const std::size_t perVoxel = static_cast<std::size_t>(nim->nbyper);
  const double frameBytes = static_cast<double>(nim->nx) * static_cast<double>(nim->ny) *
                            static_cast<double>(nim->nz) * static_cast<double>(perVoxel);
  const double needed = frameBytes * static_cast<double>(nt);
  if (nim->iname) {
    const fs::path dataPath(nim->iname);
    const double dataFile = static_cast<double>(fileSizeOrFail(dataPath));
    if (endsWithGz(nim->iname)) {
      // Deflate cannot expand more than 1032:1, so a smaller file cannot hold the data.
      if (dataFile * 1032.0 < needed)
        fail(path, fmt::format("header promises {:.0f} bytes of data but the gzip file of {:.0f} "
                               "bytes cannot hold them",
                               needed, dataFile));
    } else if (static_cast<double>(nim->iname_offset) + needed > dataFile) {
      fail(path, fmt::format("header promises {:.0f} bytes of data from offset {} but the file "
                             "holds {:.0f} bytes (truncated, or dims larger than the data)",
                             needed, nim->iname_offset, dataFile));
    }
  }

  // NIfTI: slope 0 means "not scaled"; slope 1, inter 0 is the identity and costs nothing to skip.
  const bool scaled = nim->scl_slope != 0.0 && !(nim->scl_slope == 1.0 && nim->scl_inter == 0.0);
  if (scaled && (!std::isfinite(nim->scl_slope) || !std::isfinite(nim->scl_inter)))
    fail(path,
         fmt::format("scl_slope/scl_inter not finite ({}, {})", nim->scl_slope, nim->scl_inter));

  LoadedVolume out;
  const std::size_t voxelsPerFrame = static_cast<std::size_t>(nim->nx) *
                                     static_cast<std::size_t>(nim->ny) *
                                     static_cast<std::size_t>(nim->nz);
  auto makeFrame = [&](const void* src) {
    Volume v;
    v.dims =
        glm::ivec3(static_cast<int>(nim->nx), static_cast<int>(nim->ny), static_cast<int>(nim->nz));
    v.worldFromVoxel = worldFromVoxel;
    v.storedType = type;
    v.voxels.resize(voxelsPerFrame);
    convertSamples(type, src, voxelsPerFrame, v.voxels.data(), scaled, nim->scl_slope,
                   nim->scl_inter);
    v.updateRange();
    return v;
  };
  // The samples: libnifti parsed the header; the data is read here in one pass through zlib
  // (transparent for uncompressed files), which also lets a .gz be inflated to its end so that
  // its CRC-32 and length are checked: libnifti alone reads only the bytes the header asks for
  // and would miss a damaged tail.
  {
    const std::int64_t firstFrame = options.allFrames ? 0 : options.frame;
    const std::size_t frameSize = voxelsPerFrame * perVoxel;
    const std::size_t begin = static_cast<std::size_t>(nim->iname_offset) +
                              static_cast<std::size_t>(firstFrame) * frameSize;
    const std::size_t wanted = static_cast<std::size_t>(frames) * frameSize;
    const char* dataName = nim->iname ? nim->iname : nim->fname;
    gzFile f = gzopen(dataName, "rb");
    if (!f) fail(path, "cannot open the image data");
    std::vector<unsigned char> bytes(wanted);
    std::vector<unsigned char> skip(1 << 18);
    std::size_t pos = 0, got = 0;
    bool readError = false;
    while (pos < begin + wanted) {
      unsigned char* dst;
      std::size_t room;
      if (pos < begin) {
        dst = skip.data();
        room = std::min(skip.size(), begin - pos);
      } else {
        dst = bytes.data() + got;
        room = std::min<std::size_t>(wanted - got, std::size_t{1} << 30);
      }
      const int n = gzread(f, dst, static_cast<unsigned>(room));
      if (n <= 0) {
        readError = n < 0;
        break;
      }
      if (pos >= begin) got += static_cast<std::size_t>(n);
      pos += static_cast<std::size_t>(n);
    }
    bool tailOk = true;
    if (got == wanted && gzdirect(f) == 0) {
      int n;
      while ((n = gzread(f, skip.data(), static_cast<unsigned>(skip.size()))) > 0) {
      }
      tailOk = n == 0;
    }
    int err = Z_OK;
    const char* msg = gzerror(f, &err);
    const std::string why = msg && err != Z_OK ? std::string(": ") + msg : std::string();
    const int closed = gzclose_r(f);
    if (got != wanted || readError || !tailOk || (err != Z_OK && err != Z_STREAM_END) ||
        closed != Z_OK)
      fail(path, fmt::format("image data truncated or corrupt ({} of {} bytes read{})", got, wanted,
                             why));
    if (nim->byteorder != nifti_short_order() && perVoxel > 1)
      nifti_swap_Nbytes(static_cast<std::int64_t>(wanted / perVoxel), static_cast<int>(perVoxel),
                        bytes.data());
    for (std::int64_t t = 0; t < frames; ++t)
      out.frames.push_back(makeFrame(bytes.data() + static_cast<std::size_t>(t) * frameSize));
  }
  out.peakBytes = peak;
  out.notes.push_back(fmt::format(
      "NIfTI-{} ({}), world from {}", raw.version,
      nim->byteorder == nifti_short_order() ? "native byte order" : "byte-swapped", space));
  if (scaled)
    out.notes.push_back(
        fmt::format("scaled: value = stored * {} + {}", nim->scl_slope, nim->scl_inter));
  if (nt > 1)
    out.notes.push_back(options.allFrames
                            ? fmt::format("4D file: loaded all {} volumes", nt)
                            : fmt::format("4D file: loaded volume {} of {}", options.frame, nt));
  return out;
}

}  // namespace lensroom::io
