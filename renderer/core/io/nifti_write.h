#pragma once
// Writing a volume as a NIfTI file: the generated datasets of the tools and the tests.
#include <filesystem>

#include "renderer/core/volume.h"

namespace lensroom {

// Writes a volume as NIfTI-1 (.nii or .nii.gz) through libnifti2: uint8 when every sample is an
// integer in 0..255, int16 when in -32768..32767, else float32; sform and qform both hold
// worldFromVoxel (code 1, scanner). Throws std::runtime_error naming the file on failure.
void writeNifti(const Volume& volume, const std::filesystem::path& path);

}  // namespace lensroom
