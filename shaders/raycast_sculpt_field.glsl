// The sculpt union from the carved field (part of raycast.glsl, SCULPT_FIELD): the sphere-traced
// alternative to intersecting every saved sculpt solid (renderer/gl/sculpt_field.h).

#ifdef SCULPT_FIELD
// The carved field (renderer/gl/sculpt_field.h): a grid in the context's voxel space holding, per
// node, min over saved solids of a 1-Lipschitz lower bound of the signed distance in mm (negative
// inside), clamped. Its trilinear interpolant is within uFieldMarginMm (half the cell diagonal,
// plus the filter weights' rounding) of it, so stepping by |f| - margin never crosses the surface
// unseen; closer than that the ray steps by uFieldMinStepMm; a sign change is bracketed within
// uFieldMinStepMm, bisected to an eighth of it and placed by the secant (bound: sculpt_field.h).
uniform sampler3D uField;
uniform mat4 uFieldFromWorld;   // world -> field texture coordinates [0, 1]^3 over the grid box
uniform vec3 uFieldBoxLo, uFieldBoxHi;  // the grid box in texture coordinates (inner half texels)
uniform float uFieldMarginMm, uFieldMinStepMm;

float fieldAt(vec3 tc0, vec3 dtc, float t) { return textureLod(uField, tc0 + t * dtc, 0.0).r; }

// The sculpt union's pieces from tFrom on (a pass of trace()), up to the union's frontier.
void fieldIntervals(float tFrom) {
  vec3 tc0 = (uFieldFromWorld * vec4(gOrigin, 1.0)).xyz;
  vec3 dtc = mat3(uFieldFromWorld) * gDir;
  vec2 box = intersectAabb(tc0, dtc, uFieldBoxLo, uFieldBoxHi);
  float t = max(box.x, tFrom), tEnd = box.y;
  if (!(tEnd > t)) return;
  float f = fieldAt(tc0, dtc, t);
  bool inside = f <= 0.0;
  float start = t;
  // One fetch per iteration (each texture fetch site costs llvmpipe much compile time): a step
  // from t, a short retake of a long step that ended across a sign change, or a bisection of the
  // bracket [a, b] of a sign change (active while b > a; a on the side of `inside`).
  bool retake = false;
  float a = 0.0, b = -1.0, fa = 0.0, fb = 0.0;
  for (int guard = 0; guard < 65536; ++guard) {
    bool bisecting = b > a;
    if (!bisecting && !(t < tEnd && t < gFrontier[1])) break;
    float step = retake ? uFieldMinStepMm : max(abs(f) - uFieldMarginMm, uFieldMinStepMm);
    float tn = bisecting ? 0.5 * (a + b) : min(t + step, tEnd);
    float fn = fieldAt(tc0, dtc, tn);
    bool inN = fn <= 0.0;
    if (bisecting) {
      if (inN == inside) {
        a = tn;
        fa = fn;
      } else {
        b = tn;
        fb = fn;
      }
    } else if (inN != inside && step > uFieldMinStepMm) {
      retake = true;  // sculpt_field.h: a long step stays on one side of the true union
      continue;
    } else {
      retake = false;
      if (inN != inside) {
        a = t;
        fa = f;
        b = tn;
        fb = fn;
      } else {
        t = tn;
        f = fn;
      }
    }
    if (b > a && b - a <= 0.125 * uFieldMinStepMm) {
      // The crossing: the secant inside the bracket; the walk goes on from the bracket's far end.
      float tc = a + (b - a) * clamp(fa / (fa - fb), 0.0, 1.0);
      if (inside) unionInsert(1, vec2(start, tc)); else start = tc;
      inside = !inside;
      t = b;
      f = fb;
      a = 0.0;
      b = -1.0;
    }
  }
  if (inside) unionInsert(1, vec2(start, tEnd));
}
#endif
