// The design panel's Parameters section: one input per plant parameter (SI units), the
// overrides of the defaults, and the model update they trigger (POST /api/plants/{id}/model,
// debounced) and state.paramsReady() for the Run panel.
//
// Shares through state.js: state.params (the overrides the server accepted) and state.plant
// (replaced by each model answer).
import { api, ApiError } from '../api.js';
import { state } from '../state.js';
import { el as h } from '../dom.js';
import { FieldError, numInput, panelSection, parseNumber, decimal, setInvalid, clearInvalid, guard } from './fields.js';
import { inWords } from '../field_words.js';

const DEBOUNCE_MS = 300;
const PARAMS_CHANGED = 'The parameters changed since this design: K is stale. Press Design to update it.';

// A parameter's value for its input: at most 10 significant digits, so 5.7197916666666667e-5
// fits the field; the exact default stays in use while the text is unchanged.
function paramText(v) {
  const full = String(v);
  if (full.length <= 11) return full;
  const short = Number(v.toPrecision(10));
  const a = Math.abs(short);
  return a !== 0 && (a < 1e-3 || a >= 1e9) ? short.toExponential() : String(short);
}

// deps: plantId() (the committed plant), edited(reason) (the design depends on the
// parameters), summary (model_summary.js: render, setStatus, setOutdated), onModel(detail)
// (a new model is in: redraw what depends on it), reportUnexpected(e).
export function createParameters({ plantId, edited, summary, onModel, reportUnexpected }) {
  const body = h('tbody');
  const table = h('table', { id: 'params-table', class: 'params' },
    h('caption', { class: 'sr-only', text: 'Plant parameters, SI units; edit a value to update the model' }),
    h('thead', {}, h('tr', {}, h('th', { scope: 'col', text: 'Name' }), h('th', { scope: 'col', text: 'Value' }),
      h('th', { scope: 'col', text: 'Unit' }))),
    body);
  const error = h('div', { id: 'params-error', class: 'error', role: 'alert' });
  const editedNote = h('span', { class: 'hint', id: 'params-edited', 'aria-live': 'polite' });
  const reset = h('button', { type: 'button', id: 'params-reset', text: 'Reset to defaults', disabled: true });
  const summaryNote = h('span', { class: 'summary-note' });
  const section = panelSection('Parameters', 'dp-params',
    h('p', { class: 'hint', text: 'SI units; hover a name for its meaning. The model updates as you type.' }),
    h('div', { class: 'params-scroll' }, table),
    error,
    h('div', { class: 'row' }, reset, editedNote));
  section.querySelector('summary').append(summaryNote);

  let defaults = {};      // parameter name -> default value
  let defaultText = {};   // parameter name -> the default as shown (text left as is = the exact default)
  let modelSeq = 0;       // bumps on every update: late answers are dropped
  let modelTimer = null;
  let modelPending = null; // the promise of the running model update
  let modelError = null;  // {field, message} when the latest model update failed, else null

  const input = (name) => body.querySelector(`input[data-param="${CSS.escape(name)}"]`);

  // A new plant: its parameters at their defaults, nothing pending for the old one.
  function reset_(plant) {
    clearTimeout(modelTimer);
    modelTimer = null;
    modelSeq++;
    modelPending = null;
    modelError = null;
    error.textContent = '';
    summary.setOutdated(false);
    defaults = Object.fromEntries(plant.parameters.map((p) => [p.name, p.value]));
    defaultText = Object.fromEntries(plant.parameters.map((p) => [p.name, paramText(p.value)]));
    body.replaceChildren();
    for (const p of plant.parameters) {
      const inputId = `param-${p.name}`;
      const descId = `param-desc-${p.name}`;
      const field = numInput({
        id: inputId, value: paramText(p.value), title: `${p.description} (default ${p.value} ${p.unit})`,
        'aria-describedby': descId, dataset: { param: p.name },
      });
      body.append(h('tr', { dataset: { name: p.name } },
        h('th', { scope: 'row' }, h('label', { for: inputId, title: p.description }, h('code', { text: p.name }))),
        h('td', {}, field, h('span', { class: 'sr-only', id: descId, text: `${p.description}; default ${p.value} ${p.unit}` })),
        h('td', { class: 'unit', text: p.unit === '-' ? '–' : p.unit, title: p.unit === '-' ? 'dimensionless' : p.unit })));
    }
    updateEditedMarks();
  }

  // The overrides: values that differ from the defaults. Throws FieldError for a non-number.
  function read() {
    const out = {};
    const errors = [];
    for (const field of body.querySelectorAll('input[data-param]')) {
      const name = field.dataset.param;
      try {
        if (field.value.trim() === defaultText[name]) continue;
        const v = parseNumber(field, `params.${name}`);
        if (v !== defaults[name]) out[name] = v;
      } catch (e) {
        errors.push(e);
      }
    }
    if (errors.length) {
      const e = errors[0];
      e.inputs = errors.flatMap((x) => x.inputs);
      if (errors.length > 1) e.message += ` (and ${errors.length - 1} more)`;
      throw e;
    }
    return out;
  }

  function updateEditedMarks() {
    let count = 0;
    for (const field of body.querySelectorAll('input[data-param]')) {
      const name = field.dataset.param;
      const s = field.value.trim();
      const changed = s !== defaultText[name] && decimal(s) !== defaults[name];
      field.closest('tr').classList.toggle('edited', changed);
      if (changed) count++;
    }
    reset.disabled = count === 0;
    editedNote.textContent = count ? `${count} edited` : '';
    summaryNote.textContent = count ? `${count} edited` : '';
  }

  function schedule() {
    clearTimeout(modelTimer);
    modelTimer = setTimeout(() => {
      modelTimer = null;
      modelPending = update();
    }, DEBOUNCE_MS);
  }

  // Runs a pending (debounced) model update now and waits until no update is pending or
  // running (one started while waiting included). error() then tells whether the model is
  // current.
  async function settleModel() {
    for (;;) {
      if (modelTimer) {
        clearTimeout(modelTimer);
        modelTimer = null;
        modelPending = update();
      }
      const p = modelPending;
      if (p) await p;
      if (!modelTimer && p === modelPending) return;
    }
  }

  // Shows a parameter problem inline: #params-error and the inputs marked.
  function showError(message, inputs) {
    clearInvalid(body);
    const text = inWords(message);
    error.textContent = text;
    setInvalid(inputs, text);
    summary.setOutdated(true);
    summary.setStatus('shown for the last valid parameters');
  }

  // POST /api/plants/{id}/model for the table's overrides. Never rejects; sets modelError.
  async function update() {
    const seq = ++modelSeq;
    const id = plantId();
    try {
      clearInvalid(body);
      error.textContent = '';
      let overrides;
      try {
        overrides = read();
      } catch (e) {
        if (!(e instanceof FieldError)) throw e;
        modelError = { field: e.field, message: e.message };
        showError(e.message, e.inputs);
        return;
      }
      summary.setStatus('updating…');
      let detail;
      try {
        detail = await api.model(id, overrides);
      } catch (e) {
        if (!(e instanceof ApiError)) throw e;
        if (seq !== modelSeq || id !== plantId()) return;
        const name = /^params\.(.+)$/.exec(e.field || '')?.[1];
        modelError = { field: name ? `params.${name}` : (e.field || 'params'), message: e.message };
        showError(e.message, name ? [input(name)] : []);
        return;
      }
      if (seq !== modelSeq || id !== plantId()) return;
      modelError = null;
      state.params = overrides;
      state.plant = detail;
      summary.setStatus('');
      summary.setOutdated(false);
      summary.render(detail);
      onModel(detail);
    } catch (e) {
      if (seq === modelSeq && id === plantId()) {
        modelError = { field: 'params', message: `the model update failed: ${e.message || e}` };
        summary.setStatus('');
      }
      reportUnexpected(e);
    }
  }

  // state.paramsReady: the parameters a run may use, once nothing is pending (see state.js).
  // settle() waits for a plant switch and this table's model update.
  async function ready(settle) {
    await settle();
    if (!state.plant) return { ok: false, field: 'plant', message: 'plant: no plant loaded yet' };
    let params;
    try {
      params = read();
    } catch (e) {
      if (!(e instanceof FieldError)) throw e;
      showError(e.message, e.inputs);
      return { ok: false, field: e.field, message: e.message };
    }
    if (modelError) return { ok: false, field: modelError.field, message: modelError.message };
    // What the server accepted is what the table holds (settle() leaves no update pending).
    const same = (a, b) => Object.keys(a).length === Object.keys(b).length && Object.keys(a).every((k) => a[k] === b[k]);
    if (!same(params, state.params)) {
      const message = 'params: the model is not up to date with the parameter table; edit a value again';
      return { ok: false, field: 'params', message };
    }
    return { ok: true, params: { ...params } };
  }

  body.addEventListener('input', guard(reportUnexpected, (e) => {
    const field = e.target.closest('input[data-param]');
    if (!field) return;
    field.removeAttribute('aria-invalid');
    updateEditedMarks();
    edited(PARAMS_CHANGED);
    schedule();
  }));
  // The table's values changed at once (reset, apply, load): the edited marks, the design's
  // inputs and the model now, not after the typing debounce.
  function changedNow() {
    updateEditedMarks();
    edited(PARAMS_CHANGED);
    clearTimeout(modelTimer);
    modelTimer = null;
    modelPending = update();
  }

  reset.addEventListener('click', guard(reportUnexpected, () => {
    for (const field of body.querySelectorAll('input[data-param]')) field.value = defaultText[field.dataset.param];
    changedNow();
  }));

  // Puts `values` ({name: number}, SI) into the table, as if typed, and updates the model
  // now; names the table does not have are returned (nothing else changes for them).
  function apply(values) {
    const unknown = [];
    for (const [name, v] of Object.entries(values)) {
      const field = input(name);
      if (!field || typeof v !== 'number' || !Number.isFinite(v)) {
        unknown.push(name);
        continue;
      }
      field.value = paramText(v);
      field.removeAttribute('aria-invalid');
    }
    changedNow();
    return unknown;
  }

  // A stored run's params (its overrides) into the table: those values, every other
  // parameter at its default, and the model updated now. The text is the exact value when the
  // short one would not read back to it. Returns the names the table does not have.
  function load(values = {}) {
    const unknown = Object.keys(values).filter((name) => !input(name) || typeof values[name] !== 'number');
    for (const field of body.querySelectorAll('input[data-param]')) {
      const v = values[field.dataset.param];
      field.value = typeof v === 'number' ? (decimal(paramText(v)) === v ? paramText(v) : String(v)) : defaultText[field.dataset.param];
      field.removeAttribute('aria-invalid');
    }
    changedNow();
    return unknown;
  }

  return {
    section,
    body,
    apply,
    load,
    reset: reset_,
    read,
    input,
    showError,
    settleModel,
    ready,
    // {field, message} of the last failed model update, or null.
    error: () => modelError,
    // A debounced update is waiting.
    waiting: () => modelTimer !== null,
  };
}
