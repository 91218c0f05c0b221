// Protocol v1 for the browser (protocol/README.md): the binary frame header and the few
// messages the viewer itself writes (the key and mouse map writes the rest, in input.js).

export const PROTOCOL_VERSION = 1;
export const SUBPROTOCOL = 'lensroom.v1';

const FRAME_MAGIC = 0x4d46524c; // "LRFM"
const FRAME_HEADER_VERSION = 1;
const FRAME_HEADER_BYTES = 96;
export const MAX_FRAME_SIDE = 16384;
export const MAX_VIEWPORT_SIDE = 4096; // what a server allows by default

export const FLAG_FULL_QUALITY = 1;
export const FLAG_DEPTH_VALID = 2;
export const FLAG_PREVIEW = 4;
export const CODEC_JPEG = 1;
export const CODEC_PNG = 2;

// Reads the header of a binary frame message. Throws an Error naming what is wrong: short, bad
// magic, an unknown version, or a payload length that does not match the message.
export function parseFrameHeader(buffer) {
  if (buffer.byteLength < 8) throw new Error('shorter than a frame header');
  const d = new DataView(buffer);
  if (d.getUint32(0, true) !== FRAME_MAGIC) throw new Error('bad magic (not a Lensroom frame)');
  if (d.getUint16(4, true) !== FRAME_HEADER_VERSION) throw new Error('unknown frame header version');
  const headerBytes = d.getUint16(6, true);
  if (headerBytes < FRAME_HEADER_BYTES || headerBytes > buffer.byteLength) {
    throw new Error('header length out of range');
  }
  const h = {
    headerBytes,
    viewId: d.getUint32(8, true),
    flags: d.getUint32(12, true),
    frameNumber: d.getBigUint64(16, true),
    lastInputSeq: Number(d.getBigInt64(24, true)),
    sessionTimeUs: Number(d.getBigInt64(32, true)),
    renderMs: d.getFloat32(40, true),
    encodeMs: d.getFloat32(44, true),
    queueMs: d.getFloat32(48, true),
    contextDepthMm: d.getFloat32(52, true),
    lensStart: d.getFloat32(56, true),
    lensEnd: d.getFloat32(60, true),
    lensFraction: d.getFloat32(64, true),
    subvolumeStart: d.getFloat32(68, true),
    subvolumeEnd: d.getFloat32(72, true),
    width: d.getUint16(76, true),
    height: d.getUint16(78, true),
    codec: d.getUint16(80, true),
    quality: d.getUint16(82, true),
    payloadBytes: d.getUint32(84, true),
  };
  if (headerBytes + h.payloadBytes !== buffer.byteLength) {
    throw new Error('payload length does not match the message');
  }
  if (h.width < 1 || h.height < 1 || h.width > MAX_FRAME_SIDE || h.height > MAX_FRAME_SIDE) {
    throw new Error(`frame size ${h.width}x${h.height} out of range`);
  }
  if (h.codec !== CODEC_JPEG && h.codec !== CODEC_PNG) throw new Error(`unknown codec ${h.codec}`);
  return h;
}

// The image's MIME type for createImageBitmap.
export function frameMimeType(header) {
  return header.codec === CODEC_PNG ? 'image/png' : 'image/jpeg';
}

export function hello(token, name) {
  const m = { type: 'hello', protocol: PROTOCOL_VERSION, token };
  if (name) m.name = name;
  return m;
}

export function subscribe(views) {
  return { type: 'subscribe', views };
}

export function viewport(view, width, height) {
  const side = (v) => Math.min(MAX_VIEWPORT_SIDE, Math.max(1, Math.round(v)));
  return { type: 'viewport', view, width: side(width), height: side(height) };
}

// Error codes after which reconnecting cannot help.
export const FATAL_ERRORS = new Set(['bad_token', 'bad_version']);
