// The header row of a CSV the student picked, read as the server's reader reads it
// (requests/csv_reader.hpp): the first non-blank line, a UTF-8 BOM dropped, the delimiter the
// first of ',', ';' or tab outside quotes, names optionally in double quotes ("" for a quote).
export function csvHeader(text) {
  const lines = text.replace(/^\uFEFF/, '').split(/\r?\n/);
  const line = lines.find((l) => l.trim() !== '') || '';
  let delim = ',';
  let quoted = false;
  for (const ch of line) {
    if (ch === '"') quoted = !quoted;
    else if (!quoted && (ch === ',' || ch === ';' || ch === '\t')) {
      delim = ch;
      break;
    }
  }
  const names = [];
  let cur = '';
  quoted = false;
  for (let i = 0; i < line.length; i += 1) {
    const ch = line[i];
    if (ch === '"') {
      if (quoted && line[i + 1] === '"') {
        cur += '"';
        i += 1;
      } else {
        quoted = !quoted;
      }
    } else if (ch === delim && !quoted) {
      names.push(cur.trim());
      cur = '';
    } else {
      cur += ch;
    }
  }
  names.push(cur.trim());
  return names.filter((n) => n !== '');
}

// The units a column may be given in, by what it is read as (requests/column_mapping.hpp).
export const UNITS = {
  s: ['s', 'ms', 'us'],
  rad: ['rad', 'deg', 'rev'],
  'rad/s': ['rad/s', 'deg/s', 'rpm'],
  m: ['m', 'cm', 'mm'],
  'm/s': ['m/s', 'cm/s', 'mm/s'],
  V: ['V', 'mV'],
};

// A unit as Fulcrum's CSV header writes it after a name (core/runtime/csv_writer.hpp:
// "theta_rad", "x_c_dot_m_per_s", "u_V"): letters, optionally "_per_" and letters.
const UNIT_SUFFIX = /^[a-z]+(_per_[a-z]+)?[0-9]?$/i;

// The column a role most likely is: its own name, "<name>_meas", one of `aliases`, or one of
// the first two with a unit after it (an exported run's header).
export function guessColumn(names, name, aliases = []) {
  const lower = names.map((n) => n.toLowerCase());
  for (const c of [name, `${name}_meas`, ...aliases]) {
    const i = lower.indexOf(c.toLowerCase());
    if (i >= 0) return names[i];
  }
  for (const c of [`${name}_meas`, name]) {
    const prefix = `${c.toLowerCase()}_`;
    const i = lower.findIndex((n) => n.startsWith(prefix) && UNIT_SUFFIX.test(n.slice(prefix.length)));
    if (i >= 0) return names[i];
  }
  return '';
}
