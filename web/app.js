// The browser viewer (README "Browser viewer"): one view of a Lensroom session with the GLFW
// client's HUD, depth tool and key map, or the meeting-room screen (the bird's-eye view large and
// a tile per user). Protocol v1 through session.js; keys and mouse through input.js, the same map
// as the GLFW client; the bird's-eye outlines through outline.js.
//
// The token comes from the URL fragment (#token=...; the fragment never reaches a server) or the
// form, and is taken out of the address bar at once. It is stored only when the user ticks
// "remember". Other fragment members: name, room=1 (the meeting-room screen), view (own,
// birdseye or a user id).
import * as input from './input.js';
import { drawOutlines, lensOutlines } from './outline.js';
import { FLAG_DEPTH_VALID } from './protocol.js';
import { Session, defaultServerUrl } from './session.js';
import { controlLines, drawPie, hudLines } from './hud.js';
import { labelLine, patientLine } from './study.js';

const STORED_TOKEN = 'lensroom.token';
const $ = (id) => document.getElementById(id);

function modsOf(ev) {
  return (ev.shiftKey ? input.MOD_SHIFT : 0) | (ev.ctrlKey ? input.MOD_CONTROL : 0) |
    (ev.altKey ? input.MOD_ALT : 0);
}

// The rectangle (CSS pixels, relative to the element) where an image of aspect `aspect` lies in
// an element of width x height drawn with object-fit: contain.
function containRect(width, height, aspect) {
  if (!(aspect > 0)) return { x: 0, y: 0, w: width, h: height };
  const w = Math.min(width, height * aspect);
  const h = w / aspect;
  return { x: (width - w) / 2, y: (height - h) / 2, w, h };
}

// Sizes a canvas's backing store to its CSS box in device pixels; returns its CSS size.
function fitOverlay(canvas) {
  const r = canvas.getBoundingClientRect();
  const dpr = window.devicePixelRatio || 1;
  const w = Math.max(1, Math.round(r.width * dpr));
  const h = Math.max(1, Math.round(r.height * dpr));
  if (canvas.width !== w || canvas.height !== h) {
    canvas.width = w;
    canvas.height = h;
  }
  const ctx = canvas.getContext('2d');
  ctx.setTransform(dpr, 0, 0, dpr, 0, 0);
  ctx.clearRect(0, 0, r.width, r.height);
  return { ctx, width: r.width, height: r.height };
}

// Draws a view's newest frame into `canvas` at its own size (one image pixel per canvas pixel).
function showFrame(canvas, frame) {
  if (canvas.width !== frame.bitmap.width || canvas.height !== frame.bitmap.height) {
    canvas.width = frame.bitmap.width;
    canvas.height = frame.bitmap.height;
  }
  canvas.getContext('2d').drawImage(frame.bitmap, 0, 0);
}

export class Viewer {
  constructor({ token, name = '', room = false, view = 'own' }) {
    this.room = room;
    this.shownView = view === 'own' ? 'self' : view;
    this.session = new Session({
      url: defaultServerUrl(), token, name, views: room ? ['birdseye'] : [this.shownView],
    });
    this.mapper = new input.InputMapper();
    this.initialCameras = new Map();
    this.showHud = true;
    this.showKeyMap = false;
    this.notice = '';
    this.noticeAt = -Infinity;
    this.lastConnects = 0;
    this.roomUsers = [];
    this.tiles = new Map(); // user id -> {el, canvas, label, count}
    this.shownCount = -1;
    this.shownTimes = [];
    this.touches = new Map(); // pointer id -> [x, y]
    this.gesture = null; // {dist, angle} of a two-finger gesture
    this.running = true;
    $('keymap').textContent = ['keys (f1 closes)', ...input.keyMapLines()].join('\n');
    $('single').hidden = room;
    $('room').hidden = !room;
    this.listen();
    this.session.start();
    requestAnimationFrame(() => this.tick());
  }

