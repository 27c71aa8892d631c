// The gain editors of the design panel's controller section, one per method, built for the
// plant's states and inputs and starting from its default_design: the LQR weights (a Q grid,
// diagonal only by default, and R), the desired poles (conjugate pairs kept in step), and K
// entered directly. The read* functions give the request fields, errors naming the API field.
import { formatPole } from '../splane.js';
import { el as h } from '../dom.js';
import { FieldError, numInput, parseNumber, decimal, inputName } from './fields.js';

export function buildLqr(plant, init) {
  const names = plant.states;
  const n = names.length;
  const qInit = Array.isArray(init?.Q_diag) && init.Q_diag.length === n ? init.Q_diag : new Array(n).fill(1);
  const diagOnly = h('input', { type: 'checkbox', id: 'q-diagonal-only', checked: true });
  const q = [];
  const body = h('tbody');
  for (let i = 0; i < n; i++) {
    q.push([]);
    const tr = h('tr', {}, h('th', { scope: 'row', text: names[i] }));
    for (let j = 0; j < n; j++) {
      const input = numInput({
        value: i === j ? String(qInit[i]) : '0', disabled: i !== j, dataset: { q: `${i},${j}` },
        'aria-label': `Q[${i}][${j}] (${names[i]}, ${names[j]})`,
      });
      q[i].push(input);
      tr.append(h('td', { class: i === j ? 'diag' : 'off' }, input));
    }
    body.append(tr);
  }
  const grid = h('table', { id: 'q-grid', class: 'qgrid' },
    h('caption', { class: 'sr-only', text: 'State weight Q, rows and columns in state order' }),
    h('thead', {}, h('tr', {}, h('th', { scope: 'col', class: 'corner', text: 'Q' }), names.map((s) => h('th', { scope: 'col', text: s })))),
    body);
  const hintQ = h('p', { class: 'hint', text: 'Only the diagonal is sent (Q_diag). Uncheck to edit the full Q.' });
  // Q is symmetric: an off-diagonal entry sets its mirror.
  grid.addEventListener('input', (e) => {
    const [i, j] = (e.target.dataset.q || '').split(',').map(Number);
    if (i !== j && q[j]?.[i]) q[j][i].value = e.target.value;
  });
  diagOnly.addEventListener('change', () => {
    for (let i = 0; i < n; i++)
      for (let j = 0; j < n; j++) {
        if (i === j) continue;
        q[i][j].disabled = diagOnly.checked;
        if (diagOnly.checked) {
          q[i][j].value = '0';
          q[i][j].removeAttribute('aria-invalid');
        }
      }
    hintQ.textContent = diagOnly.checked
      ? 'Only the diagonal is sent (Q_diag). Uncheck to edit the full Q.'
      : 'The full Q is sent; it must be symmetric: an off-diagonal entry sets its mirror.';
  });
  const r = numInput({ id: 'r-input', value: typeof init?.R === 'number' ? String(init.R) : '1' });
  const el = h('div', { class: 'method-lqr' },
    h('div', { class: 'row' }, diagOnly, h('label', { for: 'q-diagonal-only', text: 'Diagonal Q only' })),
    h('div', { class: 'qgrid-scroll' }, grid),
    hintQ,
    h('div', { class: 'row' }, h('label', { for: 'r-input', text: 'R' }), r,
      h('span', { class: 'hint', text: `input weight (× I, ${plant.inputs.length} input${plant.inputs.length > 1 ? 's' : ''}); cost ∫ xᵀQx + uᵀRu dt` })));
  // A stored design's weights into the editor: {Q_diag} or a full {Q}, and R (a number).
  function set({ Q_diag, Q, R }) {
    const full = Array.isArray(Q);
    if (diagOnly.checked === full) {
      diagOnly.checked = !full;
      diagOnly.dispatchEvent(new Event('change'));
    }
    for (let i = 0; i < n; i++)
      for (let j = 0; j < n; j++) {
        if (full) q[i][j].value = String(Q[i][j]);
        else if (i === j) q[i][j].value = String(Q_diag[i]);
        q[i][j].removeAttribute('aria-invalid');
      }
    r.value = String(R);
    r.removeAttribute('aria-invalid');
  }
  return { el, q, diagOnly, r, set };
}

function negText(s) {
  const t = s.trim().replace(/^\+/, '');
  if (t === '' || decimal(t) === 0) return '0';
  return t.startsWith('-') ? t.slice(1) : `-${t}`;
}

