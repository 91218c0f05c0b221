// The walk along a ray (part of raycast.glsl): the solids' intervals merged into the trace and
// sculpt unions, then the sorted end points walked into the maximal segments of regions.h
// segmentRay(), each handed to renderSegment() (raycast_region.glsl) as the reference's trace()
// hands them to integrate().

#if defined(HAS_FOCUS) || defined(HAS_TRACE) || defined(HAS_SCULPT)
// The ray's trace and sculpt unions as sorted, disjoint closed intervals (index 0 trace, 1
// sculpt), each exact over [pass start, gFrontier[which]). Each solid's interval is merged in as
// it is found: one intersection per solid and no per-ray list of all hits. A union that would hold
// more than MAX_UNION pieces drops its farthest piece and moves its frontier to that piece's start
// (what lies before the frontier stays exact; later intervals past it are ignored); trace()
// walks up to the frontier and then runs another pass over the solids from there. So a ray may
// cross any number of pieces, each MAX_UNION more costing one more pass (docs/sculpting.md).
vec2 gUnion[2][MAX_UNION];
int gUnionCount[2] = int[2](0, 0);
float gFrontier[2] = float[2](BIG, BIG);

void unionInsert(int which, vec2 h) {
  if (h.x >= gFrontier[which]) return;
  vec2 merged[MAX_UNION + 1];
  int w = 0;
  bool placed = false;
  int n = gUnionCount[which];
  for (int i = 0; i < n; ++i) {
    vec2 c = gUnion[which][i];
    if (c.y < h.x) {
      merged[w++] = c;
    } else if (c.x > h.y) {
      if (!placed) merged[w++] = h;
      placed = true;
      merged[w++] = c;
    } else {
      // Overlapping or touching (closed intervals: a shared end point joins them).
      h = vec2(min(h.x, c.x), max(h.y, c.y));
    }
  }
  if (!placed) merged[w++] = h;
  if (w > MAX_UNION) {
    gFrontier[which] = merged[MAX_UNION].x;
    w = MAX_UNION;
  }
  for (int i = 0; i < w; ++i) gUnion[which][i] = merged[i];
  gUnionCount[which] = w;
}

bool inUnion(int which, float t) {
  for (int i = 0; i < gUnionCount[which]; ++i) {
    if (gUnion[which][i].x <= t && t <= gUnion[which][i].y) return true;
  }
  return false;
}
#endif

#ifdef NUM_SHOWN
// The shown lenses' intervals along the ray (empty: missed), in precedence order.
vec2 gShown[NUM_SHOWN];

// The nearest shown-lens end point after t, or `next` when that is nearer.
float shownNext(float t, float next) {
  for (int k = 0; k < NUM_SHOWN; ++k) {
    if (gShown[k].x > t) next = min(next, gShown[k].x);
    if (gShown[k].y > t) next = min(next, gShown[k].y);
  }
  return next;
}

// The region of the first shown lens containing t (FOCUS + 1 + its index), or -1.
int shownAt(float t) {
  for (int k = 0; k < NUM_SHOWN; ++k) {
    if (gShown[k].x <= t && t <= gShown[k].y) return FOCUS + 1 + k;
  }
  return -1;
}
#endif

#include "raycast_sculpt_field.glsl"

