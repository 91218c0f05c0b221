#include "renderer/core/io/nifti_write.h"

#include <nifti2_io.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <stdexcept>
#include <string>
#include <system_error>

namespace lensroom {

void writeNifti(const Volume& volume, const std::filesystem::path& path) {
  if (volume.voxels.size() != volume.voxelCount() || volume.voxels.empty())
    throw std::runtime_error(path.string() + ": volume has no samples to write");
  bool integral = true;
  float lo = volume.voxels[0], hi = volume.voxels[0];
  for (float x : volume.voxels) {
    if (x != std::floor(x) || !std::isfinite(x)) integral = false;
    lo = std::min(lo, x);
    hi = std::max(hi, x);
  }
  int datatype = DT_FLOAT32;
  if (integral && lo >= 0 && hi <= 255)
    datatype = DT_UINT8;
  else if (integral && lo >= -32768 && hi <= 32767)
    datatype = DT_INT16;
  const std::int64_t dims[8] = {3, volume.dims.x, volume.dims.y, volume.dims.z, 1, 1, 1, 1};
  nifti_image* nim = nifti_make_new_nim(dims, datatype, 1);
  if (!nim) throw std::runtime_error(path.string() + ": libnifti could not create the image");
  const std::size_t n = volume.voxelCount();
  if (datatype == DT_UINT8) {
    auto* d = static_cast<std::uint8_t*>(nim->data);
    for (std::size_t i = 0; i < n; ++i) d[i] = static_cast<std::uint8_t>(volume.voxels[i]);
  } else if (datatype == DT_INT16) {
    auto* d = static_cast<std::int16_t*>(nim->data);
    for (std::size_t i = 0; i < n; ++i) d[i] = static_cast<std::int16_t>(volume.voxels[i]);
  } else {
    std::copy(volume.voxels.begin(), volume.voxels.end(), static_cast<float*>(nim->data));
  }
  nifti_dmat44 m;
  for (int r = 0; r < 4; ++r)
    for (int c = 0; c < 4; ++c) m.m[r][c] = volume.worldFromVoxel[c][r];
  nim->sform_code = nim->qform_code = NIFTI_XFORM_SCANNER_ANAT;
  nim->sto_xyz = m;
  nim->sto_ijk = nifti_dmat44_inverse(m);
  nifti_dmat44_to_quatern(m, &nim->quatern_b, &nim->quatern_c, &nim->quatern_d, &nim->qoffset_x,
                          &nim->qoffset_y, &nim->qoffset_z, &nim->dx, &nim->dy, &nim->dz,
                          &nim->qfac);
  nim->pixdim[1] = nim->dx;
  nim->pixdim[2] = nim->dy;
  nim->pixdim[3] = nim->dz;
  nim->pixdim[0] = nim->qfac;
  nim->qto_xyz = m;
  nim->xyz_units = NIFTI_UNITS_MM;
  // libnifti picks compression from the name: keep .nii.gz at the end of the temporary name.
  std::string tmpName = path.string();
  const std::string ext =
      tmpName.size() > 7 && tmpName.compare(tmpName.size() - 7, 7, ".nii.gz") == 0 ? ".nii.gz"
                                                                                   : ".nii";
  tmpName = tmpName.substr(0, tmpName.size() - ext.size()) + ".partial" + ext;
  if (nifti_set_filenames(nim, tmpName.c_str(), 0, 1) != 0) {
    nifti_image_free(nim);
    throw std::runtime_error(path.string() + ": not a NIfTI file name (.nii or .nii.gz)");
  }
  nifti_image_write(nim);
  nifti_image_free(nim);
  std::error_code ec;
  if (!std::filesystem::exists(tmpName, ec) || std::filesystem::file_size(tmpName, ec) == 0)
    throw std::runtime_error(path.string() + ": libnifti could not write the file");
  std::filesystem::rename(tmpName, path, ec);
  if (ec) throw std::runtime_error(path.string() + ": " + ec.message());
}

}  // namespace lensroom