  stage() {
    return this.room ? $('room-birdseye') : $('single');
  }

  context() {
    const frameCanvas = this.room ? $('room-frame') : $('frame');
    const r = frameCanvas.getBoundingClientRect();
    const f = this.session.frameOf(this.room ? 'birdseye' : this.shownView);
    const shown = f ? containRect(r.width, r.height, f.header.width / f.header.height) : r;
    const viewNames = [];
    if (this.session.viewId('self') !== undefined) viewNames.push('self');
    viewNames.push('birdseye');
    for (const u of this.session.state?.users ?? []) {
      if (u.lens && Object.keys(u.lens).length && u.id !== this.session.selfId) viewNames.push(u.id);
    }
    const ctx = input.contextFromState(this.session.welcome, this.session.state, {
      selfId: this.session.selfId,
      target: this.mapper.target,
      shownView: this.room ? 'birdseye' : this.shownView,
      viewportHeight: Math.max(1, shown.height ?? shown.h),
      initialCameras: this.initialCameras,
    });
    ctx.viewNames = viewNames;
    return ctx;
  }

  listen() {
    window.addEventListener('keydown', (ev) => this.onKey(ev));
    const stage = this.stage();
    stage.addEventListener('contextmenu', (ev) => ev.preventDefault());
    stage.addEventListener('pointerdown', (ev) => this.onPointer(ev, true));
    stage.addEventListener('pointerup', (ev) => this.onPointer(ev, false));
    stage.addEventListener('pointercancel', (ev) => this.onPointer(ev, false));
    stage.addEventListener('pointermove', (ev) => this.onPointerMove(ev));
    stage.addEventListener('wheel', (ev) => {
      ev.preventDefault();
      // One notch is 100 pixels (or 3 lines); positive away from the user (wheel up): deeper.
      const notches = -ev.deltaY / (ev.deltaMode === 1 ? 3 : ev.deltaMode === 2 ? 0.1 : 100);
      this.mapper.scroll(notches, this.context());
    }, { passive: false });
    this.session.addEventListener('change', () => this.onSessionChange());
  }

  onKey(ev) {
    if (!this.running || ev.isComposing) return;
    // Ctrl, Alt or Meta with anything but an arrow is the browser's (reload, close, copy, ...).
    const arrow = ev.code.startsWith('Arrow');
    if ((ev.ctrlKey && !arrow) || ev.altKey || ev.metaKey) return;
    const ctx = this.context();
    // V and Tab step from the view shown now (chosen by the link, or the list changed since).
    const shown = ctx.viewNames.indexOf(this.shownView);
    if (shown >= 0) this.mapper.setViewIndex(shown);
    const result = this.mapper.key(ev.code, modsOf(ev), ctx);
    const handled = result.messages.length || result.ui !== 'none' || result.switchView ||
      ['Tab', 'Space', 'ArrowUp', 'ArrowDown', 'ArrowLeft', 'ArrowRight', 'PageUp', 'PageDown',
        'F1', 'F9', 'F12', 'Slash'].includes(ev.code);
    if (handled) ev.preventDefault();
    for (const m of result.messages) this.session.send(m);
    switch (result.ui) {
      case 'toggleKeyMap': this.showKeyMap = !this.showKeyMap; break;
      case 'toggleHud': this.showHud = !this.showHud; break;
      case 'saveStill': this.saveStill(); break;
      case 'storeView':
        // The server renders the view at full quality and answers `stored` (or an error).
        this.session.send({ type: 'store_view', view: this.room ? 'birdseye' : this.shownView });
        break;
      case 'quit': this.leave(); break;
      default: break;
    }
    if (result.switchView) this.switchView(result.switchView);
  }

