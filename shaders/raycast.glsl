// The GL raycaster: one ray per pixel through the framework's regions, mirroring the CPU
// reference (renderer/core/renderer.h states the contract; regions.h the segmentation).
//
// One source for both stages: LR_COMPUTE selects a compute shader (8x8 work groups writing an
// rgba8 image), otherwise a fragment shader over a full-screen triangle. Variants (#defines from
// renderer/gl/gl_raycaster.cpp) compile out what the scene does not use:
//   NUM_DATASETS, NUM_TFS     distinct datasets / transfer functions sampled (1..4)
//   HAS_FOCUS, HAS_TRACE, HAS_SCULPT, HAS_CLIP, SCULPT_PARITY
//   ANY_SHADING, ANY_SLICE (slice or subvolume mode), ANY_LABELS, ANY_CHROMA
//   SKIP_BRICKS               empty-space skipping through per-region brick masks
//   SKIP_SEGMENTS             hidden pieces cost nothing (off: they are marched and discarded)
//   MAX_HITS                  solids a single ray may cross (the CPU sets it from the scene)
//   NUM_LIGHTS

#ifdef LR_COMPUTE
layout(local_size_x = 8, local_size_y = 8) in;
layout(rgba8, binding = 0) writeonly uniform image2D uOut;
#else
out vec4 fragColor;
#endif

const int CONTEXT = 0, TRACE = 1, SCULPT = 2, FOCUS = 3;
const int MODE_VOLUME = 0, MODE_SLICE = 1, MODE_SUBVOLUME = 2, MODE_HIDDEN = 3;
const int FLAG_SHADING = 1, FLAG_CHROMA = 2, FLAG_SLICE_TF = 4, FLAG_LABELS = 8;
const int SHAPE_BOX = 0, SHAPE_CYLINDER = 1, SHAPE_SPHERE = 2;
const float BIG = 1e30;

// Camera: ray = origin + t * normalize(direction), t in world mm (camera.h pixelRay()).
uniform ivec2 uSize;
uniform int uOrtho;
uniform vec3 uEye;       // perspective: the eye; orthographic: the view centre
uniform vec3 uRight;     // perspective: right * tan(fov/2) * aspect; ortho: right * h/2 * aspect
uniform vec3 uUp;        // perspective: up * tan(fov/2); ortho: up * h/2
uniform vec3 uForward;   // unit
uniform vec3 uBackground;
uniform float uStepMm;
uniform float uEarly;
uniform float uOpacityRef;

// Datasets: voxel coordinates = voxelFromWorld * world; value = offset + scale * fetched.
uniform sampler3D uVol[NUM_DATASETS];
uniform mat4 uVoxelFromWorld[NUM_DATASETS];
uniform vec3 uDims[NUM_DATASETS];
uniform vec2 uEncoding[NUM_DATASETS];  // (offset, scale)

// Transfer functions: piecewise tables over [domain.x, domain.y] with knots at texel centres;
// label tables indexed by (id - domain.x), with uTfOther for ids outside.
uniform sampler1D uTf[NUM_TFS];
uniform vec2 uTfDomain[NUM_TFS];
uniform vec4 uTfOther[NUM_TFS];

// Region assignments, indexed by region (CONTEXT..FOCUS).
uniform int uMode[4];
uniform int uDs[4];
uniform int uTfIndex[4];
uniform int uFlags[4];
uniform vec4 uDepthPlane[4];   // depth fraction of a world point p: dot(xyz, p) + w
uniform vec3 uSliceParams[4];  // (slice depth, sub-volume front, sub-volume back), front <= back
uniform vec2 uWindowLevel[4];
#ifdef SKIP_BRICKS
// Brick masks, one byte per 8^3 brick (x fastest), 1 where the region's TF may show something;
// all regions' masks packed into one buffer (sampler arrays indexed per region misbehaved on
// llvmpipe's fragment path). uBrickInfo[r] = (bricks x, y, z, byte offset), uHasBricks[r] = 0: none.
layout(std430, binding = 3) readonly buffer Bricks { uint brickBytes[]; };
uniform ivec4 uBrickInfo[4];
uniform int uHasBricks[4];
#endif

