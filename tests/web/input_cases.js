// Runs the shared input cases (tests/web/input_cases.json) through web/input.js: the same table
// tests/client/input_test.cpp runs through the GLFW client's InputMapper, so that the browser
// viewer and the GLFW client map every key, drag and wheel notch alike. The table's "about" says
// what a case holds and how results compare.
//
//   const m = await import('/input.js');
//   const { passed, failures } = runInputCases(m, table);  // table: the parsed JSON file
//
// `m` is the module's namespace; nothing here touches the DOM, so node runs it as well.

// The table names keys as GLFW does (GLFW_KEY_ without the prefix); the viewer gets
// KeyboardEvent.code strings (the same physical keys on a US layout).
const NAMED_KEYS = {
  SPACE: 'Space',
  TAB: 'Tab',
  ESCAPE: 'Escape',
  ENTER: 'Enter',
  BACKSPACE: 'Backspace',
  INSERT: 'Insert',
  DELETE: 'Delete',
  HOME: 'Home',
  END: 'End',
  UP: 'ArrowUp',
  DOWN: 'ArrowDown',
  LEFT: 'ArrowLeft',
  RIGHT: 'ArrowRight',
  PAGE_UP: 'PageUp',
  PAGE_DOWN: 'PageDown',
  LEFT_BRACKET: 'BracketLeft',
  RIGHT_BRACKET: 'BracketRight',
  MINUS: 'Minus',
  EQUAL: 'Equal',
  COMMA: 'Comma',
  PERIOD: 'Period',
  SLASH: 'Slash',
  BACKSLASH: 'Backslash',
  SEMICOLON: 'Semicolon',
  APOSTROPHE: 'Quote',
  GRAVE_ACCENT: 'Backquote',
};

export function keyCodeOf(name) {
  if (/^[A-Z]$/.test(name)) return 'Key' + name;
  if (/^[0-9]$/.test(name)) return 'Digit' + name;
  let m = /^KP_([0-9])$/.exec(name);
  if (m) return 'Numpad' + m[1];
  m = /^F([1-9]|1[0-9]|2[0-5])$/.exec(name);
  if (m) return name;
  if (Object.prototype.hasOwnProperty.call(NAMED_KEYS, name)) return NAMED_KEYS[name];
  throw new Error('unknown key name ' + JSON.stringify(name));
}

function isObject(v) {
  return v !== null && typeof v === 'object' && !Array.isArray(v);
}

// `partial` over `defaults`, refusing members the defaults do not have (a misspelt member would
// otherwise test nothing).
function mergeOver(defaults, partial, what) {
  if (!isObject(partial)) throw new Error(what + ' is not an object');
  const out = Object.assign({}, defaults);
  for (const [k, v] of Object.entries(partial)) {
    if (!Object.prototype.hasOwnProperty.call(defaults, k)) {
      throw new Error('unknown ' + what + ' member ' + JSON.stringify(k));
    }
    out[k] = v;
  }
  return out;
}

function contextOf(m, partial) {
  const defaults = m.emptyContext();
  const camera = defaults.camera;
  const c = mergeOver(defaults, partial || {}, 'context');
  if (partial && 'camera' in partial) c.camera = mergeOver(camera, partial.camera, 'camera');
  if (partial && isObject(partial.initialCamera)) {
    c.initialCamera = mergeOver(camera, partial.initialCamera, 'initialCamera');
  }
  return c;
}

function close(a, b) {
  return Math.abs(a - b) <= 1e-9 * Math.max(1, Math.abs(a), Math.abs(b));
}

