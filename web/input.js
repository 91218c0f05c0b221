// The browser viewer's input layer: a pure mapping from keyboard, mouse and wheel events to
// protocol v1 messages (protocol/README.md), a port of the GLFW client's client/input.h and
// client/input.cpp (InputMapper, cycle, keyMapLines). No DOM, no socket: app.js feeds it events
// and sends what it returns. tests/web/input_cases.json is one table of cases that both this module
// (tests/web/input_cases.js) and the C++ mapper (tests/client/input_test.cpp) must map as listed,
// which holds the two to the same behaviour; change both sides together.
//
// Keys are KeyboardEvent.code strings (physical keys, like GLFW's US-layout key codes): 'KeyM',
// 'Digit1', 'Numpad9', 'BracketLeft', 'ArrowUp', 'Space', 'F1', ... Shift + BracketLeft is '{' as
// in the C++ (the shift bit of mods, not the character typed). Mouse buttons: 0 left, 1 right,
// 2 middle (GLFW's numbering: a DOM MouseEvent.button has right = 2, middle = 1; app.js converts).
//
// Continuous inputs (lens moves, slice scrolls, camera moves) accumulate and leave only through
// flush(), called once per displayed frame. Discrete actions (modes, presets, sculpt, trace,
// control) are returned at once. Messages are plain JSON objects with exactly the members
// protocol::toJson writes (absent optionals are left out: the server refuses unknown members);
// sequence numbers are the connection's business. Vectors are [x, y, z], quaternions [w, x, y, z].

export const MOD_SHIFT = 1;
export const MOD_CONTROL = 2;
export const MOD_ALT = 4;

// The wire's names (protocol::modeNames, protocol::shapeNames), in the order the keys cycle them.
export const MODE_NAMES = Object.freeze(['volume', 'slice', 'subvolume', 'hidden']);
export const SHAPE_NAMES = Object.freeze(['box', 'cylinder', 'sphere']);

// Tunables of the mapping (InputTuning; the key map states them).
export function defaultTuning() {
  return {
    wheelMmPerStep: 2.0, // one wheel notch moves the lens this far along its axis
    radPerPixel: 0.01, // Shift-drag (tilt) and Ctrl-drag (twist) rotation
    sliceStep: 0.05, // Up/Down: fraction of the lens depth per key press
    spanStepS: 0.5, // [ and ]: trace span (Shift: the slice history's)
    wUserStep: 0.1, // - and =: trace weight w_user (Shift: wUserFineStep)
    wUserFineStep: 0.01,
    planeStep: 0.05, // numeric pad 9/3 and 8/2: the sub-volume's front and back plane
    sizeStep: 0.1, // , and .: the lens 10 % smaller / larger
    orbitRadPerPixel: 0.005, // right drag: the camera about its target
    orbitKeyRad: 0.05, // Ctrl + arrows
    zoomPerPixel: 0.005, // Shift + right drag: distance (or view height) x e^(dy k)
    zoomKeyFactor: 0.9, // Ctrl + Shift + up / down
  };
}

// A view's camera as the state gives it (ViewCameraState).
function defaultCamera() {
  return {
    orthographic: false,
    eye: [0.0, -400.0, 0.0],
    target: [0.0, 0.0, 0.0],
    up: [0.0, 0.0, 1.0],
    fovYDeg: 30.0,
    orthoHeightMm: 250.0,
  };
}

// What the mapping needs to know about the session (InputContext, with its defaults).
export function emptyContext() {
  return {
    selfId: '', // this user's id ('' before welcome)
    role: '',
    userIds: [], // every user with a lens (state order), self included
    presets: [], // welcome "presets"
    viewNames: [], // the views this client can switch between
    // The acted-on lens (the target's, or one's own) and the shown view's camera.
    lensOrientation: [1.0, 0.0, 0.0, 0.0],
    cameraRight: [1.0, 0.0, 0.0],
    cameraUp: [0.0, 0.0, 1.0],
    mmPerPixel: 0.25, // of the shown view at the viewer's size
    // The shown view's camera, the view as a camera message names it ('self', 'birdseye' or a
    // user id), and the camera it had when this client first saw it (null: none).
    camera: defaultCamera(),
    cameraView: 'self',
    initialCamera: null,
    lensShape: 'cylinder', // the acted-on lens's shape and size (mm)
    lensSizeMm: [20.0, 20.0, 40.0],
    focusMode: 'volume',
    contextMode: 'volume',
    sculptMode: 'hidden', // the sculpted region's mode (hidden: carved out)
    focusChromadepth: false,
    focusSubvolume: [0.0, 1.0], // front and back plane (fractions of the lens depth)
    traceEnabled: true,
    tracePaused: false,
    traceDistanceWeight: true,
    traceSpanS: 3.0,
    traceWUser: 0.5,
    sliceSpanS: 2.0, // the slice history's span (the sub-volume from history)
    controlsTarget: false, // this user holds control of the target's lens
  };
}

