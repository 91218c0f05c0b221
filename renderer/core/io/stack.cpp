// A stack of 2D images (PNG, TIFF; 8- or 16-bit grey) read through OpenImageIO, one file per slice
// in natural name order (slice2 before slice10). Images carry no geometry: the caller gives the
// spacing, the axes are taken as RAS with voxel (0,0,0) at the origin, image row 0 as j = 0.
#include <fmt/core.h>

#include <OpenImageIO/imageio.h>

#include <algorithm>
#include <cctype>

#include "renderer/core/io/detail.h"

namespace fs = std::filesystem;

namespace lensroom::io {

namespace {
// Natural order: digit runs compare by value.
bool naturalLess(const std::string& a, const std::string& b) {
  std::size_t i = 0, j = 0;
  while (i < a.size() && j < b.size()) {
    if (std::isdigit(static_cast<unsigned char>(a[i])) &&
        std::isdigit(static_cast<unsigned char>(b[j]))) {
      std::size_t i2 = i, j2 = j;
      while (i2 < a.size() && std::isdigit(static_cast<unsigned char>(a[i2]))) ++i2;
      while (j2 < b.size() && std::isdigit(static_cast<unsigned char>(b[j2]))) ++j2;
      std::string x = a.substr(i, i2 - i), y = b.substr(j, j2 - j);
      x.erase(0, std::min(x.find_first_not_of('0'), x.size()));
      y.erase(0, std::min(y.find_first_not_of('0'), y.size()));
      if (x.size() != y.size()) return x.size() < y.size();
      if (x != y) return x < y;
      i = i2;
      j = j2;
      continue;
    }
    if (a[i] != b[j]) return a[i] < b[j];
    ++i;
    ++j;
  }
  return a.size() - i < b.size() - j;
}
}  // namespace

LoadedVolume loadStack(const fs::path& path, const LoadOptions& options) {
  if (!options.stackSpacing)
    fail(path,
         "an image stack carries no spacing: give it (LoadOptions::stackSpacing, --spacing X,Y,Z)");
  const glm::dvec3 s = *options.stackSpacing;
  for (int a = 0; a < 3; ++a)
    if (!(s[a] > 0.0) || !std::isfinite(s[a]))
      fail(path, fmt::format("stack spacing {} is {}: must be a positive finite length", a, s[a]));
  std::vector<std::string> files;
  std::error_code ec;
  for (const auto& e : fs::directory_iterator(path, ec)) {
    if (!e.is_regular_file(ec)) continue;
    const std::string name = e.path().filename().string();
    if (!name.empty() && name[0] != '.') files.push_back(name);
  }
  if (files.empty()) fail(path, "empty directory: no images");
  std::sort(files.begin(), files.end(), naturalLess);

  Volume v;
  int width = 0, height = 0;
  std::size_t peak = 0;
  OIIO::TypeDesc format;
  for (std::size_t k = 0; k < files.size(); ++k) {
    const fs::path file = path / files[k];
    auto in = OIIO::ImageInput::open(file.string());
    if (!in) fail(file, "not a readable image: " + OIIO::geterror());
    const OIIO::ImageSpec& spec = in->spec();
    if (spec.depth > 1) fail(file, "a 3D image inside a stack of 2D slices");
    if (spec.nchannels != 1 && spec.nchannels != 2)
      fail(file, fmt::format("{} channels: a stack slice must be grey (1 channel, or grey + alpha)",
                             spec.nchannels));
    if (spec.format != OIIO::TypeDesc::UINT8 && spec.format != OIIO::TypeDesc::UINT16)
      fail(file, fmt::format("pixel type {}: 8- or 16-bit unsigned expected", spec.format.c_str()));
    if (k == 0) {
      width = spec.width;
      height = spec.height;
      format = spec.format;
      peak = checkGrid(path, width, height, static_cast<std::int64_t>(files.size()), 1, options);
      v.voxels.resize(static_cast<std::size_t>(width) * static_cast<std::size_t>(height) *
                      files.size());
    } else if (spec.width != width || spec.height != height || spec.format != format) {
      fail(file,
           fmt::format("{}x{} {} differs from the first slice {} ({}x{} {})", spec.width,
                       spec.height, spec.format.c_str(), files[0], width, height, format.c_str()));
    }
    float* dst =
        v.voxels.data() + k * static_cast<std::size_t>(width) * static_cast<std::size_t>(height);
    // Channel 0 only, converted to float by OIIO with its value kept (not normalised): read as
    // the native integer type and widen here.
    std::vector<unsigned char> raw(static_cast<std::size_t>(width) *
                                   static_cast<std::size_t>(height) * format.size());
    if (!in->read_image(0, 0, 0, 1, format, raw.data()))
      fail(file, "image data could not be read: " + in->geterror());
    convertSamples(format == OIIO::TypeDesc::UINT8 ? VoxelType::UInt8 : VoxelType::UInt16,
                   raw.data(), static_cast<std::size_t>(width) * static_cast<std::size_t>(height),
                   dst, false, 1.0, 0.0);
  }
  v.dims = glm::ivec3(width, height, static_cast<int>(files.size()));
  v.storedType = format == OIIO::TypeDesc::UINT8 ? VoxelType::UInt8 : VoxelType::UInt16;
  v.worldFromVoxel = glm::dmat4(1.0);
  v.worldFromVoxel[0][0] = s.x;
  v.worldFromVoxel[1][1] = s.y;
  v.worldFromVoxel[2][2] = s.z;
  v.updateRange();
  LoadedVolume out;
  out.frames.push_back(std::move(v));
  out.peakBytes = peak;
  out.notes.push_back(
      fmt::format("image stack of {} slices, spacing {} x {} x {} mm given by the "
                  "caller, no orientation (axes taken as RAS, origin 0)",
                  files.size(), s.x, s.y, s.z));
  return out;
}

}  // namespace lensroom::io
