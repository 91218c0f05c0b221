#include "renderer/gl/volume_texture.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <stdexcept>
#include <vector>

#define IMATH_HALF_NO_LOOKUP_TABLE
#include <Imath/half.h>

namespace lensroom::gl {
namespace {

// Imath's IEEE half conversions (round to nearest even), header-only without its lookup table.
std::uint16_t floatToHalf(float f) {
  return imath_float_to_half(f);
}
float halfToFloat(std::uint16_t h) {
  return imath_half_to_float(h);
}

// The shading texel for integer data: the voxel gradients in rgb, quantised symmetrically about
// zero (q = round(h + h g / gMax), h = 127 or 32767: zero is exact), the scalar minus `offset` (an
// integer that fits T) in a.
template <typename T>
std::vector<T> packGradientTexel(const Volume& volume, const std::vector<float>& grad, float gMax,
                                 float offset) {
  constexpr float h = static_cast<float>(std::numeric_limits<T>::max() / 2);
  const std::size_t n = volume.voxelCount();
  std::vector<T> buf(4 * n);
  for (std::size_t v = 0; v < n; ++v) {
    for (int c = 0; c < 3; ++c)
      buf[4 * v + c] = static_cast<T>(std::lround(h + h * grad[3 * v + c] / gMax));
    buf[4 * v + 3] = static_cast<T>(std::lround(volume.voxels[v] - offset));
  }
  return buf;
}

}  // namespace

VolumeEncoding chooseEncoding(const Volume& volume) {
  bool integral = true, halfExact = true, finite = true;
  float lo = INFINITY, hi = -INFINITY;
  for (float v : volume.voxels) {
    if (!std::isfinite(v)) {
      finite = false;
      break;
    }
    lo = std::min(lo, v);
    hi = std::max(hi, v);
    if (integral && v != std::floor(v)) integral = false;
    if (halfExact && halfToFloat(floatToHalf(v)) != v) halfExact = false;
  }
  if (!finite || volume.voxels.empty()) return {VolumeFormat::R32F, 0.0f, 1.0f};
  const double range = static_cast<double>(hi) - lo;
  // Integer data goes to R16 even when it would fit R8: llvmpipe returns filtered R8 texels
  // quantised to 8 bits, so between two adjacent byte values trilinear interpolation degenerates
  // into steps (docs/gl-raycaster.md has the stress cases that showed it).
  if (integral && range <= 65535.0) return {VolumeFormat::R16, lo, 65535.0f};
  if (halfExact) return {VolumeFormat::R16F, 0.0f, 1.0f};
  return {VolumeFormat::R32F, 0.0f, 1.0f};
}

const char* shadingTexelName(ShadingTexel s) {
  switch (s) {
    case ShadingTexel::Central:
      return "central";
    case ShadingTexel::Texel8:
      return "texel8";
    case ShadingTexel::Texel16:
      return "texel16";
  }
  return "?";
}

VolumeTexture::VolumeTexture(const Volume& volume, ShadingTexel texel)
    : dims_(volume.dims), hasGradient_(true) {
  if (volume.voxels.size() != volume.voxelCount() || volume.voxelCount() == 0) {
    throw std::invalid_argument("VolumeTexture: voxel count does not match dims");
  }
  const VolumeEncoding scalar = chooseEncoding(volume);
  const std::size_t n = volume.voxelCount();
  const int nx = dims_.x, ny = dims_.y, nz = dims_.z;
  // Voxel gradients (central differences, indices clamped) and their largest component.
  std::vector<float> grad(3 * n);
  float gMax = 0.0f;
  for (int k = 0; k < nz; ++k) {
    for (int j = 0; j < ny; ++j) {
      for (int i = 0; i < nx; ++i) {
        const float gx =
            0.5f * (volume.at(std::min(i + 1, nx - 1), j, k) - volume.at(std::max(i - 1, 0), j, k));
        const float gy =
            0.5f * (volume.at(i, std::min(j + 1, ny - 1), k) - volume.at(i, std::max(j - 1, 0), k));
        const float gz =
            0.5f * (volume.at(i, j, std::min(k + 1, nz - 1)) - volume.at(i, j, std::max(k - 1, 0)));
        float* g = &grad[3 * volume.index(i, j, k)];
        g[0] = gx, g[1] = gy, g[2] = gz;
        gMax = std::max({gMax, std::fabs(gx), std::fabs(gy), std::fabs(gz)});
      }
    }
  }
  if (!(gMax > 0.0f) || !std::isfinite(gMax)) gMax = 1.0f;
  texture_ = makeTexture(GL_TEXTURE_3D);
  const GLuint t = texture_.id();
  glPixelStorei(GL_UNPACK_ALIGNMENT, 1);
  const bool int16 = scalar.format == VolumeFormat::R16;
  // Texel8 holds the scalar in 8 bits: integer data of a range up to 255.
  const bool int8 =
      int16 &&
      *std::max_element(volume.voxels.begin(), volume.voxels.end()) - scalar.offset <= 255.0f;
  if (texel == ShadingTexel::Texel8 && int8) {
    const std::vector<std::uint8_t> buf =
        packGradientTexel<std::uint8_t>(volume, grad, gMax, scalar.offset);
    glTextureStorage3D(t, 1, GL_RGBA8, nx, ny, nz);
    glTextureSubImage3D(t, 0, 0, 0, 0, nx, ny, nz, GL_RGBA, GL_UNSIGNED_BYTE, buf.data());
    encoding_ = {VolumeFormat::R8, scalar.offset, 255.0f};
    gradient_ = {-gMax, 255.0f * gMax / 127.0f, 0.5f * gMax / 127.0f};
    bytes_ = 4 * n;
  } else if (int16) {
    const std::vector<std::uint16_t> buf =
        packGradientTexel<std::uint16_t>(volume, grad, gMax, scalar.offset);
    glTextureStorage3D(t, 1, GL_RGBA16, nx, ny, nz);
    glTextureSubImage3D(t, 0, 0, 0, 0, nx, ny, nz, GL_RGBA, GL_UNSIGNED_SHORT, buf.data());
    encoding_ = {VolumeFormat::R16, scalar.offset, 65535.0f};
    gradient_ = {-gMax, 65535.0f * gMax / 32767.0f, 0.5f * gMax / 32767.0f};
    bytes_ = 8 * n;
  } else {
    std::vector<float> buf(4 * n);
    for (std::size_t v = 0; v < n; ++v) {
      for (int c = 0; c < 3; ++c) buf[4 * v + c] = grad[3 * v + c];
      buf[4 * v + 3] = volume.voxels[v];
    }
    glTextureStorage3D(t, 1, GL_RGBA32F, nx, ny, nz);
    glTextureSubImage3D(t, 0, 0, 0, 0, nx, ny, nz, GL_RGBA, GL_FLOAT, buf.data());
    encoding_ = {VolumeFormat::R32F, 0.0f, 1.0f};
    gradient_ = {0.0f, 1.0f, 0.0f};
    bytes_ = 16 * n;
  }
  glTextureParameteri(t, GL_TEXTURE_MIN_FILTER, GL_LINEAR);
  glTextureParameteri(t, GL_TEXTURE_MAG_FILTER, GL_LINEAR);
  glTextureParameteri(t, GL_TEXTURE_WRAP_S, GL_CLAMP_TO_EDGE);
  glTextureParameteri(t, GL_TEXTURE_WRAP_T, GL_CLAMP_TO_EDGE);
  glTextureParameteri(t, GL_TEXTURE_WRAP_R, GL_CLAMP_TO_EDGE);
}

VolumeTexture::VolumeTexture(const Volume& volume)
    : VolumeTexture(volume, chooseEncoding(volume)) {}

VolumeTexture::VolumeTexture(const Volume& volume, const VolumeEncoding& encoding)
    : encoding_(encoding), dims_(volume.dims) {
  if (volume.voxels.size() != volume.voxelCount() || volume.voxelCount() == 0) {
    throw std::invalid_argument("VolumeTexture: voxel count does not match dims");
  }
  texture_ = makeTexture(GL_TEXTURE_3D);
  const GLuint t = texture_.id();
  const std::size_t n = volume.voxelCount();
  glPixelStorei(GL_UNPACK_ALIGNMENT, 1);
  switch (encoding.format) {
    case VolumeFormat::R8: {
      std::vector<std::uint8_t> buf(n);
      for (std::size_t i = 0; i < n; ++i) {
        buf[i] = static_cast<std::uint8_t>(std::lround(volume.voxels[i] - encoding.offset));
      }
      glTextureStorage3D(t, 1, GL_R8, dims_.x, dims_.y, dims_.z);
      glTextureSubImage3D(t, 0, 0, 0, 0, dims_.x, dims_.y, dims_.z, GL_RED, GL_UNSIGNED_BYTE,
                          buf.data());
      bytes_ = n;
      break;
    }
    case VolumeFormat::R16: {
      std::vector<std::uint16_t> buf(n);
      for (std::size_t i = 0; i < n; ++i) {
        buf[i] = static_cast<std::uint16_t>(std::lround(volume.voxels[i] - encoding.offset));
      }
      glTextureStorage3D(t, 1, GL_R16, dims_.x, dims_.y, dims_.z);
      glTextureSubImage3D(t, 0, 0, 0, 0, dims_.x, dims_.y, dims_.z, GL_RED, GL_UNSIGNED_SHORT,
                          buf.data());
      bytes_ = 2 * n;
      break;
    }
    case VolumeFormat::R16F: {
      std::vector<std::uint16_t> buf(n);
      for (std::size_t i = 0; i < n; ++i) buf[i] = floatToHalf(volume.voxels[i]);
      glTextureStorage3D(t, 1, GL_R16F, dims_.x, dims_.y, dims_.z);
      glTextureSubImage3D(t, 0, 0, 0, 0, dims_.x, dims_.y, dims_.z, GL_RED, GL_HALF_FLOAT,
                          buf.data());
      bytes_ = 2 * n;
      break;
    }
    case VolumeFormat::R32F:
      glTextureStorage3D(t, 1, GL_R32F, dims_.x, dims_.y, dims_.z);
      glTextureSubImage3D(t, 0, 0, 0, 0, dims_.x, dims_.y, dims_.z, GL_RED, GL_FLOAT,
                          volume.voxels.data());
      bytes_ = 4 * n;
      break;
  }
  glTextureParameteri(t, GL_TEXTURE_MIN_FILTER, GL_LINEAR);
  glTextureParameteri(t, GL_TEXTURE_MAG_FILTER, GL_LINEAR);
  glTextureParameteri(t, GL_TEXTURE_WRAP_S, GL_CLAMP_TO_EDGE);
  glTextureParameteri(t, GL_TEXTURE_WRAP_T, GL_CLAMP_TO_EDGE);
  glTextureParameteri(t, GL_TEXTURE_WRAP_R, GL_CLAMP_TO_EDGE);
}

}  // namespace lensroom::gl
