#pragma once
// A dataset as a 3D texture in its own voxel space, the smallest exact format its samples allow.
//
// Normalisation: the shader reads `fetched` (what texture() returns: [0,1] for UNORM formats, the
// stored float for float formats) and gets data units back as
//     value = offset + scale * fetched
// (uniforms of the dataset). Integer data whose range (max - min) fits 8 or 16 bits is stored as
// (value - min) in R8/R16 with offset = min, scale = 255 or 65535, so every voxel centre returns
// exactly the reference's float value (up to float rounding of n/65535*65535, below 1e-7 relative).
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
const char* volumeFormatName(VolumeFormat f);

struct VolumeEncoding {
  VolumeFormat format = VolumeFormat::R32F;
  float offset = 0.0f;  // value = offset + scale * fetched
  float scale = 1.0f;
};

// The smallest format that holds `volume`'s samples exactly (see above). NaN samples force R32F.
VolumeEncoding chooseEncoding(const Volume& volume);

class VolumeTexture {
 public:
  VolumeTexture() = default;
  // Uploads `volume` with `encoding` (chooseEncoding(volume) by default). Linear filtering,
  // clamp to edge. Needs a current context.
  explicit VolumeTexture(const Volume& volume);
  VolumeTexture(const Volume& volume, const VolumeEncoding& encoding);

  GLuint id() const { return texture_.id(); }
  const VolumeEncoding& encoding() const { return encoding_; }
  glm::ivec3 dims() const { return dims_; }
  std::size_t bytes() const { return bytes_; }

 private:
  Texture texture_;
  VolumeEncoding encoding_;
  glm::ivec3 dims_{0};
  std::size_t bytes_ = 0;
};

}  // namespace lensroom::gl
