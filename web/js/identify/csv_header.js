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

// The column a role most likely is: its own name, "<name>_meas", one of `aliases`, or, with
// `unit` (the SI unit the form reads it in), the first two as Fulcrum's CSV header writes them
// in that unit (core/runtime/csv_writer.hpp: "theta_rad", "x_c_dot_m_per_s", "u_V"), so an
// exported run maps itself and a "theta_deg" is not guessed as radians.
export function guessColumn(names, name, aliases = [], unit = '') {
  const lower = names.map((n) => n.toLowerCase());
  const token = unit.replace('/', '_per_');
  const withUnit = unit ? [`${name}_meas_${token}`, `${name}_${token}`] : [];
  for (const c of [name, `${name}_meas`, ...aliases, ...withUnit]) {
    const i = lower.indexOf(c.toLowerCase());
    if (i >= 0) return names[i];
  }
  return '';
}