#if defined(HAS_FOCUS) || defined(HAS_TRACE) || defined(HAS_SCULPT)
struct SolidGpu {
  mat4 unitFromWorld;  // world -> the solid's unit frame (local / (size / 2))
  ivec4 shapeRegion;   // (shape, region, -, -)
};
layout(std430, binding = 1) readonly buffer Solids { SolidGpu solids[]; };
uniform int uNumSolids;
#endif
#ifdef HAS_SCULPT
uniform float uSculptC;  // parity step 1/n (SCULPT_PARITY only)
#endif
#ifdef HAS_CLIP
uniform mat4 uClipUnitFromWorld;
uniform int uClipShape;
#endif
#ifdef HAS_TRACE
uniform float uWUser;
uniform int uDistanceWeight;
uniform float uFalloffMm;
uniform vec3 uLensCentre;
#endif
#ifdef ANY_SHADING
uniform vec4 uPhong;  // ambient, diffuse, specular, shininess
uniform vec3 uLightDir[NUM_LIGHTS];    // world, towards the light, unit
uniform vec3 uLightColour[NUM_LIGHTS];
uniform mat3 uGradWorldFromVoxel[NUM_DATASETS];  // transpose(inverse(M)), M = world-from-voxel
#endif

layout(std430, binding = 2) buffer Counters { uint sampleCount; };

vec3 gOrigin, gDir;
uint gSamples = 0u;
float gOuterA = 0.0;  // opacity in front of a piece composited on its own (trace blending)

// The reference's early termination: the ray's opacity including the piece being integrated.
bool done(vec4 acc) { return gOuterA + (1.0 - gOuterA) * acc.a >= uEarly; }

// ---- geometry ---------------------------------------------------------------------------------