// ---- The little vector and quaternion math the mapping needs (glm's formulas). ----

function add(a, b) {
  return [a[0] + b[0], a[1] + b[1], a[2] + b[2]];
}
function sub(a, b) {
  return [a[0] - b[0], a[1] - b[1], a[2] - b[2]];
}
function scale(a, s) {
  return [a[0] * s, a[1] * s, a[2] * s];
}
function dot(a, b) {
  return a[0] * b[0] + a[1] * b[1] + a[2] * b[2];
}
function cross(a, b) {
  return [a[1] * b[2] - b[1] * a[2], a[2] * b[0] - b[2] * a[0], a[0] * b[1] - b[0] * a[1]];
}
function length(a) {
  return Math.sqrt(dot(a, a));
}
function normalize(a) {
  return scale(a, 1.0 / length(a));
}
// std::clamp (min(max(v, lo), hi)).
function clamp(v, lo, hi) {
  const m = v < lo ? lo : v;
  return hi < m ? hi : m;
}
function clampVec(a, lo, hi) {
  return [clamp(a[0], lo, hi), clamp(a[1], lo, hi), clamp(a[2], lo, hi)];
}
function isZero(a) {
  return a[0] === 0 && a[1] === 0 && a[2] === 0;
}
// A unit quaternion [w, x, y, z] turning by `angle` about the unit vector `axis`.
function angleAxis(angle, axis) {
  const s = Math.sin(angle * 0.5);
  return [Math.cos(angle * 0.5), axis[0] * s, axis[1] * s, axis[2] * s];
}
function conjugate(q) {
  return [q[0], -q[1], -q[2], -q[3]];
}
// q * v (glm: v + 2 (w (u x v) + u x (u x v)), u the vector part).
function rotate(q, v) {
  const u = [q[1], q[2], q[3]];
  const uv = cross(u, v);
  const uuv = cross(u, uv);
  return add(v, scale(add(scale(uv, q[0]), uuv), 2.0));
}

function copyCamera(c) {
  return {
    orthographic: c.orthographic,
    eye: c.eye.slice(),
    target: c.target.slice(),
    up: c.up.slice(),
    fovYDeg: c.fovYDeg,
    orthoHeightMm: c.orthoHeightMm,
  };
}
function sameVec(a, b) {
  return a.length === b.length && a.every((x, i) => x === b[i]);
}
function sameCamera(a, b) {
  return (
    a.orthographic === b.orthographic &&
    sameVec(a.eye, b.eye) &&
    sameVec(a.target, b.target) &&
    sameVec(a.up, b.up) &&
    a.fovYDeg === b.fovYDeg &&
    a.orthoHeightMm === b.orthoHeightMm
  );
}

// Cycles through `list` from `current` by `step` (wrapping); the first entry when `current` is not
// in it; '' for an empty list.
export function cycle(list, current, step) {
  if (list.length === 0) return '';
  const i = list.indexOf(current);
  if (i < 0) return list[0];
  const n = list.length;
  return list[(i + (step % n) + n) % n];
}

// A message member 'target' only for another user's lens (none: the sender's own).
function withTarget(type, target, members) {
  const m = { type };
  if (target !== undefined) m.target = target;
  return Object.assign(m, members);
}

const ARROWS = new Set(['ArrowLeft', 'ArrowRight', 'ArrowUp', 'ArrowDown']);
const DIGITS = ['Digit1', 'Digit2', 'Digit3', 'Digit4', 'Digit5', 'Digit6', 'Digit7', 'Digit8',
  'Digit9'];

