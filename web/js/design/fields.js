// The design panel's input helpers: number and list parsing with errors naming the API field,
// marking inputs invalid, and the small DOM pieces every section of the panel uses.
import { el as h } from '../dom.js';
import { NUM, UNUM, DECIMAL, decimal } from '../numbers.js';

export { decimal };

// A problem with an editor field: `field` in the API's naming (Q_diag[1], poles[2], params.m_c).
export class FieldError extends Error {
  constructor(field, problem, inputs = []) {
    super(`${field}: ${problem}`);
    this.field = field;
    this.inputs = inputs;
  }
}

export const numInput = (attrs) =>
  h('input', { type: 'text', inputmode: 'decimal', autocomplete: 'off', spellcheck: 'false', class: 'num', ...attrs });

export function panelSection(title, id, ...content) {
  return h('details', { class: 'dp-section', id, open: true },
    h('summary', {}, h('h3', { text: title })), ...content);
}

// "u (V)" for a single input, "u0 (V)", "u1 (V)" for several: the API lists the inputs by unit.
export const inputName = (plant, i) => `${plant.inputs.length > 1 ? `u${i}` : 'u'}${plant.inputs[i] ? ` (${plant.inputs[i]})` : ''}`;

function notANumber(field, s, inputs) {
  if (s.includes(',')) return new FieldError(field, `is not a number: "${s}": use "." as the decimal point`, inputs);
  if (DECIMAL.test(s)) return new FieldError(field, `is out of range: "${s}"`, inputs);
  return new FieldError(field, `is not a number: "${s}" (decimal only, e.g. -1.5 or 2e-3)`, inputs);
}

export function parseNumber(input, field, { allowEmpty = false } = {}) {
  const s = input.value.trim();
  if (s === '') {
    if (allowEmpty) return undefined;
    throw new FieldError(field, 'is empty: enter a number', [input]);
  }
  const v = decimal(s);
  if (Number.isNaN(v)) throw notANumber(field, s, [input]);
  return v;
}

// A list of numbers, as the panel displays them (splane.js formatPole): items separated by
// commas or semicolons (or spaces); with `complex`, an item may be "re + imj" or "re - imj",
// spaces around the sign allowed, and "re ± imj" stands for the conjugate pair.
//   "1, 2 3; 4" -> [1, 2, 3, 4];  "-30 + 5j, -50" -> [[-30, 5], -50];  "-3 ± 2j" -> [[-3, 2], [-3, -2]]
const REAL_AT = new RegExp(String.raw`(${NUM})(?=\s|$)`, 'iy');
const COMPLEX_AT = new RegExp(String.raw`(${NUM})\s*([+\-±])\s*(${UNUM})\s*[ij](?=\s|$)`, 'iy');
export function parseList(input, field, { complex = false, allowEmpty = false } = {}) {
  const s = input.value.trim();
  if (s === '') {
    if (allowEmpty) return undefined;
    throw new FieldError(field, 'is empty: enter numbers separated by commas', [input]);
  }
  const out = [];
  for (const chunk of s.split(/[,;]/).map((t) => t.trim())) {
    if (chunk === '') continue;
    let pos = 0;
    while (pos < chunk.length) {
      let m = null;
      if (complex) {
        COMPLEX_AT.lastIndex = pos;
        m = COMPLEX_AT.exec(chunk);
      }
      if (m) {
        const re = Number(m[1]), im = Number(m[3]);
        if (!Number.isFinite(re) || !Number.isFinite(im)) m = null;
        else if (m[2] === '±') out.push([re, im], [re, -im]);
        else out.push([re, m[2] === '-' ? -im : im]);
      } else {
        REAL_AT.lastIndex = pos;
        m = REAL_AT.exec(chunk);
        if (m && Number.isFinite(Number(m[1]))) out.push(Number(m[1]));
        else m = null;
      }
      if (!m) {
        const rest = chunk.slice(pos);
        const where = rest === chunk ? `"${chunk}"` : `"${rest}" (in "${chunk}")`;
        throw new FieldError(field, `${where} is not a number${complex ? ' (complex: -3 + 2j, or -3 ± 2j for a pair)' : ''}`, [input]);
      }
      pos += m[0].length;
      while (pos < chunk.length && /\s/.test(chunk[pos])) pos++;
    }
  }
  if (!out.length) throw new FieldError(field, 'is empty: enter numbers separated by commas', [input]);
  return out;
}

// A pole [re, im] as parseList reads it back: "-30", "-30 + 5j", "-30 - 5j" (full precision).
export function poleText([re, im]) {
  if (!im) return String(re);
  return `${re} ${im < 0 ? '-' : '+'} ${Math.abs(im)}j`;
}

export function setInvalid(inputs, message) {
  for (const i of inputs) {
    if (!i) continue;
    i.setAttribute('aria-invalid', 'true');
    if (message) i.dataset.error = message;
  }
}

export function clearInvalid(root) {
  for (const i of root.querySelectorAll('[aria-invalid="true"]')) {
    i.removeAttribute('aria-invalid');
    delete i.dataset.error;
  }
}

// Wraps an event handler so that an exception, thrown or rejected, goes to report(e) (the
// panel shows it in #design-error) instead of an unhandled rejection.
export const guard = (report, fn) => (...args) => {
  try {
    const r = fn(...args);
    if (r && typeof r.catch === 'function') r.catch(report);
  } catch (e) {
    report(e);
  }
};
