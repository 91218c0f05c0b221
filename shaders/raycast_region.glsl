// The regions (part of raycast.glsl): compositing and Phong shading, the region block that the
// C++ side instantiates once per region the frame samples (renderer/gl/variant_plan.h; the header
// of raycast.glsl lists its #defines), the dispatch to those instances and the rendering of one
// segment (trace blending, the region mask).

void composite(inout vec4 acc, vec3 rgb, float a) {
  acc.rgb += (1.0 - acc.a) * a * rgb;
  acc.a += (1.0 - acc.a) * a;
}

#ifdef ANY_SHADING
// Phong, two-sided, for a world gradient gw (renderer.h); unshaded below 1e-9 per mm.
// The half vectors depend on the ray only (gHalf, set in main()); the sign of the normal does not
// matter (two-sided), so n = gw / |gw|.
vec3 gHalf[NUM_LIGHTS];
vec3 phong(vec3 gw, vec3 colour) {
  float len2 = dot(gw, gw);
  vec3 n = gw * inversesqrt(max(len2, 1e-30));
  vec3 diffuse = vec3(0.0), specular = vec3(0.0);
  for (int l = 0; l < NUM_LIGHTS; ++l) {
    diffuse += uLightColour[l] * abs(dot(n, uLightDir[l]));
#ifdef SHININESS_INT
    // An integer exponent (the scene's shininess, compiled in): repeated squaring, unrolled.
    float base = abs(dot(n, gHalf[l])), spec = 1.0;
    for (int e = SHININESS_INT; e > 0; e >>= 1) {
      if ((e & 1) != 0) spec *= base;
      base *= base;
    }
    specular += uLightColour[l] * spec;
#else
    specular += uLightColour[l] * pow(abs(dot(n, gHalf[l])), uPhong.w);
#endif
  }
  // Unshaded below 1e-9 per mm, as a select (an early return costs the masked branch every sample).
  return len2 < 1e-18 ? colour : colour * (uPhong.x + uPhong.y * diffuse) + uPhong.z * specular;
}
#endif

// @region begin
// ---- region @R: dataset slot @D, transfer function slot @T --------------------------------------

float scalar@R(vec4 texel) {
#if D@D_GRADIENT
  return uEncoding[@D].x + uEncoding[@D].y * texel.a;
#else
  return uEncoding[@D].x + uEncoding[@D].y * texel.r;
#endif
}

#if R@R_LABELS
// Nearest voxel centre, ties rounding up, indices clamped (transfer_function.h, kind Labels); the
// label table (llround: half away from zero).
vec4 labelColour@R(vec3 voxel) {
  ivec3 nv = clamp(ivec3(floor(voxel + 0.5)), ivec3(0), ivec3(uDims[@D]) - 1);
  float value = scalar@R(texelFetch(uVol[@D], nv, 0));
  float id = value >= 0.0 ? floor(value + 0.5) : -floor(-value + 0.5);
  int k = int(id - uTfDomain[@T].x);
  int n = textureSize(uTf[@T], 0);
  return (k >= 0 && k < n) ? texelFetch(uTf[@T], k, 0) : uTfOther[@T];
}
#endif

vec4 classify@R(float value) {
  vec4 m = uTfMap[@T];
  return textureLod(uTf[@T], clamp(value * m.x + m.y, m.z, m.w), 0.0);
}

#if R@R_SHADE
vec3 shade@R(vec3 voxel, vec4 texel, vec3 colour) {
#if D@D_GRADIENT
  vec3 gv = uGradEncoding[@D].x + uGradEncoding[@D].y * texel.rgb;
  if (dot(gv, gv) < uGradZero[@D] * uGradZero[@D]) gv = vec3(0.0);
  // In the outer half voxel of an axis (past its first or last voxel centre by t <= 0.5) the
  // reference's central difference of the clamped trilinear field is (1 - t) times the clamped
  // texel's: exact everywhere then, which matters for thin volumes (3 slices: a third of them).
  gv *= 1.0 - clamp(max(-voxel, voxel - (uDims[@D] - 1.0)), 0.0, 1.0);
#else
  // Baseline: central differences of the trilinear field at +-1 voxel (six fetches).
  vec3 id = 1.0 / uDims[@D];
  vec3 tc = (voxel + 0.5) * id;
  vec3 gv = 0.5 * uEncoding[@D].y *
            vec3(textureLod(uVol[@D], tc + vec3(id.x, 0, 0), 0.0).r - textureLod(uVol[@D], tc - vec3(id.x, 0, 0), 0.0).r,
                 textureLod(uVol[@D], tc + vec3(0, id.y, 0), 0.0).r - textureLod(uVol[@D], tc - vec3(0, id.y, 0), 0.0).r,
                 textureLod(uVol[@D], tc + vec3(0, 0, id.z), 0.0).r - textureLod(uVol[@D], tc - vec3(0, 0, id.z), 0.0).r);
#endif
  return phong(uGradWorldFromVoxel[@D] * gv, colour);
}
#endif