export class InputMapper {
  constructor(tuning = undefined) {
    this._tuning = Object.assign(defaultTuning(), tuning || {});
    this._target = '';
    this._leftDown = false;
    this._lastCursor = null; // [x, y]
    this._pendingTranslate = [0.0, 0.0, 0.0]; // lens frame, mm
    this._pendingRotate = [0.0, 0.0, 0.0]; // lens axes, rad
    this._pendingSlice = 0.0;
    this._presetIndex = -1; // the preset last chosen with P (-1: none yet)
    this._viewIndex = 0;
    // Camera manipulation: the camera this client is moving, kept while the state shows it or one
    // this client sent, and taken from the state again when someone else moved it or another view
    // is shown.
    this._rightDown = false;
    this._camera = null;
    this._baseline = defaultCamera(); // the state's camera when _camera was taken from it
    this._cameraView = '';
    this._sentCameras = []; // the last few this client sent
    this._cameraDirty = false;
  }

  // The lens acted on: '' (one's own) or another user's id, chosen with the number keys.
  get target() {
    return this._target;
  }
  // The same as a message names it (undefined: one's own lens).
  messageTarget() {
    return this._target === '' ? undefined : this._target;
  }
  get tuning() {
    return this._tuning;
  }
  // The index in the context's viewNames of the view shown (V cycles from it).
  setViewIndex(index) {
    this._viewIndex = index;
  }

  _cameraFor(ctx) {
    const sentByUs = this._sentCameras.some((c) => sameCamera(c, ctx.camera));
    if (
      this._camera === null ||
      this._cameraView !== ctx.cameraView ||
      !(sameCamera(ctx.camera, this._baseline) || sameCamera(ctx.camera, this._camera) || sentByUs)
    ) {
      this._camera = copyCamera(ctx.camera);
      this._baseline = copyCamera(ctx.camera);
      this._cameraView = ctx.cameraView;
      this._sentCameras = [];
    }
    return this._camera;
  }

  _orbit(yaw, pitch) {
    const c = this._camera;
    const offset = sub(c.eye, c.target);
    if (length(offset) < 1e-9 || length(c.up) < 1e-9) return;
    const up = normalize(c.up);
    const right = cross(scale(offset, -1), up);
    if (length(right) < 1e-9) return;
    // A turntable: about the camera's up (around the target), then about its right (from above or
    // below), short of looking along the up axis, so the horizon stays level.
    const turned = rotate(angleAxis(yaw, up), offset);
    const tilted = rotate(angleAxis(pitch, normalize(cross(scale(turned, -1), up))), turned);
    const along = Math.abs(dot(normalize(tilted), up));
    c.eye = add(c.target, along < 0.995 ? tilted : turned);
    this._cameraDirty = true;
  }

  _pan(dxPixels, dyPixels, mmPerPixel) {
    const c = this._camera;
    const fwd = sub(c.target, c.eye);
    const right = cross(fwd, c.up);
    if (length(fwd) < 1e-9 || length(right) < 1e-9) return;
    const r = normalize(right);
    const u = normalize(cross(r, fwd));
    // The scene follows the cursor: the camera moves the other way (window y grows downwards).
    const move = scale(add(scale(r, -dxPixels), scale(u, dyPixels)), mmPerPixel);
    c.eye = add(c.eye, move);
    c.target = add(c.target, move);
    this._cameraDirty = true;
  }

  _zoom(factor) {
    const c = this._camera;
    if (c.orthographic) {
      c.orthoHeightMm = clamp(c.orthoHeightMm * factor, 1e-2, 1e4);
    } else {
      const offset = sub(c.eye, c.target);
      const d = length(offset);
      if (d < 1e-9) return;
      c.eye = add(c.target, scale(offset, clamp(d * factor, 1.0, 1e4) / d));
    }
    this._cameraDirty = true;
  }