  onPointer(ev, pressed) {
    const stage = this.stage();
    if (ev.pointerType === 'touch') {
      this.onTouch(ev, pressed);
      return;
    }
    if (pressed) stage.setPointerCapture(ev.pointerId);
    // Browser buttons: 0 left, 1 middle, 2 right; the map's: 0 left, 1 right, 2 middle.
    const button = ev.button === 2 ? 1 : ev.button === 1 ? 2 : ev.button;
    this.mapper.mouseButton(button, pressed, modsOf(ev));
    if (pressed) this.mapper.mouseMove(ev.offsetX, ev.offsetY, modsOf(ev), this.context());
  }

  onPointerMove(ev) {
    if (ev.pointerType === 'touch') {
      this.onTouchMove(ev);
      return;
    }
    this.mapper.mouseMove(ev.offsetX, ev.offsetY, modsOf(ev), this.context());
  }

  // Touch: one finger drags the lens (a left drag); two fingers pinch for depth (apart: deeper,
  // one wheel notch per 40 pixels) and twist the lens about its axis.
  onTouch(ev, pressed) {
    const stage = this.stage();
    if (pressed) {
      stage.setPointerCapture(ev.pointerId);
      this.touches.set(ev.pointerId, [ev.offsetX, ev.offsetY]);
    } else {
      this.touches.delete(ev.pointerId);
    }
    this.mapper.mouseButton(0, false, 0);
    this.gesture = null;
    if (this.touches.size === 1) {
      const [p] = this.touches.values();
      this.mapper.mouseButton(0, true, 0);
      this.mapper.mouseMove(p[0], p[1], 0, this.context());
    } else if (this.touches.size === 2) {
      this.gesture = this.twoFingers();
    }
  }

  twoFingers() {
    const [a, b] = [...this.touches.values()];
    return { dist: Math.hypot(b[0] - a[0], b[1] - a[1]), angle: Math.atan2(b[1] - a[1], b[0] - a[0]) };
  }

  onTouchMove(ev) {
    if (!this.touches.has(ev.pointerId)) return;
    this.touches.set(ev.pointerId, [ev.offsetX, ev.offsetY]);
    const ctx = this.context();
    if (this.touches.size === 1) {
      this.mapper.mouseMove(ev.offsetX, ev.offsetY, 0, ctx);
    } else if (this.touches.size === 2 && this.gesture) {
      const g = this.twoFingers();
      this.mapper.scroll((g.dist - this.gesture.dist) / 40, ctx);
      let turn = g.angle - this.gesture.angle;
      if (turn > Math.PI) turn -= 2 * Math.PI;
      if (turn < -Math.PI) turn += 2 * Math.PI;
      // A twist is the map's Ctrl + horizontal drag: radPerPixel radians per pixel.
      const px = turn / this.mapper.tuning.radPerPixel;
      this.mapper.mouseButton(0, true, input.MOD_CONTROL);
      this.mapper.mouseMove(0, 0, input.MOD_CONTROL, ctx);
      this.mapper.mouseMove(px, 0, input.MOD_CONTROL, ctx);
      this.mapper.mouseButton(0, false, input.MOD_CONTROL);
      this.gesture = g;
    }
  }

  switchView(name) {
    if (this.room || name === this.shownView) return;
    this.shownView = name;
    this.shownCount = -1;
    this.session.setSubscription([name]);
  }

  saveStill() {
    // The shown frame as the server sent it, downloaded as PNG.
    const name = this.room ? 'birdseye' : this.shownView;
    const f = this.session.frameOf(name);
    if (!f) {
      this.setNotice(`still not saved: no frame of view ${name} yet`);
      return;
    }
    const c = document.createElement('canvas');
    c.width = f.bitmap.width;
    c.height = f.bitmap.height;
    c.getContext('2d').drawImage(f.bitmap, 0, 0);
    c.toBlob((blob) => {
      const a = document.createElement('a');
      a.href = URL.createObjectURL(blob);
      a.download = `lensroom-${this.session.selfId}-${name}-${f.header.frameNumber}.png`;
      a.click();
      setTimeout(() => URL.revokeObjectURL(a.href), 10000);
      this.setNotice(`saved ${a.download}`);
    }, 'image/png');
  }

