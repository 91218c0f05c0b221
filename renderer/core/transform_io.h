#pragma once
// Registration transforms between co-registered datasets, read from files.
//
// Every function returns referenceFromMoving: a 4x4 affine in world millimetres, RAS, that takes a
// point of the moving dataset's world (its worldFromVoxel) into the reference dataset's world.
//  - JSON: {"matrix": [[r0], [r1], [r2], [r3]]} (row-major rows) or a bare 4x4 array or 16 numbers,
//    row-major, already RAS and referenceFromMoving. Optional "space": "LPS" converts from LPS.
//  - ITK (.tfm/.txt, "#Insight Transform File V1.0"): AffineTransform_double_3_3 (or _float_,
//    MatrixOffsetTransformBase_*). ITK works in LPS and its transform maps fixed (reference) points
//    to moving points (the resampling direction), so the file's matrix is converted to RAS and
//    inverted.
// Singular or non-finite transforms are refused with TransformError naming the file.
#include <filesystem>
#include <stdexcept>
#include <string>

#include <glm/glm.hpp>

namespace lensroom {

class TransformError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

glm::dmat4 loadTransform(const std::filesystem::path& path);
glm::dmat4 parseTransformJson(const std::string& text, const std::string& sourceName);
glm::dmat4 parseItkTransform(const std::string& text, const std::string& sourceName);

// Throws TransformError unless every entry is finite, the last row is 0 0 0 1 and the 3x3 part is
// invertible.
void checkAffine(const glm::dmat4& m, const std::string& sourceName);

}  // namespace lensroom