  // Key presses (and repeats); releases are ignored. `code` is a KeyboardEvent.code.
  key(code, mods, ctx) {
    const r = { messages: [], ui: 'none', switchView: null };
    const tu = this._tuning;
    const shift = (mods & MOD_SHIFT) !== 0;
    if ((mods & MOD_CONTROL) !== 0 && ARROWS.has(code)) {
      // Ctrl + arrows turn the shown view's camera about its target; with Shift, up and down zoom.
      this._cameraFor(ctx);
      const a = tu.orbitKeyRad;
      if (shift && (code === 'ArrowUp' || code === 'ArrowDown')) {
        this._zoom(code === 'ArrowUp' ? tu.zoomKeyFactor : 1.0 / tu.zoomKeyFactor);
      } else if (code === 'ArrowLeft' || code === 'ArrowRight') {
        this._orbit(code === 'ArrowLeft' ? a : -a, 0.0);
      } else {
        this._orbit(0.0, code === 'ArrowUp' ? a : -a);
      }
      return r;
    }
    if (code === 'KeyR') {
      // Reset the shown view's camera to the one it had when this client first saw it.
      if (ctx.initialCamera) {
        this._cameraFor(ctx);
        this._camera = copyCamera(ctx.initialCamera);
        this._cameraDirty = true;
      }
      return r;
    }
    const msg = (m) => r.messages.push(m);
    const t = this.messageTarget();
    switch (code) {
      case 'F1':
        r.ui = 'toggleKeyMap';
        break;
      case 'KeyH':
        r.ui = 'toggleHud';
        break;
      case 'Escape':
        r.ui = 'quit';
        break;
      case 'F12':
        r.ui = 'saveStill';
        break;
      case 'F9':
        r.ui = 'storeView'; // app.js sends store_view for the view it shows
        break;
      case 'ArrowUp':
      case 'PageUp':
        this._pendingSlice -= tu.sliceStep; // towards the lens's front
        break;
      case 'ArrowDown':
      case 'PageDown':
        this._pendingSlice += tu.sliceStep;
        break;
      case 'KeyM':
        msg(withTarget('set_assignment', t, {
          region: 'focus',
          mode: cycle(MODE_NAMES, ctx.focusMode, shift ? -1 : 1),
        }));
        break;
      case 'KeyN':
        msg(withTarget('set_assignment', t, {
          region: 'context',
          mode: cycle(MODE_NAMES, ctx.contextMode, shift ? -1 : 1),
        }));
        break;
      case 'KeyP':
        if (ctx.presets.length > 0) {
          const n = ctx.presets.length;
          this._presetIndex =
            this._presetIndex < 0 ? (shift ? n - 1 : 0) : this._presetIndex + (shift ? -1 : 1);
          this._presetIndex = ((this._presetIndex % n) + n) % n;
          msg(withTarget('set_preset', t, { name: ctx.presets[this._presetIndex] }));
        }
        break;
      case 'KeyO': {
        // Reveal what was carved (the sculpted region shown as a volume) or carve it again;
        // Shift cycles the region's modes.
        let mode;
        if (shift) {
          mode = cycle(MODE_NAMES, ctx.sculptMode, 1);
        } else {
          mode = ctx.sculptMode === 'hidden' ? 'volume' : 'hidden';
        }
        msg(withTarget('set_assignment', t, { region: 'sculpt', mode }));
        break;
      }
      case 'KeyS':
        msg({ type: 'sculpt', action: 'save' });
        break;
      case 'KeyZ':
        msg({ type: 'sculpt', action: 'undo' });
        break;
      case 'KeyY':
        msg({ type: 'sculpt', action: 'redo' });
        break;
      case 'KeyX':
        if (shift) msg({ type: 'sculpt', action: 'clear' }); // Shift: no accidental clears
        break;
      case 'KeyT':
        msg(withTarget('trace', t, { enabled: !ctx.traceEnabled }));
        break;
      case 'Space':
        msg(withTarget('trace', t, { paused: !ctx.tracePaused }));
        break;
      case 'BracketLeft':
      case 'BracketRight': {
        const step = code === 'BracketLeft' ? -tu.spanStepS : tu.spanStepS;
        if (shift) {
          // { and }: the slice history's span
          const spanS = clamp(ctx.sliceSpanS + step, 0.0, 3600.0);
          msg(withTarget('slice_history', t, { span_s: spanS }));
          break;
        }
        msg(withTarget('trace', t, { span_s: clamp(ctx.traceSpanS + step, 0.0, 3600.0) }));
        break;
      }
      case 'Minus':
      case 'Equal': {
        const s = shift ? tu.wUserFineStep : tu.wUserStep;
        const step = code === 'Minus' ? -s : s;
        msg(withTarget('trace', t, { w_user: clamp(ctx.traceWUser + step, 0.0, 1.0) }));
        break;
      }
      case 'KeyG':
        msg(withTarget('set_assignment', t, {
          region: 'focus',
          chromadepth: !ctx.focusChromadepth,
        }));
        break;
      case 'KeyD':
        msg(withTarget('trace', t, { distance_weight: !ctx.traceDistanceWeight }));
        break;
      case 'Numpad9':
      case 'Numpad3':
      case 'Numpad8':
      case 'Numpad2': {
        // The sub-volume's front (9 / 3) and back (8 / 2) planes, each on its own: 8 and 9 move a
        // plane towards the viewer. The planes are set explicitly, no longer from the slice
        // history.
        const front = code === 'Numpad9' || code === 'Numpad3';
        const step = code === 'Numpad9' || code === 'Numpad8' ? -tu.planeStep : tu.planeStep;
        let f = ctx.focusSubvolume[0];
        let b = ctx.focusSubvolume[1];
        if (front) {
          f = clamp(f + step, 0.0, b);
        } else {
          b = clamp(b + step, f, 1.0);
        }
        msg(withTarget('set_assignment', t, {
          region: 'focus',
          subvolume: [f, b],
          subvolume_from_history: false,
        }));
        break;
      }
      case 'Comma':
      case 'Period': {
        // Smaller / larger by sizeStep; with Shift along the lens axis (its depth) only.
        const f = code === 'Comma' ? 1.0 - tu.sizeStep : 1.0 + tu.sizeStep;
        const size = ctx.lensSizeMm.slice();
        if (shift) {
          size[2] *= f;
        } else {
          size[0] *= f;
          size[1] *= f;
          size[2] *= f;
        }
        msg(withTarget('lens_shape', t, { size_mm: clampVec(size, 0.1, 1e4) }));
        break;
      }
      case 'KeyB':
        msg(withTarget('lens_shape', t, {
          shape: cycle(SHAPE_NAMES, ctx.lensShape, shift ? -1 : 1),
        }));
        break;
      case 'KeyK':
        // My lens onto the one acted on (Shift: with my focus assignment too).
        if (this._target !== '') {
          const m = { type: 'copy_lens', target: this._target };
          if (shift) m.assignment = true;
          msg(m);
        }
        break;
      case 'KeyV':
      case 'Tab':
        if (ctx.viewNames.length > 0) {
          const n = ctx.viewNames.length;
          this._viewIndex = this._viewIndex + (shift ? -1 : 1);
          this._viewIndex = ((this._viewIndex % n) + n) % n;
          r.switchView = ctx.viewNames[this._viewIndex];
        }
        break;
      case 'KeyC':
        if (this._target !== '') {
          msg({ type: shift ? 'release_control' : 'take_control', target: this._target });
        }
        break;
      case 'KeyL':
        if (this._target !== '') {
          // L: depth only; Shift+L: unlocked.
          if (shift) {
            msg({
              type: 'lock',
              target: this._target,
              translation: [false, false, false],
              rotation: [false, false, false],
            });
          } else {
            msg({ type: 'lock', target: this._target, depth_only: true });
          }
        }
        break;
      case 'Digit0':
        this._target = '';
        break;
      default: {
        const n = DIGITS.indexOf(code);
        if (n >= 0) {
          // The n-th other user with a lens (state order).
          const others = ctx.userIds.filter((id) => id !== ctx.selfId);
          if (n < others.length) this._target = others[n];
        }
        break;
      }
    }
    return r;
  }

