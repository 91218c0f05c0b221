// The viewer's side of protocol v1 (protocol/README.md), as the GLFW client's ClientSession does
// it: connects and reconnects with backoff, says hello with the token, restores its viewports and
// subscription after every welcome, keeps the newest welcome and state, decodes frames per view
// (createImageBitmap, newest wins), and measures input-to-frame latency from the input sequence
// number that frame headers echo. Bad server input is counted and shown, never fatal.
import {
  FATAL_ERRORS, SUBPROTOCOL, frameMimeType, hello, parseFrameHeader, subscribe, viewport,
} from './protocol.js';

// The server's WebSocket: the page's own origin and path (a proxy may serve it under a prefix).
const REPLACED = 4001; // close code: another connection of the same user authenticated

export function defaultServerUrl(loc = window.location) {
  return (loc.protocol === 'https:' ? 'wss://' : 'ws://') + loc.host + loc.pathname;
}

export class Session extends EventTarget {
  constructor({ url, token, name = '', views = ['self'], backoffInitialMs = 250,
    backoffMaxMs = 8000, log = (s) => console.info('lensroom:', s) }) {
    super();
    this.url = url;
    this.token = token;
    this.name = name;
    this.views = views;
    this.backoffInitialMs = backoffInitialMs;
    this.backoffMaxMs = backoffMaxMs;
    this.log = log;
    this.link = 'waiting'; // connecting, authenticating, connected, waiting, refused
    this.linkWhy = '';
    this.welcome = null;
    this.state = null;
    this.viewports = new Map(); // view name -> [width, height]
    this.frames = new Map(); // view id -> {header, bitmap, received, count, recent}
    this.connects = 0;
    this.failures = 0;
    this.nextAttempt = 0;
    this.seq = 0;
    this.lastStored = ''; // the last `stored` answer (store_view), shown as a notice
    this.lastStoredAt = -Infinity;
    this.sentAt = new Map(); // seq -> performance.now() when sent
    this.latencySeq = -1;
    this.latencyMs = -1;
    this.lastError = '';
    this.lastErrorAt = -Infinity;
    this.errorsReceived = 0;
    this.badMessages = 0;
    this.decodeFailures = 0;
    this.framesReceived = 0;
    this.ws = null;
    this.timer = null;
    this.decoding = new Map(); // view id -> {busy, pending: ArrayBuffer|null}
    this.stopped = false;
  }

  start() {
    this.stopped = false;
    this.connect();
  }

  stop() {
    this.stopped = true;
    clearTimeout(this.timer);
    if (this.ws) this.ws.close(1000, 'viewer closed');
  }

  get selfId() {
    return this.welcome?.you?.id ?? '';
  }

  get role() {
    return this.welcome?.you?.role ?? '';
  }

  // The id of a view by the name a subscription uses ("self", "birdseye", a user id).
  viewId(name) {
    const w = this.welcome;
    if (!w) return undefined;
    if (name === 'self') return Number.isInteger(w.you?.view) ? w.you.view : undefined;
    for (const v of w.views ?? []) {
      if (v.name === name && Number.isInteger(v.id)) return v.id;
    }
    return undefined;
  }

  frameOf(name) {
    const id = this.viewId(name);
    return id === undefined ? undefined : this.frames.get(id);
  }

  linkText() {
    switch (this.link) {
      case 'connecting': return `connecting to ${new URL(this.url).host}`;
      case 'authenticating': return 'authenticating';
      case 'connected': return 'connected';
      case 'refused': return `refused: ${this.linkWhy}`;
      default: {
        const left = Math.max(0, (this.nextAttempt - performance.now()) / 1000);
        return `disconnected (${this.linkWhy}), retry in ${left.toFixed(1)} s`;
      }
    }
  }

  // Sends a message with the next seq; -1 (nothing sent) unless connected.
  send(message) {
    if (!this.ws || this.link !== 'connected') return -1;
    const s = this.seq++;
    this.sentAt.set(s, performance.now());
    if (this.sentAt.size > 1024) this.sentAt.delete(this.sentAt.keys().next().value);
    this.ws.send(JSON.stringify({ ...message, seq: s }));
    return s;
  }

  setSubscription(views) {
    this.views = [...views];
    if (this.link === 'connected') this.send(subscribe(this.views));
  }

  setViewport(view, width, height) {
    const m = viewport(view, width, height);
    const old = this.viewports.get(view);
    if (old && old[0] === m.width && old[1] === m.height) return;
    this.viewports.set(view, [m.width, m.height]);
    if (this.link === 'connected') this.send(m);
  }

  showError(text) {
    this.lastError = text;
    this.lastErrorAt = performance.now();
    this.changed();
  }

  changed() {
    this.dispatchEvent(new Event('change'));
  }

  connect() {
    if (this.stopped) return;
    this.link = 'connecting';
    this.changed();
    let ws;
    try {
      ws = new WebSocket(this.url, SUBPROTOCOL);
    } catch (e) {
      this.disconnected(e.message);
      return;
    }
    ws.binaryType = 'arraybuffer';
    this.ws = ws;
    ws.onopen = () => {
      this.link = 'authenticating';
      ws.send(JSON.stringify(hello(this.token, this.name)));
      this.changed();
    };
    ws.onmessage = (ev) => {
      try {
        if (typeof ev.data === 'string') this.onText(ev.data);
        else this.onFrame(ev.data);
      } catch (e) {
        this.badMessage(e.message);
      }
    };
    ws.onclose = (ev) => {
      if (this.ws !== ws) return;
      this.ws = null;
      const why = ev.reason ? `${ev.code} ${ev.reason}` : `closed ${ev.code}`;
      if (ev.code === REPLACED) {
        // This user connected again elsewhere: coming back would only push that one out.
        this.link = 'refused';
        this.linkWhy = 'replaced by another connection of this user (join again to take over)';
      }
      this.disconnected(why);
    };
    ws.onerror = () => {}; // the close event that follows says what happened
  }