export function buildPlace(plant, init) {
  const n = plant.states.length;
  const poles = Array.isArray(init?.poles) && init.poles.length === n
    ? init.poles.map((p) => (Array.isArray(p) ? p : [p, 0]))
    : Array.from({ length: n }, (_, k) => [-2 * (k + 1), 0]);
  const re = [], im = [], notes = [], rows = [];
  const body = h('tbody');
  for (let k = 0; k < n; k++) {
    re.push(numInput({ value: String(poles[k][0]), dataset: { poleRe: String(k) }, 'aria-label': `pole ${k + 1}, real part` }));
    im.push(numInput({ value: String(poles[k][1] ?? 0), dataset: { poleIm: String(k) }, 'aria-label': `pole ${k + 1}, imaginary part` }));
    notes.push(h('span', { class: 'hint' }));
    rows.push(h('tr', {}, h('th', { scope: 'row', text: String(k + 1) }), h('td', {}, re[k]), h('td', {}, im[k]), h('td', {}, notes[k])));
    body.append(rows[k]);
  }
  const table = h('table', { id: 'poles-list', class: 'poles-table' },
    h('caption', { class: 'sr-only', text: 'Desired closed-loop poles, s-plane' }),
    h('thead', {}, h('tr', {}, h('th', { scope: 'col', text: '#' }), h('th', { scope: 'col', text: 'Re (1/s)' }),
      h('th', { scope: 'col', text: 'Im (rad/s)' }), h('th', { scope: 'col' }, h('span', { class: 'sr-only', text: 'note' })))),
    body);
  // Which rows are the conjugates of the row above them: scan pairs from the top.
  const followers = () => {
    const f = new Array(n).fill(false);
    for (let k = 0; k < n; k++) {
      if (f[k]) continue;
      const v = decimal(im[k].value);
      if (Number.isFinite(v) && v !== 0 && k + 1 < n) f[k + 1] = true;
    }
    return f;
  };
  const refresh = (changed) => {
    const f = followers();
    for (let k = 0; k < n; k++) {
      rows[k].classList.toggle('mirror', f[k]);
      notes[k].textContent = f[k] ? `conjugate of ${k}` : '';
      if (f[k] && changed === k - 1) {
        re[k].value = re[k - 1].value.trim();
        im[k].value = negText(im[k - 1].value);
      }
    }
  };
  table.addEventListener('input', (e) => {
    const k = Number(e.target.dataset.poleRe ?? e.target.dataset.poleIm);
    if (Number.isInteger(k)) refresh(k);
  });
  refresh(-1);
  const el = h('div', { class: 'method-place' },
    table,
    h('p', { class: 'hint', text: 's-plane poles (the continuous model). Complex poles come in conjugate pairs: a non-zero Im fills the next row with its conjugate.' }));
  // Stored poles (n of them, each a number or [re, im]) into the editor.
  function set(list) {
    list.forEach((p, k) => {
      const [a, b] = Array.isArray(p) ? p : [p, 0];
      re[k].value = String(a);
      im[k].value = String(b ?? 0);
      re[k].removeAttribute('aria-invalid');
      im[k].removeAttribute('aria-invalid');
    });
    refresh(-1);
  }
  return { el, re, im, followers, set };
}

// copyLast(k): fills the editor with the last designed K (the copy button's action).
export function buildK(plant, copyLast) {
  const n = plant.states.length, m = plant.inputs.length;
  const k = [];
  const body = h('tbody');
  for (let i = 0; i < m; i++) {
    k.push([]);
    const tr = h('tr', {}, h('th', { scope: 'row', text: inputName(plant, i) }));
    for (let j = 0; j < n; j++) {
      const input = numInput({ dataset: { k: `${i},${j}` }, placeholder: '0', 'aria-label': `K[${i}][${j}] (${plant.states[j]})` });
      k[i].push(input);
      tr.append(h('td', {}, input));
    }
    body.append(tr);
  }
  const table = h('table', { id: 'k-editor', class: 'qgrid' },
    h('caption', { class: 'sr-only', text: 'Gain K, one column per state' }),
    h('thead', {}, h('tr', {}, h('th', { scope: 'col', class: 'corner', text: 'K' }), plant.states.map((s) => h('th', { scope: 'col', text: s })))),
    body);
  const copy = h('button', { type: 'button', id: 'k-copy', text: 'Use the last designed K', disabled: true });
  copy.addEventListener('click', () => copyLast(k));
  const el = h('div', { class: 'method-k' },
    h('div', { class: 'qgrid-scroll' }, table),
    h('div', { class: 'row' }, copy),
    h('p', { class: 'hint', text: 'u = −K x in SI units (V per m, rad, m/s, rad/s). Design shows K and the closed-loop poles eig(A − BK), computed in the browser.' }));
  // A stored gain (m x n) into the editor.
  const set = (K) => k.forEach((row, i) => row.forEach((input, j) => {
    input.value = String(K[i][j]);
    input.removeAttribute('aria-invalid');
  }));
  return { el, k, copy, set };
}

export function readLqr(ed, names) {
  const n = names.length;
  if (ed.diagOnly.checked) {
    const Q_diag = ed.q.map((row, i) => parseNumber(row[i], `Q_diag[${i}] (${names[i]})`));
    return { Q_diag, R: parseNumber(ed.r, 'R') };
  }
  const Q = [];
  for (let i = 0; i < n; i++) {
    Q.push([]);
    for (let j = 0; j < n; j++) Q[i].push(parseNumber(ed.q[i][j], `Q[${i}][${j}] (${names[i]}, ${names[j]})`));
  }
  return { Q, R: parseNumber(ed.r, 'R') };
}

export function readPoles(ed) {
  const n = ed.re.length;
  const f = ed.followers();
  const poles = [];
  for (let k = 0; k < n; k++) poles.push([parseNumber(ed.re[k], `poles[${k}].re`), parseNumber(ed.im[k], `poles[${k}].im`)]);
  for (let k = 0; k < n; k++) {
    const [re, im] = poles[k];
    if (f[k]) {
      const [pr, pi] = poles[k - 1];
      if (re !== pr || im !== -pi)
        throw new FieldError(`poles[${k}]`, `must be the conjugate of poles[${k - 1}], ${formatPole([pr, -pi], 6)}: complex poles come in pairs`,
          [ed.re[k], ed.im[k]]);
    } else if (im !== 0 && (k + 1 >= n || !f[k + 1])) {
      throw new FieldError(`poles[${k}]`, 'a complex pole needs its conjugate in the next row: make it real or add the pair', [ed.im[k]]);
    }
  }
  return poles.map(([re, im]) => (im === 0 ? re : [re, im]));
}