  // Buttons: 0 left, 1 right, 2 middle (GLFW's numbering).
  mouseButton(button, pressed, mods) {
    if (button === 0) {
      this._leftDown = pressed;
    } else if (button === 1) {
      this._rightDown = pressed;
    } else {
      return;
    }
    if (!pressed) this._lastCursor = null;
  }

  // Cursor position in viewer pixels (y down); drags with the left button move or rotate the lens.
  mouseMove(x, y, mods, ctx) {
    const p = [x, y];
    const tu = this._tuning;
    if (this._rightDown && !this._leftDown) {
      // The shown view's camera: orbit; Ctrl: pan; Shift: zoom (drag up: closer).
      if (this._lastCursor !== null) {
        const dx = p[0] - this._lastCursor[0];
        const dy = p[1] - this._lastCursor[1];
        this._cameraFor(ctx);
        if (mods & MOD_CONTROL) {
          this._pan(dx, dy, ctx.mmPerPixel);
        } else if (mods & MOD_SHIFT) {
          this._zoom(Math.exp(dy * tu.zoomPerPixel));
        } else {
          this._orbit(-dx * tu.orbitRadPerPixel, -dy * tu.orbitRadPerPixel);
        }
      }
      this._lastCursor = p;
      return;
    }
    if (!this._leftDown || this._lastCursor === null) {
      this._lastCursor = p;
      return;
    }
    const dx = p[0] - this._lastCursor[0];
    const dy = p[1] - this._lastCursor[1];
    this._lastCursor = p;
    const toLens = conjugate(ctx.lensOrientation);
    if (mods & MOD_CONTROL) {
      // Twist about the lens axis with horizontal motion.
      this._pendingRotate[2] += dx * tu.radPerPixel;
    } else if (mods & MOD_SHIFT) {
      // Tilt: a horizontal drag turns the lens about the screen's up axis, a vertical one about the
      // screen's right axis (as if the lens were grabbed at its front), expressed in lens axes.
      const axis = add(scale(ctx.cameraUp, dx), scale(ctx.cameraRight, dy));
      this._pendingRotate = add(this._pendingRotate, scale(rotate(toLens, axis), tu.radPerPixel));
    } else {
      // Move in the view plane: window y grows downwards, the camera's up upwards.
      const world = scale(sub(scale(ctx.cameraRight, dx), scale(ctx.cameraUp, dy)), ctx.mmPerPixel);
      this._pendingTranslate = add(this._pendingTranslate, rotate(toLens, world));
    }
  }

