#include "renderer/gl/sculpt_field.h"

#include <algorithm>
#include <cmath>

namespace lensroom::gl {

double solidDistanceBound(const Solid& s, const glm::dvec3& p) {
  const glm::dvec3 l = transformPoint(s.pose.localFromWorld(), p);
  const glm::dvec3 r = 0.5 * s.size;
  switch (s.shape) {
    case SolidShape::Box: {
      const glm::dvec3 q = glm::abs(l) - r;
      return glm::length(glm::max(q, glm::dvec3(0.0))) + std::min(std::max({q.x, q.y, q.z}), 0.0);
    }
    case SolidShape::Sphere:
      return (glm::length(l / r) - 1.0) * std::min({r.x, r.y, r.z});
    case SolidShape::Cylinder: {
      // The cylinder is (cross section) x (axial interval) in orthogonal coordinates: outside,
      // its distance is the length of the two distances; inside, the nearer face.
      const double radial =
          (glm::length(glm::dvec2(l.x / r.x, l.y / r.y)) - 1.0) * std::min(r.x, r.y);
      const double axial = std::fabs(l.z) - r.z;
      return glm::length(glm::max(glm::dvec2(radial, axial), glm::dvec2(0.0))) +
             std::min(std::max(radial, axial), 0.0);
    }
  }
  return 0.0;
}

double SculptField::marginMmFor(const glm::dvec3& spacing) {
  // Half the cell diagonal, plus the filter's 8-bit weights: a sample position off by up to 1/256
  // of a cell per axis, times the interpolant's slope (at most 1 per axis).
  return glm::length(spacing) * (0.5 + std::sqrt(3.0) / 256.0);
}

double SculptField::minStepMmFor(const glm::dvec3& spacing) {
  return std::min({spacing.x, spacing.y, spacing.z}) / 6.0;
}

double SculptField::boundMm(const glm::dvec3& spacing, double g) {
  return (marginMmFor(spacing) + 0.625 * minStepMmFor(spacing)) / g;
}

void SculptField::update(const std::vector<Solid>& saved, const Volume& context,
                         const glm::dmat4& worldFromVoxel) {
  lastTouched_ = 0;
  const bool sameGrid = volume_ == &context && worldFromVoxel_ == worldFromVoxel && texture_;
  const bool extends = sameGrid && saved.size() >= applied_.size() &&
                       std::equal(applied_.begin(), applied_.end(), saved.begin());
  if (extends && saved.size() == applied_.size()) return;
  if (!extends) {
    volume_ = &context;
    worldFromVoxel_ = worldFromVoxel;
    voxelFromWorld_ = glm::inverse(worldFromVoxel);
    dims_ = context.dims;
    const glm::dvec3 spacing = context.spacing();
    marginMm_ = marginMmFor(spacing);
    minStepMm_ = minStepMmFor(spacing);
    clampMm_ = 4.0 * glm::length(spacing);
    glm::dmat4 texFromVoxel(1.0);
    for (int a = 0; a < 3; ++a) {
      texFromVoxel[a][a] = 1.0 / dims_[a];
      texFromVoxel[3][a] = 0.5 / dims_[a];
    }
    textureFromWorld_ = texFromVoxel * voxelFromWorld_;
    nodes_.assign(context.voxelCount(), static_cast<float>(clampMm_));
    applied_.clear();
    texture_ = makeTexture(GL_TEXTURE_3D);
    glTextureStorage3D(texture_.id(), 1, GL_R32F, dims_.x, dims_.y, dims_.z);
    glTextureParameteri(texture_.id(), GL_TEXTURE_MIN_FILTER, GL_LINEAR);
    glTextureParameteri(texture_.id(), GL_TEXTURE_MAG_FILTER, GL_LINEAR);
    for (GLenum w : {GL_TEXTURE_WRAP_S, GL_TEXTURE_WRAP_T, GL_TEXTURE_WRAP_R}) {
      glTextureParameteri(texture_.id(), w, GL_CLAMP_TO_EDGE);
    }
  }
  for (std::size_t i = applied_.size(); i < saved.size(); ++i) {
    apply(saved[i]);
    applied_.push_back(saved[i]);
  }
  glPixelStorei(GL_UNPACK_ALIGNMENT, 1);
  glTextureSubImage3D(texture_.id(), 0, 0, 0, 0, dims_.x, dims_.y, dims_.z, GL_RED, GL_FLOAT,
                      nodes_.data());
}

void SculptField::apply(const Solid& s) {
  // The solid's world bounding box grown by the clamp, in voxel indices (corners of the box).
  glm::dvec3 lo(kInf), hi(-kInf);
  const glm::dvec3 half = 0.5 * s.size + clampMm_;
  for (int c = 0; c < 8; ++c) {
    const glm::dvec3 local((c & 1) ? half.x : -half.x, (c & 2) ? half.y : -half.y,
                           (c & 4) ? half.z : -half.z);
    const glm::dvec3 v =
        transformPoint(voxelFromWorld_, transformPoint(s.pose.worldFromLocal(), local));
    lo = glm::min(lo, v);
    hi = glm::max(hi, v);
  }
  glm::ivec3 i0, i1;
  for (int a = 0; a < 3; ++a) {
    i0[a] = static_cast<int>(std::clamp(std::floor(lo[a]), 0.0, static_cast<double>(dims_[a] - 1)));
    i1[a] = static_cast<int>(std::clamp(std::ceil(hi[a]), 0.0, static_cast<double>(dims_[a] - 1)));
  }
  const float clampF = static_cast<float>(clampMm_);
  for (int k = i0.z; k <= i1.z; ++k) {
    for (int j = i0.y; j <= i1.y; ++j) {
      for (int i = i0.x; i <= i1.x; ++i) {
        const glm::dvec3 w = transformPoint(worldFromVoxel_, glm::dvec3(i, j, k));
        double d = std::clamp(solidDistanceBound(s, w), -clampMm_, clampMm_);
        if (std::fabs(d) < 1e-9) d = 0.0;  // a face through the node: rounding must not open it
        float& n = nodes_[volume_->index(i, j, k)];
        n = std::min(n, std::min(static_cast<float>(d), clampF));
        ++lastTouched_;
      }
    }
  }
}

}  // namespace lensroom::gl