// Direct volume rendering over [a, b] with the reference's sample placement:
// n = max(1, ceil((b - a) / step)) samples at a + (k + 0.5) (b - a) / n, walked in voxel space as
// v0 + k dv. Chromadepth measures u over [chromaLo, chromaHi] of the region's depth.
void march@R(float a, float b, float chromaLo, float chromaHi, inout vec4 acc) {
  float len = b - a;
  // The reference computes ceil(len / step - 1e-9) in double; in float a ratio within 1e-4 of an
  // integer is taken as that integer.
  int n = max(1, int(ceil(len / uStepMm - 1e-4)));
  float s = len / float(n);
  float expo = s / uOpacityRef;
  mat4 vw = uVoxelFromWorld[@D];
  vec3 v0 = (vw * vec4(gOrigin + (a + 0.5 * s) * gDir, 1.0)).xyz;
  vec3 dv = mat3(vw) * (s * gDir);
  vec3 invDims = 1.0 / uDims[@D];
#if R@R_CHROMA
  float d0 = depthAt(@R, a + 0.5 * s), dd = dot(uDepthPlane[@R].xyz, gDir) * s;
#endif
  int kBegin = 0, kEnd = n;
#if R@R_BRICKS
  {
    ivec4 bi = uBrickInfo[@R];
    ivec3 nb1 = bi.xyz - 1;
    // Empty space at either end of the walk is skipped before marching, so the sample loop has no
    // brick test: the first sample index whose brick is non-empty (leaving each empty brick's cube
    // [8b, 8b + 8) at its exit along the walk) and, from the back, the last one (entering each
    // empty brick's cube backwards). Sample positions stay the reference's.
    vec3 invDv = vec3(dv.x != 0.0 ? 1.0 / dv.x : BIG, dv.y != 0.0 ? 1.0 / dv.y : BIG, dv.z != 0.0 ? 1.0 / dv.z : BIG);
    vec3 exitSide = vec3(greaterThanEqual(dv, vec3(0.0))) * 8.0;
    while (kBegin < n) {
      ivec3 b = clamp(ivec3(floor((v0 + float(kBegin) * dv) * 0.125)), ivec3(0), nb1);
      int byteIndex = bi.w + (b.z * bi.y + b.y) * bi.x + b.x;
      if (((brickBytes[byteIndex >> 2] >> (8 * (byteIndex & 3))) & 0xffu) != 0u) break;
      vec3 e = (vec3(b) * 8.0 + exitSide - v0) * invDv;
      float kf = min(e.x, min(e.y, e.z));
      kBegin = max(kBegin + 1, kf < float(n) ? int(ceil(max(kf, 0.0))) : n);
    }
    while (kEnd > kBegin) {
      ivec3 b = clamp(ivec3(floor((v0 + float(kEnd - 1) * dv) * 0.125)), ivec3(0), nb1);
      int byteIndex = bi.w + (b.z * bi.y + b.y) * bi.x + b.x;
      if (((brickBytes[byteIndex >> 2] >> (8 * (byteIndex & 3))) & 0xffu) != 0u) break;
      // Entering the cube backwards: the walk is inside it from max over axes of the entry.
      vec3 e = (vec3(b) * 8.0 + (8.0 - exitSide) - v0) * invDv;
      e = mix(e, vec3(-BIG), equal(dv, vec3(0.0)));
      float kf = max(e.x, max(e.y, e.z));
      kEnd = min(kEnd - 1, kf > 0.0 ? int(ceil(min(kf, float(n)))) : 0);
    }
  }
#endif
  for (int k = kBegin; k < kEnd; ++k) {
    vec3 voxel = v0 + float(k) * dv;
    ++gSamples;
#if R@R_LABELS
    vec4 c = labelColour@R(voxel);
    vec4 texel = vec4(0.0);
#else
    vec4 texel = textureLod(uVol[@D], (voxel + 0.5) * invDims, 0.0);
    vec4 c = classify@R(scalar@R(texel));
#endif
    // Selects, not branches: llvmpipe runs a branch's body for all 8 lanes whenever one takes it.
    float alpha = c.a >= 1.0 ? 1.0 : (c.a > 0.0 ? 1.0 - pow(1.0 - c.a, expo) : 0.0);
    vec3 rgb = c.rgb;
#if R@R_SHADE
    rgb = shade@R(voxel, texel, rgb);
#endif
#if R@R_CHROMA
    float u = chromaHi > chromaLo ? clamp((d0 + float(k) * dd - chromaLo) / (chromaHi - chromaLo), 0.0, 1.0) : 0.0;
    rgb *= vec3(1.0 - u, 0.0, u);
#endif
    composite(acc, rgb, alpha);
    if (done(acc)) return;
  }
}

#if R@R_MODE == 1 || R@R_MODE == 2
// One opaque sample at t: grey by window/level, the TF colour, or the label colour.
void sliceSample@R(float t, inout vec4 acc) {
  vec3 voxel = (uVoxelFromWorld[@D] * vec4(gOrigin + t * gDir, 1.0)).xyz;
  vec3 rgb;
#if R@R_LABELS
  rgb = labelColour@R(voxel).rgb;
#else
  float v = scalar@R(textureLod(uVol[@D], (voxel + 0.5) / uDims[@D], 0.0));
#if R@R_SLICE_TF
  rgb = classify@R(v).rgb;
#else
  vec2 wl = uWindowLevel[@R];
  rgb = vec3(clamp((v - (wl.y - 0.5 * wl.x)) / wl.x, 0.0, 1.0));
#endif
#endif
  ++gSamples;
  composite(acc, rgb, 1.0);
}
#endif