  // Wheel notches (positive away from the user: deeper).
  scroll(dy, ctx) {
    // Along the lens axis (local z, depth): away from the viewer for a positive notch.
    this._pendingTranslate[2] += dy * this._tuning.wheelMmPerStep;
  }

  // The accumulated continuous input as at most one lens_nudge, one slice_scroll and one camera
  // message (in that order); nothing when nothing moved. Call once per displayed frame.
  flush() {
    const out = [];
    const t = this.messageTarget();
    const moved = dot(this._pendingTranslate, this._pendingTranslate) > 0.0;
    const turned = dot(this._pendingRotate, this._pendingRotate) > 0.0;
    if (moved || turned) {
      // The protocol's per-message ranges; a frame's worth of motion never comes near them.
      const tr = clampVec(this._pendingTranslate, -1000.0, 1000.0);
      const ro = clampVec(this._pendingRotate, -Math.PI, Math.PI);
      const m = withTarget('lens_nudge', t, {});
      // The parser needs at least one of the two.
      const turns = !isZero(ro);
      if (!isZero(tr) || !turns) m.translate_mm = tr;
      if (turns) m.rotate_rad = ro;
      out.push(m);
    }
    if (this._pendingSlice !== 0.0) {
      out.push(withTarget('slice_scroll', t, { delta: clamp(this._pendingSlice, -1.0, 1.0) }));
    }
    if (this._cameraDirty && this._camera !== null) {
      const c = this._camera;
      const m = 1e5; // the protocol's coordinate range
      out.push({
        type: 'camera',
        view: this._cameraView,
        projection: c.orthographic ? 'orthographic' : 'perspective',
        eye: clampVec(c.eye, -m, m),
        target: clampVec(c.target, -m, m),
        up: c.up.slice(),
        fov_y_deg: clamp(c.fovYDeg, 1.0, 170.0),
        ortho_height_mm: clamp(c.orthoHeightMm, 1e-3, m),
      });
      this._sentCameras.push(copyCamera(c));
      if (this._sentCameras.length > 8) this._sentCameras.shift();
      this._cameraDirty = false;
    }
    this._pendingTranslate = [0.0, 0.0, 0.0];
    this._pendingRotate = [0.0, 0.0, 0.0];
    this._pendingSlice = 0.0;
    return out;
  }
}