  disconnected(why) {
    this.welcome = null;
    this.frames.clear();
    if (this.link === 'refused' || this.stopped) {
      this.changed();
      return;
    }
    const delay = Math.min(this.backoffMaxMs, this.backoffInitialMs * 2 ** Math.min(this.failures, 16));
    this.failures += 1;
    this.link = 'waiting';
    this.linkWhy = why;
    this.nextAttempt = performance.now() + delay;
    this.log(`disconnected (${why}); next attempt in ${delay} ms`);
    clearTimeout(this.timer);
    this.timer = setTimeout(() => this.connect(), delay);
    this.changed();
  }

  badMessage(why) {
    this.badMessages += 1;
    this.log(`bad server message ignored: ${why}`);
    this.showError(`bad server message: ${why}`);
  }

  onText(text) {
    const j = JSON.parse(text);
    if (typeof j !== 'object' || j === null || typeof j.type !== 'string') {
      throw new Error('not an object with a string type');
    }
    if (j.type === 'welcome') {
      if (typeof j.you !== 'object' || !Array.isArray(j.views)) throw new Error('welcome without you or views');
      this.onWelcome(j);
    } else if (j.type === 'state') {
      if (!Array.isArray(j.users)) throw new Error('state without users');
      this.state = j;
      this.changed();
    } else if (j.type === 'error') {
      this.errorsReceived += 1;
      const text = `${j.code}: ${j.message ?? ''}`;
      this.log(`server error ${text}${j.seq !== undefined ? ` (seq ${j.seq})` : ''}`);
      if (FATAL_ERRORS.has(j.code)) {
        this.link = 'refused';
        this.linkWhy = text;
      }
      this.showError(text);
    } else if (j.type === 'stored') {
      this.lastStored = `stored ${j.view} in the PACS (${j.sop_instance_uid})`;
      this.lastStoredAt = performance.now();
      this.log(this.lastStored);
      this.changed();
    }
    // ack: discrete inputs show their effect in the next state.
  }

  onWelcome(w) {
    this.welcome = w;
    this.state = typeof w.state === 'object' && w.state !== null ? w.state : { users: [] };
    this.link = 'connected';
    this.failures = 0;
    this.connects += 1;
    this.frames.clear(); // view ids belong to this welcome
    this.log(`connected as ${this.selfId} (${this.role})`);
    // Restore what this viewer had set up: viewports first, so the first frames have the right size.
    for (const [view, [width, height]] of this.viewports) this.send(viewport(view, width, height));
    this.send(subscribe(this.views));
    this.changed();
  }

  onFrame(buffer) {
    let h;
    try {
      h = parseFrameHeader(buffer);
    } catch (e) {
      this.decodeFailures += 1;
      this.log(`frame dropped: ${e.message}`);
      return;
    }
    this.framesReceived += 1;
    const now = performance.now();
    if (h.lastInputSeq > this.latencySeq) {
      const sent = this.sentAt.get(h.lastInputSeq);
      if (sent !== undefined) this.latencyMs = now - sent;
      this.latencySeq = h.lastInputSeq;
      for (const s of this.sentAt.keys()) if (s <= h.lastInputSeq) this.sentAt.delete(s);
    }
    // One decode per view at a time; while it runs, only the newest frame waits (newest wins).
    let d = this.decoding.get(h.viewId);
    if (!d) {
      d = { busy: false, pending: null };
      this.decoding.set(h.viewId, d);
    }
    d.pending = { h, buffer, received: now };
    if (!d.busy) this.decodeNext(h.viewId, d);
  }

  async decodeNext(viewId, d) {
    while (d.pending) {
      const { h, buffer, received } = d.pending;
      d.pending = null;
      d.busy = true;
      const connects = this.connects;
      const blob = new Blob([new Uint8Array(buffer, h.headerBytes)], { type: frameMimeType(h) });
      try {
        const bitmap = await createImageBitmap(blob);
        if (bitmap.width !== h.width || bitmap.height !== h.height) {
          bitmap.close();
          throw new Error(`image is ${bitmap.width}x${bitmap.height}, header says ${h.width}x${h.height}`);
        }
        if (connects !== this.connects) {
          bitmap.close(); // from an earlier connection: its view ids may mean other views now
          continue;
        }
        const old = this.frames.get(viewId);
        if (old && old.header.frameNumber > h.frameNumber) {
          bitmap.close();
          continue;
        }
        const recent = (old?.recent ?? []).filter((t) => received - t <= 1000);
        recent.push(received);
        old?.bitmap.close();
        this.frames.set(viewId, { header: h, bitmap, blob, received, count: (old?.count ?? 0) + 1, recent });
        this.dispatchEvent(new CustomEvent('frame', { detail: viewId }));
      } catch (e) {
        this.decodeFailures += 1;
        this.log(`frame of view ${viewId} not decoded: ${e.message}`);
      }
    }
    d.busy = false;
  }
}