  setNotice(text) {
    this.notice = text;
    this.noticeAt = performance.now();
  }

  leave() {
    this.running = false;
    this.session.stop();
    $('viewer').hidden = true;
    showJoin('left the session');
  }

  onSessionChange() {
    const s = this.session;
    if (s.link === 'connected' && s.connects !== this.lastConnects) {
      if (!this.room && this.shownView === 'self' && s.viewId('self') === undefined) {
        // An observer has no own view: the bird's-eye view instead.
        this.shownView = 'birdseye';
        s.setSubscription(['birdseye']);
      }
    }
    if (this.room && s.link === 'connected') this.updateRoom();
    this.lastConnects = s.connects;
  }

  // Room mode: a tile per connected user with a view, following joins and leaves.
  updateRoom() {
    const users = (this.session.state?.users ?? [])
      .filter((u) => u.connected !== false && Number.isInteger(u.view))
      .map((u) => u.id);
    const same = users.length === this.roomUsers.length && users.every((u, i) => u === this.roomUsers[i]);
    if (same && this.session.connects === this.lastConnects) return;
    this.roomUsers = users;
    const box = $('room-tiles');
    for (const [id, t] of this.tiles) {
      if (!users.includes(id)) {
        t.el.remove();
        this.tiles.delete(id);
      }
    }
    for (const id of users) {
      if (this.tiles.has(id)) continue;
      const el = document.createElement('div');
      el.className = 'tile';
      el.dataset.user = id;
      const canvas = document.createElement('canvas');
      const label = document.createElement('div');
      label.className = 'label';
      el.append(canvas, label);
      this.tiles.set(id, { el, canvas, label, count: -1 });
    }
    for (const id of users) box.append(this.tiles.get(id).el); // state order
    const cols = users.length <= 3 ? 1 : users.length <= 8 ? 2 : 3;
    box.style.gridTemplateColumns = `repeat(${cols}, 1fr)`;
    this.session.setSubscription(['birdseye', ...users]);
  }

  tick() {
    if (!this.running) return;
    const s = this.session;
    if (s.link === 'connected') {
      // One's own view and the bird's-eye view follow the window's size in device pixels; other
      // users' views keep the size their owners set. An observer may only watch: it asks for none.
      const dpr = window.devicePixelRatio || 1;
      if (!this.room && (this.shownView === 'self' || this.shownView === 'birdseye')) {
        const r = $('frame').getBoundingClientRect();
        s.setViewport(this.shownView, r.width * dpr, r.height * dpr);
      } else if (this.room && s.role !== 'observer') {
        const r = $('room-frame').getBoundingClientRect();
        s.setViewport('birdseye', r.width * dpr, r.height * dpr);
      }
      for (const m of this.mapper.flush()) s.send(m);
    } else {
      this.mapper.flush(); // input while disconnected is dropped, not replayed later
    }
    this.draw();
    requestAnimationFrame(() => this.tick());
  }

  draw() {
    const s = this.session;
    const now = performance.now();
    const mainName = this.room ? 'birdseye' : this.shownView;
    const main = s.frameOf(mainName);
    const frameCanvas = this.room ? $('room-frame') : $('frame');
    if (main && main.count !== this.shownCount) {
      showFrame(frameCanvas, main);
      this.shownCount = main.count;
      this.shownTimes.push(now);
    }
    this.shownTimes = this.shownTimes.filter((t) => now - t <= 1000);
    const o = fitOverlay(this.room ? $('room-overlay') : $('overlay'));
    if (main) {
      const rect = containRect(o.width, o.height, main.header.width / main.header.height);
      if (mainName === 'birdseye' && s.state) {
        drawOutlines(o.ctx, lensOutlines(s.state, main.header.width / main.header.height, rect),
          { width: 2 });
      }
      if (this.showHud && (main.header.flags & FLAG_DEPTH_VALID)) drawPie(o.ctx, o.width, o.height, main.header);
    }
    if (this.room) this.drawTiles();
    this.drawHud(now);
    $('keymap').hidden = !this.showKeyMap;
  }

