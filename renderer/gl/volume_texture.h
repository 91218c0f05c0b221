#pragma once
// A dataset as a 3D texture in its own voxel space, the smallest exact format its samples allow.
//
// Normalisation: the shader reads `fetched` (what texture() returns: [0,1] for UNORM formats, the
// stored float for float formats) and gets data units back as
//     value = offset + scale * fetched
// (uniforms of the dataset). Integer data whose range (max - min) fits 16 bits is stored as
// (value - min) in R16 with offset = min, scale = 65535, so every voxel centre returns exactly the
// reference's float value (up to float rounding of n/65535*65535, below 1e-7 relative). Not R8 even
// for a range within 255: llvmpipe filters R8 to 8-bit results, steps between adjacent bytes
// (R8 remains for an explicit encoding).
// Non-integer data is stored as R16F when every sample survives the round trip through half
// exactly, otherwise R32F (offset 0, scale 1). Trilinear filtering happens on the stored values,
// which is the same as filtering data units because the mapping is affine.
//
// Voxel (i, j, k)'s centre is texel (i, j, k): texture coordinate = (voxel + 0.5) / dims.
#include <GL/glcorearb.h>

#include <cstdint>

#include "renderer/core/volume.h"
#include "renderer/gl/gl_objects.h"

namespace lensroom::gl {

enum class VolumeFormat { R8, R16, R16F, R32F };

struct VolumeEncoding {
  VolumeFormat format = VolumeFormat::R32F;
  float offset = 0.0f;  // value = offset + scale * fetched
  float scale = 1.0f;
};

// The smallest format that holds `volume`'s samples exactly (see above). NaN samples force R32F.
VolumeEncoding chooseEncoding(const Volume& volume);

// How shaded regions get their gradient (GlOptions::shading):
//  - Central: the plain scalar texture; the shader takes central differences (six more fetches
//    per shaded sample): the measurement baseline.
//  - Texel8 / Texel16: one RGBA texel per voxel holding the voxel-space gradient in rgb and the
//    scalar in a, so a shaded sample costs one fetch. The central difference of the trilinear field
//    at +-1 voxel equals the trilinear interpolation of the voxels' own central differences
//    (trilinear filtering is linear and shift-invariant; they differ only in the outer half voxel
//    of an axis, t <= 0.5 past its first or last centre, where the reference's value is (1 - t)
//    times the clamped texel's: the shader applies that factor), so rgb holds
//        g[i] = 0.5 (v[clamp(i + 1)] - v[clamp(i - 1)])  per axis,
//    quantised symmetrically about zero (q = round(h + h g / gMax), h = 127 or 32767; zero exact)
//    and read back as offset + scale * fetched. Texel8 needs 8-bit integer data (the scalar in a
//    stays exact); other data falls back to Texel16 (16-bit integer data, exact scalar) or, for
//    float data, RGBA32F with the gradient unquantised.
enum class ShadingTexel { Central, Texel8, Texel16 };
const char* shadingTexelName(ShadingTexel s);

struct GradientEncoding {
  float offset = 0.0f;  // gradient (data units per voxel) = offset + scale * fetched.rgb
  float scale = 1.0f;
  float zero = 0.0f;  // |gradient| below this is zero (half a quantisation step)
};

class VolumeTexture {
 public:
  VolumeTexture() = default;
  // Uploads `volume` with `encoding` (chooseEncoding(volume) by default). Linear filtering,
  // clamp to edge. Needs a current context.
  explicit VolumeTexture(const Volume& volume);
  VolumeTexture(const Volume& volume, const VolumeEncoding& encoding);
  // The shading texel (see ShadingTexel; `texel` is Texel8 or Texel16): gradient in rgb, scalar
  // in a, with encoding() describing the scalar in a.
  VolumeTexture(const Volume& volume, ShadingTexel texel);

  bool hasGradient() const { return hasGradient_; }
  const GradientEncoding& gradientEncoding() const { return gradient_; }

  GLuint id() const { return texture_.id(); }
  const VolumeEncoding& encoding() const { return encoding_; }
  glm::ivec3 dims() const { return dims_; }
  std::size_t bytes() const { return bytes_; }

 private:
  Texture texture_;
  VolumeEncoding encoding_;
  glm::ivec3 dims_{0};
  std::size_t bytes_ = 0;
  bool hasGradient_ = false;
  GradientEncoding gradient_;
};

}  // namespace lensroom::gl
