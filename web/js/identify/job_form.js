// What to fit (POST /api/identify): the estimation and validation runs (stored runs of the
// chosen plant), the loop, and per parameter whether to estimate it, its initial guess,
// bounds and a tie; the spec as docs/cli.md "identify" has it. The plant says whether its
// parameters can be fitted (`identification.fit`) or only validated.
import { api } from '../api.js';
import { state } from '../state.js';
import { el as h } from '../dom.js';
import { decimal } from '../numbers.js';

export class SpecError extends Error {
  constructor(field, message, input) {
    super(message);
    this.field = field;
    this.input = input;
  }
}

function runLabel(r) {
  return `#${r.id} ${r.name || ''} (${r.source || 'simulated'}, ${r.status}, ${r.samples} samples)`.replace('  ', ' ');
}

export function createJobForm() {
  const data = h('select', { id: 'identify-data', multiple: true, size: 4, 'aria-label': 'Estimation runs' });
  const validation = h('select', { id: 'identify-validation', multiple: true, size: 4, 'aria-label': 'Validation runs' });
  const loop = h('select', { id: 'identify-loop', 'aria-label': 'Loop' },
    h('option', { value: 'open', text: 'open loop: the recorded input drives the model' }),
    h('option', { value: 'closed', text: 'closed loop: the run\'s gain K in the model\'s loop' }));
  const body = h('tbody');
  const table = h('table', { id: 'identify-params', class: 'params' },
    h('caption', { class: 'sr-only', text: 'Parameters to estimate, with initial guesses and bounds, SI units' }),
    h('thead', {}, h('tr', {}, ...['Estimate', 'Name', 'Initial', 'Min', 'Max', 'Tied'].map((t) => h('th', { scope: 'col', text: t })))),
    body);
  const noFit = h('p', { id: 'identify-no-fit', class: 'hint', hidden: true });
  const box = h('div', { class: 'id-section' },
    h('div', { class: 'id-runs' },
      h('div', {}, h('label', { for: 'identify-data', text: 'Estimation runs' }), data),
      h('div', {}, h('label', { for: 'identify-validation', text: 'Validation runs' }), validation)),
    h('div', { class: 'row' }, h('label', { for: 'identify-loop', text: 'Loop' }), loop),
    noFit,
    h('div', { class: 'params-scroll id-params' }, table));

  const runsOf = (sel) => [...sel.selectedOptions].map((o) => ({ run_id: Number(o.value) }));

  // The runs of the chosen plant that have ended, newest first; the selection kept.
  async function loadRuns(select) {
    if (!state.plant) return;
    const keep = new Set([...data.selectedOptions].map((o) => o.value));
    const keepV = new Set([...validation.selectedOptions].map((o) => o.value));
    const r = await api.runs({ plant: state.plant.id, limit: 200 });
    const runs = r.runs.filter((x) => x.status !== 'running' && x.status !== 'queued' && x.samples > 1);
    for (const [sel, kept] of [[data, keep], [validation, keepV]]) {
      sel.replaceChildren(...runs.map((x) => h('option', { value: String(x.id), text: runLabel(x), selected: kept.has(String(x.id)) })));
    }
    if (select !== undefined) {
      for (const o of data.options) o.selected = o.value === String(select);
    }
  }

  function buildParams() {
    body.replaceChildren();
    const plant = state.plant;
    if (!plant) return;
    const canFit = !plant.identification || plant.identification.fit !== false;
    noFit.hidden = canFit;
    noFit.textContent = canFit ? '' : `Parameters of this plant cannot be fitted (${plant.identification.reason}); a validation of the given ones runs.`;
    table.hidden = !canFit;
    for (const p of plant.parameters) {
      const tie = h('select', { dataset: { tie: p.name }, 'aria-label': `${p.name}: tied to` },
        h('option', { value: '', text: '—' }),
        ...plant.parameters.filter((q) => q.name !== p.name).map((q) => h('option', { value: q.name, text: `${q.name} (${q.unit})` })));
      const num = (key, value, label) => h('input', { type: 'text', inputmode: 'decimal', class: 'num', value, dataset: { [key]: p.name }, 'aria-label': `${p.name}: ${label}` });
      body.append(h('tr', { dataset: { name: p.name }, title: p.description },
        h('td', {}, h('input', { type: 'checkbox', dataset: { estimate: p.name }, 'aria-label': `estimate ${p.name}` })),
        h('th', { scope: 'row' }, h('code', { text: p.name }), h('span', { class: 'unit', text: ` ${p.unit === '-' ? '' : p.unit}` })),
        h('td', {}, num('initial', String(p.value), 'initial guess')),
        h('td', {}, num('min', p.value > 0 ? String(p.value / 100) : '', 'lower bound')),
        h('td', {}, num('max', p.value > 0 ? String(p.value * 100) : '', 'upper bound')),
        h('td', {}, tie)));
    }
  }

  // The identify spec; SpecError for what the form can tell is wrong before asking.
  function spec() {
    const plant = state.plant;
    if (!plant) throw new SpecError('plant', 'no plant loaded yet', null);
    const out = { plant: plant.id, data: runsOf(data), loop: loop.value, estimate: {} };
    if (Object.keys(state.params || {}).length) out.params = { ...state.params };
    const v = runsOf(validation);
    if (v.length) out.validation = v;
    if (!out.data.length) throw new SpecError('data', 'choose at least one estimation run', data);
    for (const box of body.querySelectorAll('input[data-estimate]')) {
      if (!box.checked) continue;
      const name = box.dataset.estimate;
      const g = {};
      for (const key of ['initial', 'min', 'max']) {
        const input = body.querySelector(`input[data-${key}="${CSS.escape(name)}"]`);
        const s = input.value.trim();
        if (s === '' && key !== 'initial') continue;
        const x = decimal(s);
        if (x === null || !Number.isFinite(x)) throw new SpecError(`estimate.${name}.${key}`, `${name}: ${key} is not a number: "${s}"`, input);
        g[key] = x;
      }
      const tie = body.querySelector(`select[data-tie="${CSS.escape(name)}"]`).value;
      if (tie) g.tied = [tie];
      out.estimate[name] = g;
    }
    return out;
  }

  // The input a server error's field names, if the form has it.
  function inputFor(field) {
    const m = /^estimate\.([^.]+)(?:\.(initial|min|max|tied))?$/.exec(field || '');
    if (m) {
      const key = m[2] === 'tied' ? null : (m[2] || 'initial');
      return key ? body.querySelector(`input[data-${key}="${CSS.escape(m[1])}"]`) : body.querySelector(`select[data-tie="${CSS.escape(m[1])}"]`);
    }
    if (/^data/.test(field || '')) return data;
    if (/^validation/.test(field || '')) return validation;
    return null;
  }

  return { box, loadRuns, buildParams, spec, inputFor };
}
