// The HUD's lines about what is on the screen: the patient and study (welcome.study, sent only to
// roles allowed to see them) and the label under the lens centre (state.users[].label). The GLFW
// client's client/study_text.cpp in JavaScript; tests/web/study_cases.json holds the two together.

const text = (j, key) => (j && typeof j === 'object' && typeof j[key] === 'string' ? j[key] : '');

// DICOM's "FAMILY^GIVEN^MIDDLE^PREFIX^SUFFIX" as "FAMILY, GIVEN MIDDLE PREFIX SUFFIX".
export function dicomPersonName(pn) {
  if (!pn.includes('^')) return pn;
  const [family, ...others] = pn.split('^');
  const rest = others.filter((p) => p !== '').join(' ');
  if (family === '') return rest;
  return rest === '' ? family : `${family}, ${rest}`;
}

// "YYYYMMDD" as "YYYY-MM-DD".
export function dicomDate(da) {
  return /^[0-9]{8}$/.test(da) ? `${da.slice(0, 4)}-${da.slice(4, 6)}-${da.slice(6, 8)}` : da;
}

// "patient DOE, JANE (12345)  2024-01-31  HEAD  series: AXIAL 1mm"; '' without a study.
export function patientLine(welcome) {
  const study = welcome && typeof welcome === 'object' ? welcome.study : undefined;
  if (!study || typeof study !== 'object' || Array.isArray(study)) return '';
  const parts = [];
  const add = (s) => { if (s !== '') parts.push(s); };
  const p = study.patient;
  if (p && typeof p === 'object' && !Array.isArray(p)) {
    const name = dicomPersonName(text(p, 'name'));
    const id = text(p, 'id');
    let who = name;
    if (id !== '') who += `${who === '' ? '(' : ' ('}${id})`;
    if (who !== '') add(`patient ${who}`);
    add(dicomDate(text(p, 'study_date')));
    add(text(p, 'study_description'));
  }
  const series = Array.isArray(study.series)
    ? study.series.map((e) => text(e, 'series_description')).filter((d) => d !== '') : [];
  if (series.length) add(`series: ${series.join(', ')}`);
  return parts.join('  ');
}

// "label 17: Brodmann area 17", "label 17", "no label here", or '' when there is no label map.
export function labelLine(state, userId) {
  const users = state && Array.isArray(state.users) ? state.users : [];
  const u = users.find((x) => x && text(x, 'id') === userId);
  const label = u ? u.label : undefined;
  if (!label || typeof label !== 'object' || !Number.isInteger(label.id)) return '';
  if (label.id === 0) return 'no label here';
  const name = text(label, 'name');
  return `label ${label.id}${name === '' ? '' : `: ${name}`}`;
}
