// The GL raycaster: one ray per pixel through the framework's regions, mirroring the CPU
// reference (renderer/core/renderer.h states the contract; regions.h the segmentation).
//
// One source for both stages: LR_COMPUTE selects a compute shader (8x8 work groups writing an
// rgba8 image), otherwise a fragment shader over a full-screen triangle. This file holds the
// interface (uniforms, buffers) and main(); the rest is in parts it includes
// (renderer/gl/shader_source.h assembles them): raycast_geometry.glsl (intersections, depth
// frames), raycast_region.glsl (the region block, compositing, shading), raycast_walk.glsl (the
// unions and the walk along the ray) and, from it, raycast_sculpt_field.glsl (the carved field).
// Functions doing what a function of the reference does carry its name (intersectSolid,
// intersectAabb, integrate, march, shade, traceWeight, trace).
//
// Specialisation. llvmpipe runs 8 lanes in lockstep under execution masks: code inside an `if`
// that no lane takes can still run (masked), so a per-sample chain of branches over datasets,
// transfer functions or modes costs as much as executing all of them. Hence nothing per sample is
// selected at run time: each block between "@region begin" and "@region end" is instantiated by
// the C++ side (renderer/gl/variant_plan.h variantSource()) once per region the frame samples, at
// most kMaxRegions, with @R replaced by the region (0 context .. 3 focus, 4.. the shown lenses:
// other users' lenses, each with its owner's focus assignment), @D by its dataset slot and @T by
// its transfer-function slot, and every per-region choice is a #define:
//   R<r>_MODE      0 volume, 1 slice, 2 sub-volume, 3 hidden (marched only for measurement)
//   R<r>_SHADE, R<r>_LABELS, R<r>_CHROMA, R<r>_SLICE_TF, R<r>_BRICKS   0 or 1
// Per dataset slot: D<d>_GRADIENT 1 when the slot's texture is the shading texel (voxel gradient
// in rgb, scalar in a; renderer/gl/volume_texture.h), 0 for the plain scalar texture (shading, if
// any, by six central-difference fetches: the measurement baseline).
// Frame-wide variants:
//   NUM_DATASETS, NUM_TFS, NUM_LIGHTS, NUM_REGIONS (4 + shown lenses), NUM_SHOWN (shown lenses,
//   regions 4 .. 3 + NUM_SHOWN, at most 8; HAS_FOCUS is defined with them), HAS_FOCUS, HAS_TRACE,
//   HAS_SCULPT, HAS_CLIP, SCULPT_PARITY,
//   ANY_SHADING, SHININESS_INT (an integer shininess, compiled in), REGION_MASK (debug output),
//   MAX_UNION (pieces of the trace or sculpt union along one ray), MAX_HITS (raw sculpt hits of
//   the parity baseline), SCULPT_FIELD (the sculpt union from the carved field)

#ifdef LR_COMPUTE
layout(local_size_x = 8, local_size_y = 8) in;
layout(rgba8, binding = 0) writeonly uniform image2D uOut;
#else
out vec4 fragColor;
#endif

const int CONTEXT = 0, TRACE = 1, SCULPT = 2, FOCUS = 3;
const int SHAPE_BOX = 0, SHAPE_CYLINDER = 1, SHAPE_SPHERE = 2;
const float BIG = 1e30;

// Camera: ray = origin + t * normalize(direction), t in world mm (camera.h pixelRay()).
uniform ivec2 uSize;
uniform ivec2 uOrigin;  // fragment path: the image's lower left corner in the framebuffer
uniform ivec2 uDispatchRows;  // compute path: the GL rows (bottom up) drawn, [low, high)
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
// Arrays are only ever indexed by constants (the instantiated @D).
uniform sampler3D uVol[NUM_DATASETS];
uniform mat4 uVoxelFromWorld[NUM_DATASETS];
uniform vec3 uDims[NUM_DATASETS];
uniform vec2 uEncoding[NUM_DATASETS];      // (offset, scale) of the scalar
uniform vec2 uGradEncoding[NUM_DATASETS];  // voxel gradient = offset + scale * fetched.rgb
uniform float uGradZero[NUM_DATASETS];     // |voxel gradient| below this is zero (half a quantum)