// The key map as lines "KEYS  what it does" (the F1 overlay prints this; the same lines as the
// GLFW client's, which the shared case table checks).
export function keyMapLines() {
  return [
    'left drag           move the lens in the view plane',
    'shift + left drag   tilt the lens (about the screen axes)',
    'ctrl + left drag    twist the lens about its axis',
    'wheel               move the lens in depth (along its axis)',
    'up / down, pg up/dn scroll the focus slice',
    'm / shift+m         next / previous focus mode',
    'n / shift+n         next / previous context mode',
    'p / shift+p         next / previous preset',
    's  z  y  shift+x    sculpt: save pose, undo, redo, clear',
    'o / shift+o         reveal the carved region / carve it again (shift: next mode)',
    't / space           trace on-off / pause',
    '[ ]  - =            trace span -/+ 0.5 s, w_user -/+ 0.1 (shift: 0.01)',
    '{ }                 slice history span -/+ 0.5 s (the sub-volume from history)',
    'd / g               trace distance falloff on-off / chromadepth on-off',
    'keypad 9 3 / 8 2    sub-volume front / back plane nearer, farther',
    ', / .               lens 10 % smaller / larger (shift: depth only)',
    'b / shift+b         next / previous lens shape (box, cylinder, sphere)',
    'v / shift+v, tab    next / previous view',
    '1..9 / 0            act on another user\'s lens / on mine',
    'c / shift+c         take / release control of that lens',
    'l / shift+l         lock it to depth only / unlock',
    'k / shift+k         copy my lens onto that lens (shift: with my focus rendering)',
    'right drag          turn the view about its target (ctrl: pan, shift: zoom)',
    'ctrl + arrows       turn the view (ctrl+shift+up/down: zoom), r: reset it',
    'f12                 save the view as PNG with a caption (--stills DIR)',
    "f9                  store the view in the patient's study in the PACS",
    'h  f1  esc          hud on-off, this key map, quit',
  ];
}

// ---- The context from the server's messages (ClientApp::context() in client/app.cpp). ----

// Defensive readers of server JSON: a member of the wrong type reads as the default.
function isObject(j) {
  return j !== null && typeof j === 'object' && !Array.isArray(j);
}
function has(j, k) {
  return isObject(j) && Object.prototype.hasOwnProperty.call(j, k);
}
function member(j, k) {
  return has(j, k) ? j[k] : {};
}
function str(j, k, d = '') {
  return has(j, k) && typeof j[k] === 'string' ? j[k] : d;
}
function num(j, k, d) {
  return has(j, k) && typeof j[k] === 'number' ? j[k] : d;
}
function flag(j, k, d) {
  return has(j, k) && typeof j[k] === 'boolean' ? j[k] : d;
}
function vec3(j, k, d) {
  if (!has(j, k) || !Array.isArray(j[k]) || j[k].length !== 3) return d.slice();
  if (!j[k].every((e) => typeof e === 'number')) return d.slice();
  return j[k].slice();
}
function quat(j, k) {
  if (!has(j, k) || !Array.isArray(j[k]) || j[k].length !== 4) return [1, 0, 0, 0];
  if (!j[k].every((e) => typeof e === 'number')) return [1, 0, 0, 0];
  const q = j[k];
  const l = Math.sqrt(q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3]);
  return l > 0.5 ? q.map((e) => e / l) : [1, 0, 0, 0];
}
function userIn(state, id) {
  if (!isObject(state) || !Array.isArray(state.users)) return null;
  for (const u of state.users) {
    if (str(u, 'id') === id) return u;
  }
  return null;
}
// A view id as the C++ client reads one: an unsigned 32-bit integer.
function isViewId(v) {
  return Number.isInteger(v) && v >= 0 && v <= 0xffffffff;
}