vec4 trace() {
  vec4 acc = vec4(0.0);
#if defined(HAS_FOCUS) && !defined(HAS_TRACE) && !defined(HAS_SCULPT) && !defined(NUM_SHOWN)
  // Focus only: the maximal segments are context, focus, context. A loop of three constant passes
  // (unrolled: each call site knows its region) instead of the general walk, whose union code
  // llvmpipe would run masked even with no union.
  // The focus is solids[0] (gl_raycaster.cpp adds it first).
  vec2 focus = intersectSolid(solids[0].unitFromWorld, solids[0].shapeRegion.x);
  focus.x = max(focus.x, 0.0);
  bool hasFocus = focus.y > focus.x;
  for (int s = 0; s < 3; ++s) {
    float a = s == 0 ? 0.0 : (s == 1 ? focus.x : focus.y);
    float b = s == 0 ? focus.x : (s == 1 ? focus.y : BIG);
    if (!hasFocus) {
      a = s == 0 ? 0.0 : BIG;
      b = s == 0 ? BIG : -BIG;
    }
    if (b > a) renderSegment(s == 1 ? FOCUS : CONTEXT, a, b, acc);
    if (done(acc)) break;
  }
#elif defined(HAS_FOCUS) || defined(HAS_TRACE) || defined(HAS_SCULPT)
  // The focus interval, the trace and sculpt unions (t >= 0), then a walk over their sorted end
  // points: between two consecutive end points the region is the highest-precedence region
  // containing the midpoint, and equal neighbours merge into the maximal segments of regions.h
  // segmentRay().
  vec2 focus = vec2(BIG, -BIG);
  float t = 0.0, segStart = 0.0;
  int segRegion = -1;
#ifdef NUM_SHOWN
  for (int k = 0; k < NUM_SHOWN; ++k) gShown[k] = vec2(BIG, -BIG);
#endif
#ifdef SCULPT_PARITY
  // The dissertation's baseline keeps the raw sculpt hits (at most MAX_HITS per ray).
  vec2 hit[MAX_HITS];
  int nh = 0;
  float parity = 0.0;
#endif
  // This pixel's tile: only its solids can meet the ray.
  ivec2 tilePx = gPixel / uTiles.x;
  int tile = tilePx.y * uTiles.y + tilePx.x;
  uint tileOffset = tileData[2 * tile], tileCount = tileData[2 * tile + 1];
  // Passes (unionInsert()): each gathers the unions from t on and walks them up to the nearer
  // frontier; the open segment carries over, so a pass boundary never splits a segment.
  for (int pass = 0; ; ++pass) {
  float tStart = t;
  gUnionCount = int[2](0, 0);
  gFrontier = float[2](BIG, BIG);
  for (uint k = 0u; k < tileCount; ++k) {
    int i = int(tileData[tileOffset + k]);
    vec2 h = intersectSolid(solids[i].unitFromWorld, solids[i].shapeRegion.x);
    h.x = max(h.x, tStart);
    if (!(h.y > h.x)) continue;
    int reg = solids[i].shapeRegion.y;
#ifdef NUM_SHOWN
    if (reg > FOCUS) {
      gShown[reg - FOCUS - 1] = h;
      continue;
    }
#endif
    if (reg == FOCUS) {
      focus = h;
    } else if (reg == TRACE) {
      unionInsert(0, h);
    } else {
#ifdef SCULPT_PARITY
      if (pass == 0 && nh < MAX_HITS) hit[nh++] = h;
#else
      unionInsert(1, h);
#endif
    }
  }
#ifdef SCULPT_FIELD
  fieldIntervals(tStart);
#endif
  float frontier = min(gFrontier[0], gFrontier[1]);
  for (int guard = 0; guard <= 4 * MAX_UNION + 2 * MAX_HITS + 2 * (NUM_REGIONS - 4) + 4; ++guard) {
    float next = frontier;
    if (focus.x > t) next = min(next, focus.x);
    if (focus.y > t) next = min(next, focus.y);
#ifdef NUM_SHOWN
    next = shownNext(t, next);
#endif
    for (int w = 0; w < 2; ++w) {
      for (int i = 0; i < gUnionCount[w]; ++i) {
        if (gUnion[w][i].x > t) next = min(next, gUnion[w][i].x);
        if (gUnion[w][i].y > t) next = min(next, gUnion[w][i].y);
      }
    }
#ifdef SCULPT_PARITY
    for (int i = 0; i < nh; ++i) {
      if (hit[i].x > t) next = min(next, hit[i].x);
      if (hit[i].y > t) next = min(next, hit[i].y);
    }
    // The dissertation's parity: +c at each front face, -c at each back face (entries first).
    for (int i = 0; i < nh; ++i) {
      if (hit[i].x == t) parity += uSculptC;
    }
    for (int i = 0; i < nh; ++i) {
      if (hit[i].y == t) parity -= uSculptC;
    }
#endif
    float mid = next >= BIG ? t + 1.0 : 0.5 * (t + next);
    int r = CONTEXT;
    if (focus.x <= mid && mid <= focus.y) {
      r = FOCUS;
    } else {
#ifdef SCULPT_PARITY
      bool inSculpt = parity > 0.0;
#else
      bool inSculpt = inUnion(1, mid);
#endif
      if (inSculpt) r = SCULPT; else if (inUnion(0, mid)) r = TRACE;
    }
#ifdef NUM_SHOWN
    // Shown lenses rank below the own lens, above sculpt and trace (regions.h segmentRay()).
    int shown = r == FOCUS ? -1 : shownAt(mid);
    if (shown >= 0) r = shown;
#endif
    if (r != segRegion) {
      if (segRegion >= 0 && t > segStart) renderSegment(segRegion, segStart, t, acc);
      segRegion = r;
      segStart = t;
    }
    if (next >= BIG || done(acc)) break;
    t = next;
    if (t >= frontier) break;
  }
  if (!(t >= frontier) || done(acc)) break;
  }
  if (!done(acc)) renderSegment(segRegion, segStart, BIG, acc);
#else
  renderSegment(CONTEXT, 0.0, BIG, acc);
#endif
  return acc;
}