// Transfer functions: piecewise tables with knots at texel centres, looked up at
// clamp(value * map.x + map.y, map.z, map.w); label tables indexed by (id - domain.x), with
// uTfOther for ids outside.
uniform sampler1D uTf[NUM_TFS];
uniform vec4 uTfMap[NUM_TFS];
uniform vec2 uTfDomain[NUM_TFS];
uniform vec4 uTfOther[NUM_TFS];

// Region parameters, indexed by region (CONTEXT..FOCUS, then the shown lenses).
uniform vec4 uDepthPlane[NUM_REGIONS];   // depth fraction of a world point p: dot(xyz, p) + w
uniform vec3 uSliceParams[NUM_REGIONS];  // (slice depth, sub-volume front, sub-volume back), front <= back
uniform vec2 uWindowLevel[NUM_REGIONS];
// Brick masks, one byte per 8^3 brick (x fastest), 1 where the region's TF may show something;
// all regions' masks packed into one buffer. uBrickInfo[r] = (bricks x, y, z, byte offset).
layout(std430, binding = 3) readonly buffer Bricks { uint brickBytes[]; };
uniform ivec4 uBrickInfo[NUM_REGIONS];

#if defined(HAS_FOCUS) || defined(HAS_TRACE) || defined(HAS_SCULPT)
struct SolidGpu {
  mat4 unitFromWorld;  // world -> the solid's unit frame (local / (size / 2))
  ivec4 shapeRegion;   // (shape, region, -, -)
};
layout(std430, binding = 1) readonly buffer Solids { SolidGpu solids[]; };
// Screen tiles -> solids that may cover them (renderer/gl/solid_tiles.h): tileData[2 t], [2 t + 1]
// = offset and count of tile t's solid indices in tileData. uTiles = (tile size, tiles in x).
layout(std430, binding = 4) readonly buffer SolidTiles { uint tileData[]; };
uniform ivec2 uTiles;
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
ivec2 gPixel;  // GL pixel coordinates of the ray (y up)
uint gSamples = 0u;
float gOuterA = 0.0;  // opacity in front of a piece composited on its own (trace blending)

// The reference's early termination: the ray's opacity including the piece being integrated.
bool done(vec4 acc) { return gOuterA + (1.0 - gOuterA) * acc.a >= uEarly; }

#include "raycast_geometry.glsl"

#include "raycast_region.glsl"

#include "raycast_walk.glsl"

void main() {
#ifdef LR_COMPUTE
  // llvmpipe runs 8 consecutive invocations of a row in lockstep: remap them to a compact 4x2
  // pixel block (neighbouring rays skip and terminate together).
  uint li = gl_LocalInvocationIndex;
  ivec2 px = ivec2(gl_WorkGroupID.xy) * 8 +
             ivec2(int((li & 3u) | (((li >> 3) & 1u) << 2)), int(((li >> 2) & 1u) | ((li >> 4) << 1)));
  px.y += uDispatchRows.x;
  if (px.x >= uSize.x || px.y >= uDispatchRows.y) return;
#else
  ivec2 px = ivec2(gl_FragCoord.xy) - uOrigin;
#endif
  gPixel = px;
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
#ifdef ANY_SHADING
  for (int l = 0; l < NUM_LIGHTS; ++l) gHalf[l] = normalize(uLightDir[l] - gDir);
#endif
  vec4 acc = trace();
  atomicAdd(sampleCount, gSamples);
  vec4 outColour = vec4(acc.rgb + (1.0 - acc.a) * uBackground, 1.0);
#ifdef REGION_MASK
  outColour = vec4(float(gRegionMask) / 255.0, 0.0, 0.0, 1.0);
#endif
#ifdef LR_COMPUTE
  imageStore(uOut, px, outColour);
#else
  fragColor = outColour;
#endif
}