// The first difference of `got` from `want` as "path: what", or null when they agree.
function difference(want, got, path) {
  const at = path || '/';
  if (typeof want === 'number') {
    if (typeof got !== 'number') return at + ': expected ' + want + ', got ' + JSON.stringify(got);
    return close(want, got) ? null : at + ': expected ' + want + ', got ' + got;
  }
  if (Array.isArray(want)) {
    if (!Array.isArray(got) || got.length !== want.length) {
      return at + ': expected ' + JSON.stringify(want) + ', got ' + JSON.stringify(got);
    }
    for (let i = 0; i < want.length; ++i) {
      const d = difference(want[i], got[i], path + '/' + i);
      if (d) return d;
    }
    return null;
  }
  if (isObject(want)) {
    if (!isObject(got)) return at + ': expected an object, got ' + JSON.stringify(got);
    for (const k of Object.keys(want)) {
      if (!(k in got)) return path + '/' + k + ': missing';
    }
    for (const k of Object.keys(got)) {
      if (!(k in want)) return path + '/' + k + ': not expected (' + JSON.stringify(got[k]) + ')';
    }
    for (const k of Object.keys(want)) {
      const d = difference(want[k], got[k], path + '/' + k);
      if (d) return d;
    }
    return null;
  }
  return want === got ? null : at + ': expected ' + JSON.stringify(want) + ', got ' +
    JSON.stringify(got);
}

// One case: null when it maps as listed, else what differed.
function runCase(m, c) {
  const ctx = contextOf(m, c.context);
  const mapper = new m.InputMapper();
  const got = [];
  let ui = 'none';
  let switchView = null;
  for (const e of c.events) {
    const mods = e.mods || 0;
    if ('key' in e) {
      const r = mapper.key(keyCodeOf(e.key), mods, ctx);
      got.push(...r.messages);
      if (r.ui !== 'none') ui = r.ui;
      if (r.switchView !== null) switchView = r.switchView;
    } else if ('button' in e) {
      mapper.mouseButton(e.button, e.pressed, mods);
    } else if ('move' in e) {
      mapper.mouseMove(e.move[0], e.move[1], mods, ctx);
    } else if ('scroll' in e) {
      mapper.scroll(e.scroll, ctx);
    } else if ('flush' in e) {
      got.push(...mapper.flush());
    } else {
      return 'unknown event ' + JSON.stringify(e);
    }
  }
  const want = c.expect;
  if (got.length !== want.length) {
    return 'expected ' + want.length + ' messages, got ' + got.length + ': ' + JSON.stringify(got);
  }
  for (let i = 0; i < want.length; ++i) {
    const d = difference(want[i], got[i], '');
    if (d) return 'message ' + i + ' (' + want[i].type + ') ' + d;
  }
  const wantUi = c.ui || 'none';
  if (ui !== wantUi) return 'ui: expected ' + wantUi + ', got ' + ui;
  const wantView = 'switch_view' in c ? c.switch_view : null;
  if (switchView !== wantView) {
    return 'switch_view: expected ' + JSON.stringify(wantView) + ', got ' +
      JSON.stringify(switchView);
  }
  const wantTarget = c.target || '';
  if (mapper.target !== wantTarget) {
    return 'target: expected ' + JSON.stringify(wantTarget) + ', got ' +
      JSON.stringify(mapper.target);
  }
  return null;
}

// Every case of `table` through `m`'s InputMapper, and `m.keyMapLines()` against the table's
// keymap_lines. passed: the checks that held (each case, and the key map); failures: one line
// per check that did not, "name: what differed".
export function runInputCases(m, table) {
  let passed = 0;
  const failures = [];
  const lines = m.keyMapLines();
  const wantLines = table.keymap_lines || [];
  let keymap = null;
  if (lines.length !== wantLines.length) {
    keymap = 'expected ' + wantLines.length + ' lines, got ' + lines.length;
  } else {
    const i = lines.findIndex((l, j) => l !== wantLines[j]);
    if (i >= 0) keymap = 'line ' + i + ': expected ' + JSON.stringify(wantLines[i]) + ', got ' +
      JSON.stringify(lines[i]);
  }
  if (keymap) {
    failures.push('keymap_lines: ' + keymap);
  } else {
    ++passed;
  }
  for (const c of table.cases || []) {
    let why;
    try {
      why = runCase(m, c);
    } catch (e) {
      why = 'threw ' + (e && e.message ? e.message : String(e));
    }
    if (why) {
      failures.push(c.name + ': ' + why);
    } else {
      ++passed;
    }
  }
  return { passed, failures };
}