// Region @R over the ray segment [a, b]: its dataset's box (and the context clip), then its mode.
void integrate@R(float a, float b, inout vec4 acc) {
  vec3 o = (uVoxelFromWorld[@D] * vec4(gOrigin, 1.0)).xyz;
  vec3 d = mat3(uVoxelFromWorld[@D]) * gDir;
  vec2 box = intersectAabb(o, d, vec3(-0.5), uDims[@D] - 0.5);
  a = max(a, box.x);
  b = min(b, box.y);
#if defined(HAS_CLIP) && @R == 0
  vec2 c = intersectSolid(uClipUnitFromWorld, uClipShape);
  a = max(a, c.x);
  b = min(b, c.y);
#endif
  if (sliver(a, b)) return;
#if R@R_MODE == 0
  march@R(a, b, 0.0, 1.0, acc);
#elif R@R_MODE == 1
  float ts = planeT(@R, uSliceParams[@R].x);
  float tol = sliceTolerance(a, b);
  if (ts >= a - tol && ts <= b + tol) sliceSample@R(ts, acc);
#elif R@R_MODE == 2
  // Sub-volume: volume between the planes, then the back plane's grey slice.
  float front = uSliceParams[@R].y, back = uSliceParams[@R].z;
  float tf = planeT(@R, front), tb = planeT(@R, back);
  float lo, hi;
  if (tf >= BIG || tb >= BIG) {
    float dep = depthAt(@R, 0.0);
    bool inside = dep >= front && dep <= back;
    lo = inside ? a : BIG;
    hi = inside ? b : -BIG;
  } else {
    lo = max(a, min(tf, tb));
    hi = min(b, max(tf, tb));
  }
  if (hi > lo) march@R(lo, hi, front, back, acc);
  if (done(acc)) return;
  float tol = sliceTolerance(a, b);
  if (tb < BIG && tb >= a - tol && tb <= b + tol) sliceSample@R(tb, acc);
#else
  // Hidden, marched only as a measurement baseline (GlOptions::segmentSkipping off): the result
  // is thrown away.
  vec4 scratch = vec4(0.0);
  march@R(a, b, 0.0, 1.0, scratch);
  acc.a += 0.0 * scratch.a;
#endif
}
// @region end

// Renders region `reg` over the ray segment [a, b] into acc: one call per region the frame
// samples, generated with the region blocks (regions without one contribute nothing: hidden, or
// absent).
void integrate(int reg, float a, float b, inout vec4 acc) {
  // @region begin
  if (reg == @R) integrate@R(a, b, acc);
  // @region end
}

#ifdef HAS_TRACE
float traceWeight() {
  float wd = 0.0;
  if (uDistanceWeight != 0) {
    vec3 w = uLensCentre - gOrigin;
    float d = length(w - dot(w, gDir) * gDir);
    wd = clamp(d / uFalloffMm, 0.0, 1.0);
  }
  return uWUser * (1.0 - wd);
}
#endif

// One call site of integrate(): with a second one (for the context piece of trace segments)
// Mesa 22.3 llvmpipe rendered rays that never met a trace solid without their context colour.
#ifdef REGION_MASK
// Debug output (GlOptions::regionMask): bit r set for every segment of region r the walk meets,
// nothing rendered (so no early termination cuts the walk short); renderer/core/region_mask.h.
uint gRegionMask = 0u;
#endif
void renderSegment(int reg, float a, float b, inout vec4 acc) {
#ifdef REGION_MASK
  // A shown lens is a focus region (regions.h segmentRay()): its regions 4.. set the focus bit.
  gRegionMask |= 1u << uint(min(reg, FOCUS));
  return;
#endif
#ifdef HAS_TRACE
  // A trace segment: context and trace each over the piece on their own, then eq. 4.1 / 4.2.
  bool trace = reg == TRACE;
  vec4 parts[2] = vec4[2](vec4(0.0), vec4(0.0));
  for (int pass = 0; pass < (trace ? 2 : 1); ++pass) {
    int pr = trace ? (pass == 0 ? CONTEXT : TRACE) : reg;
    vec4 piece = trace ? vec4(0.0) : acc;
    gOuterA = trace ? acc.a : 0.0;
    integrate(pr, a, b, piece);
    parts[pass] = piece;
  }
  gOuterA = 0.0;
  if (trace) {
    float w = traceWeight();
    vec4 blend = (1.0 - w) * parts[0] + w * parts[1];
    acc.rgb += (1.0 - acc.a) * blend.rgb;
    acc.a += (1.0 - acc.a) * blend.a;
  } else {
    acc = parts[0];
  }
#else
  integrate(reg, a, b, acc);
#endif
}
