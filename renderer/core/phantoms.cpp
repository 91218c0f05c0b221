#include "renderer/core/phantoms.h"

#include <fmt/core.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <random>
#include <stdexcept>

namespace lensroom::phantoms {

namespace {
Volume blank(int n) {
  if (n < 8) throw std::invalid_argument(fmt::format("phantom size {} is below 8 voxels", n));
  Volume v;
  v.dims = glm::ivec3(n);
  v.voxels.assign(v.voxelCount(), 0.0f);
  v.storedType = VoxelType::UInt8;
  const double half = (n - 1) * 0.5;
  v.worldFromVoxel = glm::dmat4(1.0);
  v.worldFromVoxel[3] = glm::dvec4(-half, -half, -half, 1.0);
  return v;
}

// Voxels [lo, lo + edge) on every axis, clipped to the grid.
void box(Volume& v, glm::ivec3 lo, glm::ivec3 edge, float value) {
  const glm::ivec3 a = glm::max(lo, glm::ivec3(0)), b = glm::min(lo + edge, v.dims);
  for (int k = a.z; k < b.z; ++k)
    for (int j = a.y; j < b.y; ++j)
      for (int i = a.x; i < b.x; ++i) v.voxels[v.index(i, j, k)] = value;
}

// Voxel centres within `radius` (voxels) of `centre` (voxel coordinates).
void ball(Volume& v, glm::dvec3 centre, double radius, float value) {
  const glm::ivec3 a = glm::max(glm::ivec3(glm::floor(centre - radius)), glm::ivec3(0));
  const glm::ivec3 b = glm::min(glm::ivec3(glm::ceil(centre + radius)) + 1, v.dims);
  for (int k = a.z; k < b.z; ++k)
    for (int j = a.y; j < b.y; ++j)
      for (int i = a.x; i < b.x; ++i) {
        const glm::dvec3 d = glm::dvec3(i, j, k) - centre;
        if (glm::dot(d, d) <= radius * radius) v.voxels[v.index(i, j, k)] = value;
      }
}

int scaled(int x, int size, int reference) {
  return static_cast<int>(std::lround(static_cast<double>(x) * size / reference));
}
}  // namespace

std::vector<std::string> names() {
  return {"gap-cubes", "distractors", "sculpt", "shepp-logan", "slab", "sphere"};
}

std::vector<std::string> stressNames() {
  return {"flat-512x512x2", "needle-4x4x2000"};
}

Volume stressVolume(const std::string& name) {
  if (name == "flat-512x512x2") {
    return fromFunction({512, 512, 2}, [](int i, int j, int k) {
      return 0.5 + 0.4 * std::sin(i / 23.0) * std::cos(j / 31.0) + 0.1 * k;
    });
  }
  if (name == "needle-4x4x2000") {
    return fromFunction({4, 4, 2000}, [](int i, int j, int k) {
      return 0.5 + 0.3 * std::sin(k / 40.0) + 0.05 * (i + j);
    });
  }
  throw std::invalid_argument(fmt::format("no stress volume '{}'", name));
}

Volume make(const std::string& name, int size) {
  if (name == "gap-cubes") return gapCubes(size ? size : 128);
  if (name == "distractors") return distractors(size ? size : 128);
  if (name == "sculpt") return sculpt(size ? size : 128);
  if (name == "shepp-logan") return sheppLogan(size ? size : 128);
  if (name == "slab") {
    if (!size) return slab();
    return slab(size, scaled(16, size, 64), scaled(48, size, 64));
  }
  if (name == "sphere") return sphere(size ? size : 64, size ? 24.0 * size / 64.0 : 24.0);
  std::string all;
  for (const auto& n : names()) all += (all.empty() ? "" : ", ") + n;
  throw std::invalid_argument(fmt::format("unknown phantom '{}' (known: {})", name, all));
}

Volume gapCubes(int size) {
  Volume v = blank(size);
  auto s = [&](int x) { return scaled(x, size, 128); };
  const int edge = s(24), gap = s(25);
  const glm::ivec3 e(edge);
  // Pair A: 25-voxel gap along k.
  box(v, {s(20), s(52), s(27)}, e, 200.0f);
  box(v, {s(20), s(52), s(27) + edge + gap}, e, 200.0f);
  // Pair B: touching.
  box(v, {s(84), s(52), s(40)}, e, 200.0f);
  box(v, {s(84), s(52), s(40) + edge}, e, 200.0f);
  v.updateRange();
  return v;
}

Volume distractors(int size) {
  Volume v = blank(size);
  auto s = [&](double x) { return x * size / 128.0; };
  const double kc = s(64);
  // Large targets on a fixed 3 x 2 layout in the k = 64 plane.
  const double xs[3] = {s(28), s(64), s(100)};
  std::vector<glm::dvec3> taken;
  for (int c = 0; c < 3; ++c) {
    const glm::dvec3 cubeCentre(xs[c], s(36), kc), sphereCentre(xs[c], s(92), kc);
    const int edge = static_cast<int>(std::lround(s(16)));
    box(v, glm::ivec3(glm::round(cubeCentre - edge * 0.5)), glm::ivec3(edge), 250.0f);
    ball(v, sphereCentre, s(8), 200.0f);
    taken.push_back(cubeCentre);
    taken.push_back(sphereCentre);
  }
  // Small distractors: positions from a fixed-seed mt19937 (its raw output is standardised),
  // rejected when they would touch another object.
  std::mt19937 rng(20240501u);
  auto uniform = [&](double lo, double hi) {
    return lo + (hi - lo) * (static_cast<double>(rng()) / 4294967296.0);
  };
  int placed = 0;
  for (int attempt = 0; placed < 24 && attempt < 10000; ++attempt) {
    const glm::dvec3 c(uniform(s(8), s(120)), uniform(s(8), s(120)), kc);
    bool clear = true;
    for (std::size_t t = 0; t < taken.size(); ++t) {
      const double need = t < 6 ? s(21) : s(9);  // half-diagonals (13.9 + 5.2) plus a margin
      if (glm::length(c - taken[t]) < need) clear = false;
    }
    if (!clear) continue;
    const float colour = (rng() & 1u) ? 100.0f : 150.0f;
    if (rng() & 1u) {
      const int edge = std::max(2, static_cast<int>(std::lround(s(6))));
      box(v, glm::ivec3(glm::round(c - edge * 0.5)), glm::ivec3(edge), colour);
    } else {
      ball(v, c, s(3), colour);
    }
    taken.push_back(c);
    ++placed;
  }
  v.updateRange();
  return v;
}

Volume sculpt(int size) {
  Volume v = blank(size);
  auto s = [&](double x) { return x * size / 128.0; };
  const glm::dvec3 c(s(63.5)), radii(s(56), s(48), s(52));
  const double shell = s(4);
  for (int k = 0; k < size; ++k)
    for (int j = 0; j < size; ++j)
      for (int i = 0; i < size; ++i) {
        const glm::dvec3 d = (glm::dvec3(i, j, k) - c) / radii;
        const double r = glm::length(d);
        if (r > 1.0) continue;
        // Shell: the outer `shell` voxels measured along the smallest radius.
        v.voxels[v.index(i, j, k)] = r > 1.0 - shell / radii.y ? 160.0f : 80.0f;
      }
  // Entry cube on the anterior surface (+j), target 28 voxels deeper.
  const int entry = static_cast<int>(std::lround(s(6))),
            target = static_cast<int>(std::lround(s(16)));
  const int surfaceJ = static_cast<int>(std::floor(c.y + radii.y));
  const int ci = static_cast<int>(std::lround(s(64))), ck = static_cast<int>(std::lround(s(64)));
  box(v, {ci - entry / 2, surfaceJ - entry + 1, ck - entry / 2}, glm::ivec3(entry), 255.0f);
  const int targetTop = surfaceJ - entry + 1 - static_cast<int>(std::lround(s(28)));
  box(v, {ci - target / 2, targetTop - target, ck - target / 2}, glm::ivec3(target), 255.0f);
  v.updateRange();
  return v;
}

Volume sheppLogan(int size) {
  Volume v = blank(size);
  v.storedType = VoxelType::Float32;
  // Modified Shepp-Logan (Toft 1996, as in phantom3d): A, a, b, c, x0, y0, z0, phi, theta, psi.
  static const double e[10][10] = {{1.0, .6900, .920, .810, 0, 0, 0, 0, 0, 0},
                                   {-.8, .6624, .874, .780, 0, -.0184, 0, 0, 0, 0},
                                   {-.2, .1100, .310, .220, .22, 0, 0, -18, 0, 10},
                                   {-.2, .1600, .410, .280, -.22, 0, 0, 18, 0, 10},
                                   {.1, .2100, .250, .410, 0, .35, -.15, 0, 0, 0},
                                   {.1, .0460, .046, .050, 0, .1, .25, 0, 0, 0},
                                   {.1, .0460, .046, .050, 0, -.1, .25, 0, 0, 0},
                                   {.1, .0460, .023, .050, -.08, -.605, 0, 0, 0, 0},
                                   {.1, .0230, .023, .020, 0, -.606, 0, 0, 0, 0},
                                   {.1, .0230, .046, .020, .06, -.605, 0, 0, 0, 0}};
  const double half = (size - 1) * 0.5;
  // Sums in integer tenths (every A is a multiple of 0.1): in floating point, 1 - 0.8 - 0.2
  // leaves a tiny negative where the answer is 0.
  std::vector<int> acc(v.voxelCount(), 0);
  for (const auto& q : e) {
    const double phi = glm::radians(q[7]), theta = glm::radians(q[8]), psi = glm::radians(q[9]);
    const double cp = std::cos(phi), sp = std::sin(phi), ct = std::cos(theta), st = std::sin(theta),
                 cs = std::cos(psi), ss = std::sin(psi);
    // Rows of phantom3d's Euler rotation; the centre is subtracted after rotating, as there.
    const glm::dvec3 r0(cs * cp - ct * sp * ss, cs * sp + ct * cp * ss, ss * st);
    const glm::dvec3 r1(-ss * cp - ct * sp * cs, -ss * sp + ct * cp * cs, cs * st);
    const glm::dvec3 r2(st * sp, -st * cp, ct);
    const glm::dvec3 c(q[4], q[5], q[6]), a2(q[1] * q[1], q[2] * q[2], q[3] * q[3]);
    for (int k = 0; k < size; ++k)
      for (int j = 0; j < size; ++j)
        for (int i = 0; i < size; ++i) {
          const glm::dvec3 p((i - half) / half, (j - half) / half, (k - half) / half);
          const glm::dvec3 d = glm::dvec3(glm::dot(r0, p), glm::dot(r1, p), glm::dot(r2, p)) - c;
          if (d.x * d.x / a2.x + d.y * d.y / a2.y + d.z * d.z / a2.z <= 1.0)
            acc[v.index(i, j, k)] += static_cast<int>(std::lround(q[0] * 10));
        }
  }
  for (std::size_t i = 0; i < acc.size(); ++i) v.voxels[i] = static_cast<float>(acc[i]) / 10.0f;
  // Grid in mm: the unit cube [-1, 1] spans the grid, 1 mm per voxel.
  v.updateRange();
  return v;
}

Volume slab(int size, int kBegin, int kEnd, float density) {
  Volume v = blank(size);
  v.storedType = VoxelType::Float32;
  box(v, {0, 0, kBegin}, {size, size, kEnd - kBegin}, density);
  v.updateRange();
  return v;
}

Volume sphere(int size, double radius, float value) {
  Volume v = blank(size);
  v.storedType = VoxelType::Float32;
  ball(v, glm::dvec3((size - 1) * 0.5), radius, value);
  v.updateRange();
  return v;
}

}  // namespace lensroom::phantoms
