// Holds web/outline.js to the shared table of bird's-eye outline cases (outline_cases.json), the
// table tests/client/outline_test.cpp holds the GLFW client's client/outline.cpp to: every case's
// outlines, in order, with the listed owner, label, colour, visibility, anchor and segments, every
// number within 1e-6 pixels (the client draws in doubles as this module does; the colours are
// the client's floats, within 1e-7 of the palette's decimals).
//
//   // table: outline_cases.json, parsed (however the test page is served it)
//   const { passed, failures } = runOutlineCases(await import('/outline.js'), table);

export const TOLERANCE_PX = 1e-6;

const near = (e, a) => typeof e === 'number' && typeof a === 'number' &&
  Math.abs(e - a) <= TOLERANCE_PX;
const nearPoint = (e, a) => Array.isArray(e) && Array.isArray(a) && e.length === 2 &&
  a.length === 2 && near(e[0], a[0]) && near(e[1], a[1]);
const text = (v) => JSON.stringify(v);

// The differences of one case's outlines from the table's, as "case: what differed" lines.
function caseFailures(outlineModule, c) {
  const failures = [];
  const fail = (what) => failures.push(`${c.name}: ${what}`);
  let outlines;
  try {
    outlines = outlineModule.lensOutlines(c.state, c.aspect, c.rect);
  } catch (e) {
    fail(`lensOutlines threw ${e}`);
    return failures;
  }
  const expect = c.expect || [];
  if (!Array.isArray(outlines) || outlines.length !== expect.length) {
    fail(`${Array.isArray(outlines) ? outlines.length : text(outlines)} outlines, ` +
      `the table lists ${expect.length}`);
    return failures;
  }
  expect.forEach((e, i) => {
    const o = outlines[i];
    const at = `outline ${i} (${e.owner})`;
    if (o.owner !== e.owner) fail(`${at}: owner ${text(o.owner)}`);
    if (o.label !== e.label) {
      fail(`${at}: label ${text(o.label)}, the table lists ${text(e.label)}`);
    }
    if (o.visible !== e.visible) fail(`${at}: visible ${o.visible}`);
    const c4 = o.colour ? [o.colour.r, o.colour.g, o.colour.b, o.colour.a] : [];
    const colourNear = Array.isArray(e.colour) && e.colour.length === 4 &&
      e.colour.every((v, k) => near(v, c4[k]));
    if (!colourNear) {
      fail(`${at}: colour ${text(o.colour)}, the table lists ${text(e.colour)}`);
    }
    if (!nearPoint(e.anchor, o.anchor)) {
      fail(`${at}: anchor ${text(o.anchor)}, the table lists ${text(e.anchor)}`);
    }
    const segments = e.segments || [];
    if (!Array.isArray(o.segments) || o.segments.length !== segments.length) {
      fail(`${at}: ${o.segments && o.segments.length} segment ends, ` +
        `the table lists ${segments.length}`);
      return;
    }
    segments.forEach((p, k) => {
      if (!nearPoint(p, o.segments[k])) {
        fail(`${at}: segment end ${k} ${text(o.segments[k])}, the table lists ${text(p)}`);
      }
    });
  });
  return failures;
}

// Runs every case of `table` (outline_cases.json, parsed: {cases: [...]}, or the list itself)
// through `outlineModule` (web/outline.js): {passed, failures: ["case: what differed", ...]}.
export function runOutlineCases(outlineModule, table) {
  const cases = Array.isArray(table) ? table : (table && table.cases) || [];
  const failures = [];
  if (cases.length === 0) failures.push('table: no cases');
  for (const c of cases) failures.push(...caseFailures(outlineModule, c));
  return { passed: failures.length === 0, failures };
}
