// The bird's-eye view's lens outlines, drawn by the viewer over the frame: the state message
// carries every lens (protocol/README.md), the server's bird's-eye frame shows the lenses'
// insides, and the viewer draws whose lens is where. A port of the GLFW client's
// client/outline.cpp: the same camera convention, palette, labels and segments in the same order.
// tests/web/outline_cases.json holds both to the same numbers (tests/client/outline_test.cpp for
// the client, tests/web/outline_cases.js for this module).
//
// Vectors are plain arrays: [x, y, z] in world millimetres, [x, y] in window pixels (x right,
// y down); quaternions are [w, x, y, z] as the state message gives them.

const STEPS = 32; // segments per circle or ellipse
const NEAR_MM = 1e-3; // perspective: a point nearer the eye plane than this is not drawn

const PALETTE = [
  [1.0, 0.55, 0.1, 1.0],
  [0.2, 0.8, 1.0, 1.0],
  [0.95, 0.3, 0.8, 1.0],
  [0.4, 1.0, 0.3, 1.0],
  [1.0, 0.95, 0.2, 1.0],
  [0.6, 0.5, 1.0, 1.0],
];

const DEFAULT_CAMERA = {
  orthographic: false,
  eye: [0, -400, 0],
  target: [0, 0, 0],
  up: [0, 0, 1],
  fovYDeg: 30,
  orthoHeightMm: 250,
};

// Small vector helpers.
const add = (a, b) => [a[0] + b[0], a[1] + b[1], a[2] + b[2]];
const sub = (a, b) => [a[0] - b[0], a[1] - b[1], a[2] - b[2]];
const mul = (a, b) => [a[0] * b[0], a[1] * b[1], a[2] * b[2]];
const scale = (a, s) => [a[0] * s, a[1] * s, a[2] * s];
const dot = (a, b) => a[0] * b[0] + a[1] * b[1] + a[2] * b[2];
const cross = (a, b) => [
  a[1] * b[2] - b[1] * a[2],
  a[2] * b[0] - b[2] * a[0],
  a[0] * b[1] - b[0] * a[1],
];
const normalize = (a) => scale(a, 1 / Math.sqrt(dot(a, a)));