// The InputContext of the session as the welcome and the latest state give it, exactly as the GLFW
// client builds it. options: selfId (default: welcome.you.id), target (the mapper's target, '':
// one's own lens), shownView ('self', 'birdseye' or a user id), viewportHeight (the shown view's
// height in CSS pixels), initialCameras (a Map the caller keeps, view name -> the first camera
// seen, filled here as the C++ client's try_emplace does; without one, R resets to the camera the
// state shows now, which is no reset at all).
export function contextFromState(welcome, state, options = {}) {
  const c = emptyContext();
  const st = isObject(state) ? state : {};
  const you = member(welcome, 'you');
  c.selfId = typeof options.selfId === 'string' ? options.selfId : str(you, 'id');
  c.role = str(you, 'role');
  const shownView = options.shownView || 'self';
  const initialCameras = options.initialCameras;
  if (Array.isArray(st.users)) {
    for (const u of st.users) {
      const lens = member(u, 'lens');
      if (isObject(lens) && Object.keys(lens).length > 0) c.userIds.push(str(u, 'id'));
    }
  }
  const presets = member(welcome, 'presets');
  if (Array.isArray(presets)) {
    for (const p of presets) {
      if (typeof p === 'string') c.presets.push(p);
    }
  }
  // Views to switch between: one's own (if any), the bird's-eye view, every other user's.
  if (isViewId(member(you, 'view'))) c.viewNames.push('self');
  c.viewNames.push('birdseye');
  for (const id of c.userIds) {
    if (id !== c.selfId) c.viewNames.push(id);
  }
  const target = options.target ? options.target : c.selfId;
  const tu = userIn(st, target);
  if (tu !== null) {
    const lens = member(tu, 'lens');
    c.lensOrientation = quat(lens, 'orientation');
    c.lensShape = str(lens, 'shape', c.lensShape);
    c.lensSizeMm = vec3(lens, 'size', c.lensSizeMm);
    const regions = member(tu, 'regions');
    const focus = member(regions, 'focus');
    c.focusMode = str(focus, 'mode', 'volume');
    c.contextMode = str(member(regions, 'context'), 'mode', 'volume');
    c.sculptMode = str(member(regions, 'sculpt'), 'mode', 'hidden');
    c.focusChromadepth = flag(focus, 'chromadepth', false);
    const sv = member(focus, 'subvolume');
    if (Array.isArray(sv) && sv.length === 2 && typeof sv[0] === 'number' &&
        typeof sv[1] === 'number') {
      c.focusSubvolume = [sv[0], sv[1]];
    }
    const tr = member(tu, 'trace');
    c.traceEnabled = flag(tr, 'enabled', true);
    c.tracePaused = flag(tr, 'paused', false);
    c.traceDistanceWeight = flag(tr, 'distance_weight', true);
    c.traceSpanS = num(tr, 'span_s', 3.0);
    c.traceWUser = num(tr, 'w_user', 0.5);
    c.sliceSpanS = num(member(tu, 'slice_history'), 'span_s', 2.0);
    c.controlsTarget = str(tu, 'controller') === c.selfId;
  }
  // The camera of the view shown.
  let cam = null;
  if (shownView === 'birdseye') {
    cam = member(member(st, 'birdseye'), 'camera');
  } else {
    const u = userIn(st, shownView === 'self' ? c.selfId : shownView);
    if (u !== null) cam = member(u, 'camera');
  }
  if (isObject(cam)) {
    c.cameraView = shownView;
    c.camera.orthographic = str(cam, 'projection') === 'orthographic';
    c.camera.eye = vec3(cam, 'eye', c.camera.eye);
    c.camera.target = vec3(cam, 'target', c.camera.target);
    c.camera.up = vec3(cam, 'up', c.camera.up);
    c.camera.fovYDeg = num(cam, 'fov_y_deg', c.camera.fovYDeg);
    c.camera.orthoHeightMm = num(cam, 'ortho_height_mm', c.camera.orthoHeightMm);
    if (initialCameras instanceof Map) {
      if (!initialCameras.has(shownView)) initialCameras.set(shownView, copyCamera(c.camera));
      c.initialCamera = copyCamera(initialCameras.get(shownView));
    } else {
      c.initialCamera = copyCamera(c.camera);
    }
    const eye = vec3(cam, 'eye', [0, -100, 0]);
    const at = vec3(cam, 'target', [0, 0, 0]);
    const up = vec3(cam, 'up', [0, 0, 1]);
    const fwd = sub(at, eye);
    const right = cross(fwd, up);
    if (length(fwd) > 1e-9 && length(right) > 1e-9) {
      c.cameraRight = normalize(right);
      c.cameraUp = normalize(cross(c.cameraRight, fwd));
      const h = Math.max(1, options.viewportHeight || 0);
      if (str(cam, 'projection') === 'perspective') {
        let lensPos = at;
        if (tu !== null) lensPos = vec3(member(tu, 'lens'), 'position', at);
        const dist = Math.max(1.0, dot(sub(lensPos, eye), normalize(fwd)));
        const fov = (num(cam, 'fov_y_deg', 30.0) * Math.PI) / 180.0;
        c.mmPerPixel = (2.0 * dist * Math.tan(fov / 2.0)) / h;
      } else {
        c.mmPerPixel = num(cam, 'ortho_height_mm', 100.0) / h;
      }
    }
  }
  return c;
}
