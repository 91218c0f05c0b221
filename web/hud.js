// The HUD over the view, as the GLFW client draws it (client/hud.cpp): the depth tool (a pie whose
// full turn is the context depth along the view axis, the lens's share dark grey, the
// sub-volume's green) and the text lines: who and where, the lens acted on, controllers and
// locks, the patient and the label under the lens (study.js), the connection, frame rate and input-to-frame latency, the last error.

const clamp01 = (v) => Math.min(1, Math.max(0, v));

// Arc extents in turns (0 = 12 o'clock, clockwise) from a frame header's depth-tool numbers.
export function pieArcs(lensStart, lensEnd, subvolumeStart, subvolumeEnd) {
  const lensFrom = clamp01(Math.min(lensStart, lensEnd));
  const lensTo = clamp01(Math.max(lensStart, lensEnd));
  // The sub-volume's fractions are of the lens depth; the unclamped lens extent places them.
  const s0 = clamp01(Math.min(subvolumeStart, subvolumeEnd));
  const s1 = clamp01(Math.max(subvolumeStart, subvolumeEnd));
  const len = lensEnd - lensStart;
  let f = lensStart + len * s0;
  let t = lensStart + len * s1;
  if (f > t) [f, t] = [t, f];
  const inLens = (v) => Math.min(lensTo, Math.max(lensFrom, clamp01(v)));
  return { lensFrom, lensTo, subFrom: inLens(f), subTo: inLens(t) };
}

// Where the pie goes in a view of width x height (CSS pixels): bottom right, as the client's.
export function piePlacement(width, height) {
  const r = Math.min(48, Math.max(12, Math.min(width, height) * 0.08));
  return { cx: width - r - 10, cy: height - r - 10, radius: r };
}

function sector(ctx, cx, cy, r, from, to, colour) {
  if (to <= from) return;
  const a0 = -Math.PI / 2 + from * 2 * Math.PI;
  const a1 = -Math.PI / 2 + to * 2 * Math.PI;
  ctx.beginPath();
  ctx.moveTo(cx, cy);
  ctx.arc(cx, cy, r, a0, a1);
  ctx.closePath();
  ctx.fillStyle = colour;
  ctx.fill();
}

// Draws the depth tool of `header` (needs its depth-valid flag) on a 2D context in CSS pixels.
export function drawPie(ctx, width, height, header) {
  const p = piePlacement(width, height);
  const a = pieArcs(header.lensStart, header.lensEnd, header.subvolumeStart, header.subvolumeEnd);
  sector(ctx, p.cx, p.cy, p.radius, 0, 1, 'rgba(217,217,217,0.85)');
  sector(ctx, p.cx, p.cy, p.radius, a.lensFrom, a.lensTo, 'rgba(89,89,89,0.95)');
  sector(ctx, p.cx, p.cy, p.radius, a.subFrom, a.subTo, 'rgb(26,204,51)');
  ctx.fillStyle = 'white';
  ctx.font = '12px sans-serif';
  ctx.textAlign = 'center';
  ctx.fillText(`${header.contextDepthMm.toFixed(0)} mm`, p.cx, p.cy - p.radius - 6);
}

// The "who controls whose lens" lines of a state message.
export function controlLines(state) {
  const lines = [];
  for (const u of state?.users ?? []) {
    const locks = u.locks ?? {};
    let lockText = '';
    if (locks.depth_only === true) {
      lockText = 'depth only';
    } else {
      const names = { translation: ['tx', 'ty', 'tz'], rotation: ['rx', 'ry', 'rz'] };
      const on = [];
      for (const k of ['translation', 'rotation']) {
        const a = locks[k];
        if (!Array.isArray(a) || a.length !== 3) continue;
        a.forEach((b, i) => { if (b === true) on.push(names[k][i]); });
      }
      lockText = on.join(' ');
    }
    const controller = typeof u.controller === 'string' ? u.controller : '';
    if (!controller && !lockText) continue;
    let line = controller ? `${controller} controls ${u.id}` : `${u.id}`;
    if (lockText) line += ` (locked: ${lockText})`;
    lines.push(line);
  }
  return lines;
}

// The HUD's text lines, each {text, warn}.
export function hudLines(info) {
  const lines = [];
  lines.push({ text: `${info.name} (${info.role})  view ${info.view}`, warn: false });
  if (info.patient) lines.push({ text: info.patient, warn: false });
  if (info.acting) lines.push({ text: `acting on ${info.acting}`, warn: false });
  if (info.label) lines.push({ text: info.label, warn: false });
  for (const c of info.control) lines.push({ text: c, warn: false });
  lines.push({ text: info.connection, warn: info.connection !== 'connected' });
  let perf = `${info.fps.toFixed(1)} fps`;
  perf += info.latencyMs >= 0 ? `  latency ${info.latencyMs.toFixed(0)} ms` : '  latency -';
  if (info.decodeFailures) perf += `  decode failures ${info.decodeFailures}`;
  lines.push({ text: perf, warn: false });
  if (info.notice) lines.push({ text: info.notice, warn: false });
  if (info.error) lines.push({ text: `error: ${info.error}`, warn: true });
  return lines;
}