// The rotation matrix of a unit quaternion [w, x, y, z], as rows, applied by rotate().
function quatMatrix([w, x, y, z]) {
  return [
    [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
    [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
    [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
  ];
}
const rotate = (m, v) => [dot(m[0], v), dot(m[1], v), dot(m[2], v)];

// Defensive readers of server JSON: a member of the wrong type reads as the default.
const isObject = (j) => j !== null && typeof j === 'object' && !Array.isArray(j);
const has = (j, k) => isObject(j) && Object.prototype.hasOwnProperty.call(j, k);
const isNumber = (v) => typeof v === 'number';

function vec3Of(j, k, d) {
  if (!has(j, k)) return d;
  const a = j[k];
  if (!Array.isArray(a) || a.length !== 3 || !a.every(isNumber)) return d;
  return [a[0], a[1], a[2]];
}
const numOf = (j, k, d) => (has(j, k) && isNumber(j[k]) ? j[k] : d);
const strOf = (j, k) => (has(j, k) && typeof j[k] === 'string' ? j[k] : '');
const isTrue = (j, k) => has(j, k) && j[k] === true;

function quatOf(j, k) {
  const identity = [1, 0, 0, 0];
  if (!has(j, k)) return identity;
  const a = j[k];
  if (!Array.isArray(a) || a.length !== 4 || !a.every(isNumber)) return identity;
  const l = Math.sqrt(a[0] * a[0] + a[1] * a[1] + a[2] * a[2] + a[3] * a[3]);
  return l > 0.5 ? a.map((c) => c / l) : identity;
}

// The colour of the i-th user of the state's list (a fixed palette, repeating), 0..1.
export function ownerColour(i) {
  const [r, g, b, a] = PALETTE[i % PALETTE.length];
  return { r, g, b, a };
}

// A camera as the state message gives it ("camera": projection, eye, target, up, fov_y_deg,
// ortho_height_mm); missing or malformed members take the client's defaults.
export function cameraFromJson(c) {
  const d = DEFAULT_CAMERA;
  return {
    orthographic: strOf(c, 'projection') === 'orthographic',
    eye: vec3Of(c, 'eye', d.eye),
    target: vec3Of(c, 'target', d.target),
    up: vec3Of(c, 'up', d.up),
    fovYDeg: numOf(c, 'fov_y_deg', d.fovYDeg),
    orthoHeightMm: numOf(c, 'ortho_height_mm', d.orthoHeightMm),
  };
}

// The window point [x, y] (x right, y down) of a world point in an image drawn at `rect`
// {x, y, w, h}, whose pixels have aspect `aspect` (the frame's width / height); null behind a
// perspective eye. The renderer's convention: view space x right, y up, looking along -z;
// u = -1 .. 1 left to right, v = 1 .. -1 top to bottom.
export function project(camera, world, aspect, rect) {
  // The view transform of a right-handed look-at.
  const f = normalize(sub(camera.target, camera.eye));
  const s = normalize(cross(f, camera.up));
  const u = cross(s, f);
  const p = [
    dot(s, world) - dot(s, camera.eye),
    dot(u, world) - dot(u, camera.eye),
    dot(f, camera.eye) - dot(f, world),
  ];
  let x;
  let y;
  if (camera.orthographic) {
    const hh = camera.orthoHeightMm * 0.5;
    x = p[0] / (hh * aspect);
    y = p[1] / hh;
  } else {
    if (p[2] > -NEAR_MM) return null;
    const th = Math.tan(camera.fovYDeg * (Math.PI / 180) * 0.5);
    x = p[0] / (-p[2] * th * aspect);
    y = p[1] / (-p[2] * th);
  }
  const out = [rect.x + (x + 1) * 0.5 * rect.w, rect.y + (1 - y) * 0.5 * rect.h];
  return Number.isFinite(out[0]) && Number.isFinite(out[1]) ? out : null;
}

// Points of the solid's outline in its unit frame (local / (size / 2)), as pairs.
function unitOutline(shape) {
  const s = [];
  // The circle cos t along axis a, sin t along axis b, at `fixedValue` along `fixedAxis` (if any).
  const ellipse = (a, b, fixedValue, fixedAxis) => {
    for (let i = 0; i < STEPS; ++i) {
      for (const k of [i, i + 1]) {
        const t = (2 * Math.PI * k) / STEPS;
        const p = [0, 0, 0];
        p[a] = Math.cos(t);
        p[b] = Math.sin(t);
        if (fixedAxis >= 0) p[fixedAxis] = fixedValue;
        s.push(p);
      }
    }
  };
  if (shape === 'sphere') {
    ellipse(0, 1, 0, -1);
    ellipse(1, 2, 0, -1);
    ellipse(2, 0, 0, -1);
  } else if (shape === 'cylinder') {
    ellipse(0, 1, -1, 2);
    ellipse(0, 1, 1, 2);
    for (const [x, y] of [[1, 0], [-1, 0], [0, 1], [0, -1]]) {
      s.push([x, y, -1], [x, y, 1]);
    }
  } else { // box
    for (let axis = 0; axis < 3; ++axis) {
      const a = (axis + 1) % 3;
      const b = (axis + 2) % 3;
      for (const u of [-1, 1]) {
        for (const v of [-1, 1]) {
          const p0 = [0, 0, 0];
          const p1 = [0, 0, 0];
          p0[a] = p1[a] = u;
          p0[b] = p1[b] = v;
          p0[axis] = -1;
          p1[axis] = 1;
          s.push(p0, p1);
        }
      }
    }
  }
  return s;
}

// The label: the name (else the id), who controls the lens, and whether any DOF is locked.
function labelOf(user, owner) {
  let label = strOf(user, 'name') || owner;
  const controller = strOf(user, 'controller');
  if (controller) label += ` <- ${controller}`;
  const locks = user.locks;
  if (isObject(locks)) {
    let locked = isTrue(locks, 'depth_only');
    for (const k of ['translation', 'rotation']) {
      if (Array.isArray(locks[k])) locked = locked || locks[k].some((b) => b === true);
    }
    if (locked) label += ' [locked]';
  }
  return label;
}

// The outlines of every enabled lens in `state` seen through the bird's-eye camera, for a frame
// of aspect `aspect` drawn at `rect`: [{owner, label, colour, segments, anchor, visible}], where
// segments are window points in pairs and anchor is the lens centre, projected (where the label
// goes; [0, 0] when not visible). A box draws its 12 edges, a cylinder its two end circles and
// four lines along its side, a sphere its three principal ellipses. A segment with an end behind
// a perspective eye is left out.
export function lensOutlines(state, aspect, rect) {
  const out = [];
  if (!has(state, 'users') || !Array.isArray(state.users) || !has(state, 'birdseye')) return out;
  const birdseye = state.birdseye;
  if (!has(birdseye, 'camera')) return out;
  const camera = cameraFromJson(birdseye.camera);
  state.users.forEach((user, i) => {
    if (!has(user, 'lens') || !isObject(user.lens)) return;
    const lens = user.lens;
    if (lens.enabled === false) return;
    const owner = strOf(user, 'id');
    const position = vec3Of(lens, 'position', [0, 0, 0]);
    const half = scale(vec3Of(lens, 'size', [10, 10, 10]), 0.5);
    const rotation = quatMatrix(quatOf(lens, 'orientation'));
    const world = (unit) => add(position, rotate(rotation, mul(unit, half)));
    const anchor = project(camera, position, aspect, rect);
    const segments = [];
    const unit = unitOutline(strOf(lens, 'shape'));
    for (let k = 0; k + 1 < unit.length; k += 2) {
      const a = project(camera, world(unit[k]), aspect, rect);
      const b = a && project(camera, world(unit[k + 1]), aspect, rect);
      if (a && b) segments.push(a, b);
    }
    out.push({
      owner,
      label: labelOf(user, owner),
      colour: ownerColour(i),
      segments,
      anchor: anchor || [0, 0],
      visible: anchor !== null,
    });
  });
  return out;
}

const css = ({ r, g, b, a }) =>
  `rgba(${Math.round(r * 255)}, ${Math.round(g * 255)}, ${Math.round(b * 255)}, ${a})`;

// Strokes each outline's segments `width` pixels wide in its owner's colour and, where its centre
// is in front of the camera, its label up and right of the centre on a dark box, as the client's
// appendOutlines places it.
export function drawOutlines(ctx, outlines, { width = 2, font = '12px sans-serif' } = {}) {
  const px = /(\d+(?:\.\d+)?)px/.exec(font);
  const fontPx = px ? Number(px[1]) : 12; // the label's height
  ctx.save();
  ctx.lineWidth = width;
  ctx.lineCap = 'butt';
  ctx.font = font;
  ctx.textBaseline = 'top';
  ctx.textAlign = 'left';
  for (const o of outlines) {
    if (o.segments.length >= 2) {
      ctx.beginPath();
      for (let k = 0; k + 1 < o.segments.length; k += 2) {
        ctx.moveTo(o.segments[k][0], o.segments[k][1]);
        ctx.lineTo(o.segments[k + 1][0], o.segments[k + 1][1]);
      }
      ctx.strokeStyle = css(o.colour);
      ctx.stroke();
    }
    if (o.visible) {
      const x = o.anchor[0] + 4;
      const y = o.anchor[1] - 4 - fontPx;
      ctx.fillStyle = 'rgba(0, 0, 0, 0.6)';
      ctx.fillRect(x - 2, y - 2, ctx.measureText(o.label).width + 4, fontPx + 4);
      ctx.fillStyle = css(o.colour);
      ctx.fillText(o.label, x, y);
    }
  }
  ctx.restore();
}