  drawTiles() {
    const s = this.session;
    for (const id of this.roomUsers) {
      const t = this.tiles.get(id);
      const f = s.frameOf(id);
      if (f && f.count !== t.count) {
        showFrame(t.canvas, f);
        t.count = f.count;
      }
      const u = (s.state?.users ?? []).find((x) => x.id === id);
      let label = u ? `${u.name ?? id} (${u.role ?? ''})` : id;
      if (u?.controller) label += ` \u2190 ${u.controller}`;
      const under = labelLine(s.state, id);
      if (under) label += ` \u00b7 ${under}`;
      if (t.label.textContent !== label) t.label.textContent = label;
    }
  }

  drawHud(now) {
    const hud = $('hud');
    hud.hidden = !this.showHud;
    if (!this.showHud) return;
    const s = this.session;
    const you = s.welcome?.you ?? {};
    const lines = hudLines({
      name: you.name ?? s.name,
      role: you.role ?? '?',
      view: this.room ? 'room' : this.shownView,
      // An observer has no lens of its own to act on.
      acting: this.mapper.target ? `lens of ${this.mapper.target}`
        : s.viewId('self') !== undefined ? 'own lens' : '',
      control: controlLines(s.state),
      patient: patientLine(s.welcome),
      label: labelLine(s.state, this.mapper.target || you.id || ''),
      connection: s.linkText(),
      fps: this.shownTimes.length,
      latencyMs: s.latencyMs,
      decodeFailures: s.decodeFailures,
      notice: s.lastStoredAt > this.noticeAt && now - s.lastStoredAt < 5000 ? s.lastStored
        : now - this.noticeAt < 5000 ? this.notice : '',
      error: now - s.lastErrorAt < 5000 ? s.lastError : '',
    });
    const html = lines.map((l) => (l.warn ? `<span class="warn">${escapeHtml(l.text)}</span>` : escapeHtml(l.text)));
    const text = html.join('\n');
    if (hud.innerHTML !== text) hud.innerHTML = text;
  }
}

function escapeHtml(s) {
  return String(s).replace(/[&<>"']/g, (c) => `&#${c.charCodeAt(0)};`);
}

function showJoin(why = '') {
  const form = $('join');
  form.hidden = false;
  $('join-why').textContent = why;
  const stored = localStorage.getItem(STORED_TOKEN);
  if (stored) {
    $('join-token').value = stored;
    $('join-remember').checked = true;
  }
}

function start(options) {
  $('join').hidden = true;
  $('viewer').hidden = false;
  // The viewer object, for the browser's console and the tests.
  window.lensroom = new Viewer(options);
}

function main() {
  const params = new URLSearchParams(window.location.hash.slice(1));
  const token = params.get('token');
  const options = {
    name: params.get('name') ?? '',
    room: params.get('room') === '1',
    view: params.get('view') ?? 'own',
  };
  if (params.has('token')) {
    // Out of the address bar (and the history entry) at once; the rest of the fragment stays.
    params.delete('token');
    const rest = params.toString();
    history.replaceState(null, '', window.location.pathname + (rest ? `#${rest}` : ''));
  }
  $('join').addEventListener('submit', (ev) => {
    ev.preventDefault();
    const t = $('join-token').value.trim();
    if (!t) return;
    if ($('join-remember').checked) localStorage.setItem(STORED_TOKEN, t);
    else localStorage.removeItem(STORED_TOKEN);
    start({ ...options, token: t, name: $('join-name').value.trim() || options.name,
      room: $('join-room').checked || options.room });
  });
  if (token) start({ ...options, token });
  else showJoin();
}

main();