// Slab test against [lo, hi] for a ray with the given (not normalised) direction; a ray lying in a
// face plane counts as inside that slab (IEEE infinities, min/max never see NaN).
vec2 slab(vec3 o, vec3 d, vec3 lo, vec3 hi) {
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

vec2 intersectUnit(mat4 unitFromWorld, int shape) {
  vec3 o = (unitFromWorld * vec4(gOrigin, 1.0)).xyz;
  vec3 d = (unitFromWorld * vec4(gDir, 0.0)).xyz;
  if (shape == SHAPE_BOX) return slab(o, d, vec3(-1.0), vec3(1.0));
  if (shape == SHAPE_SPHERE) return quadratic(dot(d, d), 2.0 * dot(o, d), dot(o, o) - 1.0);
  vec2 radial = quadratic(dot(d.xy, d.xy), 2.0 * dot(o.xy, d.xy), dot(o.xy, o.xy) - 1.0);
  vec2 axial = slab(vec3(0.0, 0.0, o.z), vec3(0.0, 0.0, d.z), vec3(-1.0), vec3(1.0));
  return vec2(max(radial.x, axial.x), min(radial.y, axial.y));
}

// ---- sampling ---------------------------------------------------------------------------------

vec3 toVoxel(int ds, float t) {
  vec3 p = gOrigin + t * gDir;
  for (int i = 0; i < NUM_DATASETS; ++i) {
    if (i == ds) return (uVoxelFromWorld[i] * vec4(p, 1.0)).xyz;
  }
  return vec3(0.0);
}

float fetchRaw(int ds, vec3 voxel) {
  for (int i = 0; i < NUM_DATASETS; ++i) {
    if (i == ds) return textureLod(uVol[i], (voxel + 0.5) / uDims[i], 0.0).r;
  }
  return 0.0;
}

float valueAt(int ds, vec3 voxel) {
  float raw = fetchRaw(ds, voxel);
  for (int i = 0; i < NUM_DATASETS; ++i) {
    if (i == ds) return uEncoding[i].x + uEncoding[i].y * raw;
  }
  return 0.0;
}

#ifdef ANY_LABELS
// Nearest voxel centre, ties rounding up, indices clamped (transfer_function.h, kind Labels).
float labelAt(int ds, vec3 voxel) {
  for (int i = 0; i < NUM_DATASETS; ++i) {
    if (i == ds) {
      ivec3 n = clamp(ivec3(floor(voxel + 0.5)), ivec3(0), ivec3(uDims[i]) - 1);
      return uEncoding[i].x + uEncoding[i].y * texelFetch(uVol[i], n, 0).r;
    }
  }
  return 0.0;
}
#endif

vec4 classify(int tf, float value, bool labels) {
  for (int i = 0; i < NUM_TFS; ++i) {
    if (i == tf) {
#ifdef ANY_LABELS
      if (labels) {
        // llround: half away from zero.
        float id = value >= 0.0 ? floor(value + 0.5) : -floor(-value + 0.5);
        int k = int(id - uTfDomain[i].x);
        int n = textureSize(uTf[i], 0);
        return (k >= 0 && k < n) ? texelFetch(uTf[i], k, 0) : uTfOther[i];
      }
#endif
      int n = textureSize(uTf[i], 0);
      float span = uTfDomain[i].y - uTfDomain[i].x;
      float u = span > 0.0 ? clamp((value - uTfDomain[i].x) / span, 0.0, 1.0) : 0.0;
      return textureLod(uTf[i], (u * float(n - 1) + 0.5) / float(n), 0.0);
    }
  }
  return vec4(0.0);
}

#ifdef ANY_SHADING
vec3 shade(int ds, vec3 voxel, vec3 colour) {
  float s = 0.0;
  mat3 g = mat3(1.0);
  for (int i = 0; i < NUM_DATASETS; ++i) {
    if (i == ds) {
      s = uEncoding[i].y;
      g = uGradWorldFromVoxel[i];
    }
  }
  vec3 gv = 0.5 * s * vec3(fetchRaw(ds, voxel + vec3(1, 0, 0)) - fetchRaw(ds, voxel - vec3(1, 0, 0)),
                           fetchRaw(ds, voxel + vec3(0, 1, 0)) - fetchRaw(ds, voxel - vec3(0, 1, 0)),
                           fetchRaw(ds, voxel + vec3(0, 0, 1)) - fetchRaw(ds, voxel - vec3(0, 0, 1)));
  vec3 gw = g * gv;
  float len = length(gw);
  if (len < 1e-9) return colour;
  vec3 n = -gw / len;
  vec3 v = -gDir;
  vec3 diffuse = vec3(0.0), specular = vec3(0.0);
  for (int l = 0; l < NUM_LIGHTS; ++l) {
    vec3 h = normalize(uLightDir[l] + v);
    diffuse += uLightColour[l] * abs(dot(n, uLightDir[l]));
    specular += uLightColour[l] * pow(abs(dot(n, h)), uPhong.w);
  }
  return colour * (uPhong.x + uPhong.y * diffuse) + uPhong.z * specular;
}
#endif

void composite(inout vec4 acc, vec3 rgb, float a) {
  acc.rgb += (1.0 - acc.a) * a * rgb;
  acc.a += (1.0 - acc.a) * a;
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

#ifdef ANY_SLICE
// One opaque sample at t: grey by window/level, the TF colour, or the label colour.
void sliceSample(int reg, float t, inout vec4 acc) {
  int ds = uDs[reg];
  vec3 voxel = toVoxel(ds, t);
  int flags = uFlags[reg];
  vec3 rgb;
#ifdef ANY_LABELS
  if ((flags & FLAG_LABELS) != 0) {
    rgb = classify(uTfIndex[reg], labelAt(ds, voxel), true).rgb;
  } else
#endif
  {
    float v = valueAt(ds, voxel);
    if ((flags & FLAG_SLICE_TF) != 0) {
      rgb = classify(uTfIndex[reg], v, false).rgb;
    } else {
      vec2 wl = uWindowLevel[reg];
      rgb = vec3(clamp((v - (wl.y - 0.5 * wl.x)) / wl.x, 0.0, 1.0));
    }
  }
  ++gSamples;
  composite(acc, rgb, 1.0);
}
#endif

bool brickEmpty(int reg, vec3 voxel, int ds, out float tExit) {
#ifdef SKIP_BRICKS
  if (uHasBricks[reg] != 0) {
    {
      ivec3 nb = uBrickInfo[reg].xyz;
      ivec3 b = clamp(ivec3(floor(voxel / 8.0)), ivec3(0), nb - 1);
      int byteIndex = uBrickInfo[reg].w + (b.z * nb.y + b.y) * nb.x + b.x;
      if (((brickBytes[byteIndex >> 2] >> (8 * (byteIndex & 3))) & 0xffu) != 0u) return false;
      // Leave the brick's cube [8b, 8b + 8) along the ray (in voxel space, same t).
      vec3 o = toVoxel(ds, 0.0);
      vec3 d = toVoxel(ds, 1.0) - o;
      vec2 span = slab(o, d, vec3(b) * 8.0, vec3(b) * 8.0 + 8.0);
      tExit = span.y;
      return true;
    }
  }
#endif
  tExit = 0.0;
  return false;
}

// Direct volume rendering over [a, b] with the reference's sample placement:
// n = max(1, ceil((b - a) / step)) samples at a + (k + 0.5) (b - a) / n.
// Chromadepth measures u over [chromaLo, chromaHi] of the region's depth.
void march(int reg, float a, float b, float chromaLo, float chromaHi, inout vec4 acc) {
  int ds = uDs[reg];
  int tf = uTfIndex[reg];
  int flags = uFlags[reg];
  bool labels = (flags & FLAG_LABELS) != 0;
  float len = b - a;
  // The reference computes ceil(len / step - 1e-9) in double; in float a ratio within 1e-4 of an
  // integer is taken as that integer.
  int n = max(1, int(ceil(len / uStepMm - 1e-4)));
  float s = len / float(n);
  float expo = s / uOpacityRef;
  for (int k = 0; k < n; ++k) {
    float t = a + (float(k) + 0.5) * s;
    vec3 voxel = toVoxel(ds, t);
#ifdef SKIP_BRICKS
    float tExit;
    if (brickEmpty(reg, voxel, ds, tExit)) {
      // Next sample index whose position lies at or past the exit; never backwards. The float is
      // bounded before the int conversion (an exit at BIG, or NaN, would overflow it).
      float kf = (tExit - a) / s - 0.5;
      int next = kf < float(n) ? int(ceil(max(kf, 0.0))) : n;
      k = max(k, next - 1);
      continue;
    }
#endif
    float v;
#ifdef ANY_LABELS
    if (labels) v = labelAt(ds, voxel); else
#endif
    v = valueAt(ds, voxel);
    ++gSamples;
    vec4 c = classify(tf, v, labels);
    if (c.a <= 0.0) continue;
    float alpha = c.a >= 1.0 ? 1.0 : 1.0 - pow(1.0 - c.a, expo);
    vec3 rgb = c.rgb;
#ifdef ANY_SHADING
    if ((flags & FLAG_SHADING) != 0) rgb = shade(ds, voxel, rgb);
#endif
#ifdef ANY_CHROMA
    if ((flags & FLAG_CHROMA) != 0) {
      float u = chromaHi > chromaLo ? clamp((depthAt(reg, t) - chromaLo) / (chromaHi - chromaLo), 0.0, 1.0) : 0.0;
      rgb *= vec3(1.0 - u, 0.0, u);
    }
#endif
    composite(acc, rgb, alpha);
    if (done(acc)) return;
  }
}

// Where a region samples: its segment within its dataset's box (and the context clip).
vec2 pieceRange(int reg, float a, float b) {
  int ds = uDs[reg];
  vec3 o = toVoxel(ds, 0.0);
  vec3 d = toVoxel(ds, 1.0) - o;
  vec3 dims = vec3(0.0);
  for (int i = 0; i < NUM_DATASETS; ++i) {
    if (i == ds) dims = uDims[i];
  }
  vec2 box = slab(o, d, vec3(-0.5), dims - 0.5);
  a = max(a, box.x);
  b = min(b, box.y);
#ifdef HAS_CLIP
  if (reg == CONTEXT) {
    vec2 c = intersectUnit(uClipUnitFromWorld, uClipShape);
    a = max(a, c.x);
    b = min(b, c.y);
  }
#endif
  return vec2(a, b);
}

// Renders region `reg` over the ray segment [a, b] into acc.
void renderPiece(int reg, float a, float b, inout vec4 acc) {
  int mode = uMode[reg];
  if (mode == MODE_HIDDEN) {
#ifndef SKIP_SEGMENTS
    // Measurement baseline: march the hidden piece like a visible one and throw the result away.
    vec2 r = pieceRange(reg, a, b);
    if (r.y > r.x) {
      vec4 scratch = vec4(0.0);
      march(reg, r.x, r.y, 0.0, 1.0, scratch);
      acc.a += 0.0 * scratch.a;
    }
#endif
    return;
  }
  vec2 r = pieceRange(reg, a, b);
  if (!(r.y > r.x)) return;
  a = r.x;
  b = r.y;
  if (mode == MODE_VOLUME) {
    march(reg, a, b, 0.0, 1.0, acc);
    return;
  }
#ifdef ANY_SLICE
  if (mode == MODE_SLICE) {
    float ts = planeT(reg, uSliceParams[reg].x);
    if (ts >= a && ts < b) sliceSample(reg, ts, acc);
    return;
  }
  // Sub-volume: volume between the planes, then the back plane's grey slice.
  float front = uSliceParams[reg].y, back = uSliceParams[reg].z;
  float tf = planeT(reg, front), tb = planeT(reg, back);
  float lo, hi;
  if (tf >= BIG || tb >= BIG) {
    float dep = depthAt(reg, 0.0);
    bool inside = dep >= front && dep <= back;
    lo = inside ? a : BIG;
    hi = inside ? b : -BIG;
  } else {
    lo = max(a, min(tf, tb));
    hi = min(b, max(tf, tb));
  }
  if (hi > lo) march(reg, lo, hi, front, back, acc);
  if (done(acc)) return;
  if (tb < BIG && tb >= a && tb < b) sliceSample(reg, tb, acc);
#endif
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

// One call site of renderPiece: with a second one (for the context piece of trace segments)
// Mesa 22.3 llvmpipe rendered rays that never met a trace solid without their context colour.
void renderSegment(int reg, float a, float b, inout vec4 acc) {
#ifdef HAS_TRACE
  // A trace segment: context and trace each over the piece on their own, then eq. 4.1 / 4.2.
  bool trace = reg == TRACE;
  vec4 parts[2] = vec4[2](vec4(0.0), vec4(0.0));
  for (int pass = 0; pass < (trace ? 2 : 1); ++pass) {
    int pr = trace ? (pass == 0 ? CONTEXT : TRACE) : reg;
    vec4 piece = trace ? vec4(0.0) : acc;
    gOuterA = trace ? acc.a : 0.0;
    renderPiece(pr, a, b, piece);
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
  renderPiece(reg, a, b, acc);
#endif
}

vec4 traceRay() {
  vec4 acc = vec4(0.0);
#if defined(HAS_FOCUS) || defined(HAS_TRACE) || defined(HAS_SCULPT)
  // Every solid the ray crosses (t >= 0), then a walk over the sorted end points: between two
  // consecutive end points the region is the highest-precedence region containing the midpoint
  // (exact union: a membership test, no accumulated parity), and equal neighbours merge into the
  // maximal segments of regions.h segmentRay().
  vec2 hit[MAX_HITS];
  int hitRegion[MAX_HITS];
  int nh = 0;
  for (int i = 0; i < uNumSolids && nh < MAX_HITS; ++i) {
    vec2 h = intersectUnit(solids[i].unitFromWorld, solids[i].shapeRegion.x);
    h.x = max(h.x, 0.0);
    if (h.y > h.x) {
      hit[nh] = h;
      hitRegion[nh] = solids[i].shapeRegion.y;
      ++nh;
    }
  }
  float t = 0.0, segStart = 0.0;
  int segRegion = -1;
#ifdef SCULPT_PARITY
  float parity = 0.0;
#endif
  for (int guard = 0; guard <= 2 * MAX_HITS + 1; ++guard) {
    float next = BIG;
    for (int i = 0; i < nh; ++i) {
      if (hit[i].x > t) next = min(next, hit[i].x);
      if (hit[i].y > t) next = min(next, hit[i].y);
    }
#ifdef SCULPT_PARITY
    // The dissertation's parity: +c at each front face, -c at each back face (entries first).
    for (int i = 0; i < nh; ++i) {
      if (hitRegion[i] == SCULPT && hit[i].x == t) parity += uSculptC;
    }
    for (int i = 0; i < nh; ++i) {
      if (hitRegion[i] == SCULPT && hit[i].y == t) parity -= uSculptC;
    }
#endif
    float mid = next >= BIG ? t + 1.0 : 0.5 * (t + next);
    int r = CONTEXT;
    for (int i = 0; i < nh; ++i) {
#ifdef SCULPT_PARITY
      if (hitRegion[i] == SCULPT) continue;
#endif
      if (hit[i].x <= mid && mid <= hit[i].y) r = max(r, hitRegion[i]);
    }
#ifdef SCULPT_PARITY
    if (parity > 0.0) r = max(r, SCULPT);
#endif
    if (r != segRegion) {
      if (segRegion >= 0 && t > segStart) renderSegment(segRegion, segStart, t, acc);
      segRegion = r;
      segStart = t;
    }
    if (next >= BIG || done(acc)) break;
    t = next;
  }
  if (!done(acc)) renderSegment(segRegion, segStart, BIG, acc);
#else
  renderSegment(CONTEXT, 0.0, BIG, acc);
#endif
  return acc;
}

void main() {
#ifdef LR_COMPUTE
  ivec2 px = ivec2(gl_GlobalInvocationID.xy);
  if (px.x >= uSize.x || px.y >= uSize.y) return;
#else
  ivec2 px = ivec2(gl_FragCoord.xy);
#endif
  // Image row 0 is the top row; GL row 0 is the bottom one.
  float x = float(px.x) + 0.5, y = float(uSize.y - 1 - px.y) + 0.5;
  float u = 2.0 * x / float(uSize.x) - 1.0, v = 1.0 - 2.0 * y / float(uSize.y);
  if (uOrtho != 0) {
    gOrigin = uEye + u * uRight + v * uUp;
    gDir = uForward;
  } else {
    gOrigin = uEye;
    gDir = normalize(u * uRight + v * uUp + uForward);
  }
  vec4 acc = traceRay();
  atomicAdd(sampleCount, gSamples);
  vec4 outColour = vec4(acc.rgb + (1.0 - acc.a) * uBackground, 1.0);
#ifdef LR_COMPUTE
  imageStore(uOut, px, outColour);
#else
  fragColor = outColour;
#endif
}
