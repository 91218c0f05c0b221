// The raycaster's geometry (part of raycast.glsl): ray intersections with boxes and the solids'
// unit shapes (renderer/core/lens.cpp intersectSolid(), math.h intersectAabb()), a region's depth
// frame (the reference's depth planes) and the rounding rules of renderer.h.

// Slab test against [lo, hi] for a ray with the given (not normalised) direction; a ray lying in a
// face plane counts as inside that slab (IEEE infinities, min/max never see NaN).
vec2 intersectAabb(vec3 o, vec3 d, vec3 lo, vec3 hi) {
  float t0 = -BIG, t1 = BIG;
  for (int i = 0; i < 3; ++i) {
    if (d[i] == 0.0) {
      if (o[i] < lo[i] || o[i] > hi[i]) return vec2(BIG, -BIG);
    } else {
      float inv = 1.0 / d[i];
      float a = (lo[i] - o[i]) * inv, b = (hi[i] - o[i]) * inv;
      t0 = max(t0, min(a, b));
      t1 = min(t1, max(a, b));
    }
  }
  return vec2(t0, t1);
}

vec2 quadratic(float a, float b, float c) {
  if (a <= 0.0) return c <= 0.0 ? vec2(-BIG, BIG) : vec2(BIG, -BIG);
  float disc = b * b - 4.0 * a * c;
  if (disc < 0.0) return vec2(BIG, -BIG);
  float sq = sqrt(disc);
  float q = -0.5 * (b + (b >= 0.0 ? sq : -sq));
  if (q == 0.0) return vec2(0.0);
  float t0 = q / a, t1 = c / q;
  return vec2(min(t0, t1), max(t0, t1));
}

vec2 intersectSolid(mat4 unitFromWorld, int shape) {
  vec3 o = (unitFromWorld * vec4(gOrigin, 1.0)).xyz;
  vec3 d = (unitFromWorld * vec4(gDir, 0.0)).xyz;
  if (shape == SHAPE_BOX) return intersectAabb(o, d, vec3(-1.0), vec3(1.0));
  if (shape == SHAPE_SPHERE) return quadratic(dot(d, d), 2.0 * dot(o, d), dot(o, o) - 1.0);
  vec2 radial = quadratic(dot(d.xy, d.xy), 2.0 * dot(o.xy, d.xy), dot(o.xy, o.xy) - 1.0);
  vec2 axial = intersectAabb(vec3(0.0, 0.0, o.z), vec3(0.0, 0.0, d.z), vec3(-1.0), vec3(1.0));
  return vec2(max(radial.x, axial.x), min(radial.y, axial.y));
}

float depthAt(int reg, float t) {
  return dot(uDepthPlane[reg].xyz, gOrigin + t * gDir) + uDepthPlane[reg].w;
}

// The ray parameter where the region's depth fraction equals `depth`; BIG when parallel.
float planeT(int reg, float depth) {
  float d0 = depthAt(reg, 0.0);
  float dd = dot(uDepthPlane[reg].xyz, gDir);
  if (dd == 0.0) return BIG;
  return (depth - d0) / dd;
}

// A slice plane's crossing counts when it lies in the piece [a, b], closed and widened by the
// rounding of its ends (renderer.h): a slice on the region's own face is computed in another frame
// than the face and lands a few float ulps either side of it (the reference's 1e-12 relative
// becomes 4 float ulps here).
float sliceTolerance(float a, float b) {
  vec3 o = abs(gOrigin);
  return 5e-7 * (1.0 + max(o.x, max(o.y, o.z)) + abs(a) + abs(b));
}

// The reference's sliver rule (renderer.h): a piece no longer than the rounding of its ends lies
// between coincident faces (a lens on the volume box) and contributes nothing, even where an
// opaque TF would saturate on its one sample. The ends come from different frames (the solid's
// unit frame, the dataset's voxels) in float, so the reference's 1e-12 relative becomes the
// slice tolerance above: 5e-7 relative, about 4 float ulps of the largest coordinate involved.
bool sliver(float a, float b) { return !(b - a > sliceTolerance(a, b)); }
