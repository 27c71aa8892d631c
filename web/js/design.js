// The design panel (left column): plant picker and schematic, parameters, the model at the
// upright operating point, the controller editor, Design, the gain and the pole map.
//
// Shares through state.js: state.plant (latest plant detail), state.params (overrides of the
// defaults only), state.design ({request, response} of the last good design, or null) and
// state.controllerSpec() (the run spec's "controller" from the editor). Events: plant-changed,
// design-changed, design-cleared.
import { api, ApiError } from './api.js';
import { state, bus, fmt } from './state.js';
import { drawPolePlot, eigenvalues, formatPole, poleFull, zOf, isUnstable } from './splane.js';
import { schematicSVG } from './schematics.js';
import { el as h } from './dom.js';

const OP = 'upright';
const ROTARY = new Set(['qube', 'furuta']);
// The energy swing-up computes its voltage from the QUBE's motor and arm parameters (L_r,
// J_r, R_m, k_t: docs/models.md, "QUBE swing-up"); the Arduino rig's model has none, and the
// server refuses swing-up for it. Its catch range still applies.
const SWING_UP = new Set(['qube']);
const DEBOUNCE_MS = 300;
const DEFAULT_DT = 0.001;
const DEFAULT_CUTOFF = 50;
const DEFAULT_CATCH_DEG = 20;

// Starting values of the pole editor: seed 000's SFC1 and seed 003's 5.3.1 placement.
const PLACE_DEFAULTS = {
  seesaw: [[-7, 0], [-1.7025, 1.1532], [-1.7025, -1.1532], [-13.5729, 0]],
  qube: [[-2.8, 2.856], [-2.8, -2.856], [-30, 0], [-40, 0]],
  furuta: [[-3, 3], [-3, -3], [-15, 0], [-20, 0]],
};
const OBSERVER_DEFAULTS = { seesaw: '-40, -45, -50, -55', qube: '-80, -90, -100, -110', furuta: '-60, -70, -80, -90' };
// Server defaults of the swing-up (docs/models.md, "QUBE swing-up"), shown as placeholders.
const SWINGUP_FIELDS = [
  { key: 'k_e', id: 'swingup-k-e', label: 'k_e', unit: '(m/s²)/J', placeholder: '1000', help: 'energy pumping gain' },
  { key: 'a_max', id: 'swingup-a-max', label: 'a_max', unit: 'm/s²', placeholder: '5', help: 'largest pivot acceleration' },
  { key: 'energy_ratio', id: 'swingup-energy-ratio', label: 'energy_ratio', unit: 'E_r/2mgl', placeholder: '1.1', help: 'target energy over the upright energy' },
];

// A problem with an editor field: `field` in the API's naming (Q_diag[1], poles[2], params.m_c).
class FieldError extends Error {
  constructor(field, problem, inputs = []) {
    super(`${field}: ${problem}`);
    this.field = field;
    this.inputs = inputs;
  }
}

// ---- small DOM helpers ------------------------------------------------------------------


const numInput = (attrs) =>
  h('input', { type: 'text', inputmode: 'decimal', autocomplete: 'off', spellcheck: 'false', class: 'num', ...attrs });

function panelSection(title, id, ...content) {
  return h('details', { class: 'dp-section', id, open: true },
    h('summary', {}, h('h3', { text: title })), ...content);
}

// Decimal numbers only: optional sign, digits with an optional '.', optional exponent. No hex
// (0x10), binary (0b1), 'Infinity', digit grouping or decimal comma, which Number() accepts or
// half-accepts.
const NUM = String.raw`[+-]?(?:\d+\.?\d*|\.\d+)(?:e[+-]?\d+)?`;
const UNUM = String.raw`(?:\d+\.?\d*|\.\d+)(?:e[+-]?\d+)?`;
const DECIMAL = new RegExp(`^${NUM}$`, 'i');

// The value of a decimal text, NaN for anything else (also for a value out of double's range).
function decimal(s) {
  const t = String(s).trim();
  if (!DECIMAL.test(t)) return NaN;
  const v = Number(t);
  return Number.isFinite(v) ? v : NaN;
}

function notANumber(field, s, inputs) {
  if (s.includes(',')) return new FieldError(field, `is not a number: "${s}": use "." as the decimal point`, inputs);
  if (DECIMAL.test(s)) return new FieldError(field, `is out of range: "${s}"`, inputs);
  return new FieldError(field, `is not a number: "${s}" (decimal only, e.g. -1.5 or 2e-3)`, inputs);
}

function parseNumber(input, field, { allowEmpty = false } = {}) {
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
function parseList(input, field, { complex = false, allowEmpty = false } = {}) {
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

function setInvalid(inputs, message) {
  for (const i of inputs) {
    if (!i) continue;
    i.setAttribute('aria-invalid', 'true');
    if (message) i.dataset.error = message;
  }
}

function clearInvalid(root) {
  for (const i of root.querySelectorAll('[aria-invalid="true"]')) {
    i.removeAttribute('aria-invalid');
    delete i.dataset.error;
  }
}

// ---- panel state ------------------------------------------------------------------------

const ui = {};
let plantId = null;
let plantSeq = 0;        // bumps on every plant switch: late answers for an old plant are dropped
let modelSeq = 0;        // the same for parameter updates
let modelTimer = null;
let modelPending = null; // the promise of the running model update
let modelError = null;   // {field, message} when the latest model update failed, else null
let plantPending = null; // the promise of the running (or last) plant load
// Bumps on every input the design depends on (the method editor, the parameters, the run's dt
// for a discrete design) and on every plant switch. A design answer that arrives for an older
// sequence is dropped, not shown: the editor no longer holds what it was computed for (the K
// shown, if any, has been marked stale by the edit already).
let editSeq = 0;
let designsRunning = 0;
let defaults = {};       // parameter name -> default value
let defaultText = {};    // parameter name -> the default as shown (text left as is = the exact default)
let editors = {};        // per plant: {lqr, place, K} sections and their inputs
let lastResult = null;   // {request, response, discrete, Ts, fresh}
let lastK = null;        // the latest designed K, for "use the last designed K"
let autoCatch = false;   // catch_deg was filled in by turning swing-up on

const method = () => ui.method.value;
// "u (V)" for a single input, "u0 (V)", "u1 (V)" for several: the API lists the inputs by unit.
const inputName = (plant, i) => `${plant.inputs.length > 1 ? `u${i}` : 'u'}${plant.inputs[i] ? ` (${plant.inputs[i]})` : ''}`;
const isDiscrete = () => method() === 'lqr' && ui.domain.value === 'discrete';
const linearization = () => state.plant?.linearization?.[OP] || null;

// The run's control period from the Run panel (the design panel does not own #dt-input). It is
// an <input type="number">: text the browser cannot parse reads as '' with validity.badInput,
// so an empty value is only taken as the default when there is no dt input at all.
function readDt() {
  const el = document.getElementById('dt-input');
  if (!el || typeof el.value !== 'string') return DEFAULT_DT;
  const s = el.value.trim();
  if (el.validity?.badInput || s === '')
    throw new FieldError('dt_s', 'the discrete design uses the Run panel\'s dt, which is empty or not a number: enter it in seconds', [el]);
  const v = decimal(s);
  if (!(v > 0))
    throw new FieldError('dt_s', `the discrete design uses the Run panel's dt, which is not a positive number ("${s}")`, [el]);
  return v;
}

function dtText() {
  try {
    return `${readDt()} s`;
  } catch {
    return 'invalid';
  }
}

// ---- building the panel -----------------------------------------------------------------

function buildSkeleton(root) {
  // Plant.
  ui.plantSelect = h('select', { id: 'plant-select' },
    state.plants.map((p) => h('option', { value: p.id, text: p.name })));
  ui.schematicBox = h('figure', { class: 'schematic-box' });
  ui.plantInfo = h('figcaption', { class: 'hint', id: 'plant-info' });
  ui.schematicBox.append(ui.plantInfo);
  ui.plantError = h('div', { id: 'plant-error', class: 'error', role: 'alert' });
  const plantSec = panelSection('Plant', 'dp-plant',
    h('div', { class: 'row' }, h('label', { for: 'plant-select', text: 'Rig' }), ui.plantSelect),
    ui.plantError,
    ui.schematicBox);

  // Parameters.
  ui.paramsBody = h('tbody');
  ui.paramsTable = h('table', { id: 'params-table', class: 'params' },
    h('caption', { class: 'sr-only', text: 'Plant parameters, SI units; edit a value to update the model' }),
    h('thead', {}, h('tr', {}, h('th', { scope: 'col', text: 'Name' }), h('th', { scope: 'col', text: 'Value' }),
      h('th', { scope: 'col', text: 'Unit' }))),
    ui.paramsBody);
  ui.paramsError = h('div', { id: 'params-error', class: 'error', role: 'alert' });
  ui.paramsEdited = h('span', { class: 'hint', id: 'params-edited', 'aria-live': 'polite' });
  ui.paramsReset = h('button', { type: 'button', id: 'params-reset', text: 'Reset to defaults', disabled: true });
  ui.paramsSummaryNote = h('span', { class: 'summary-note' });
  const paramSec = panelSection('Parameters', 'dp-params',
    h('p', { class: 'hint', text: 'SI units; hover a name for its meaning. The model updates as you type.' }),
    h('div', { class: 'params-scroll' }, ui.paramsTable),
    ui.paramsError,
    h('div', { class: 'row' }, ui.paramsReset, ui.paramsEdited));
  paramSec.querySelector('summary').append(ui.paramsSummaryNote);

  // Model.
  ui.modelStatus = h('span', { class: 'hint', id: 'model-status', 'aria-live': 'polite' });
  ui.matrixA = h('table', { id: 'matrix-A', class: 'matrix' });
  ui.matrixB = h('table', { id: 'matrix-B', class: 'matrix' });
  ui.openPoles = h('ul', { id: 'open-loop-poles', class: 'pole-list' });
  ui.controllable = h('p', { id: 'controllable' });
  ui.modelSummary = h('div', { id: 'model-summary' },
    h('p', { class: 'hint' }, 'Linearization at the ', h('strong', { text: OP }), ' operating point: ẋ = A x + B u. ', ui.modelStatus),
    h('div', { class: 'matrices' },
      h('figure', { class: 'matrix-fig' }, h('figcaption', { text: 'A' }), ui.matrixA),
      h('figure', { class: 'matrix-fig' }, h('figcaption', { text: 'B' }), ui.matrixB)),
    h('div', { class: 'poles-line' }, h('span', { class: 'label-inline', text: 'Open-loop poles' }), ui.openPoles),
    ui.controllable);
  const modelSec = panelSection('Model', 'dp-model', ui.modelSummary);

  // Controller.
  ui.method = h('select', { id: 'method-select' },
    h('option', { value: 'lqr', text: 'LQR (weights Q, R)' }),
    h('option', { value: 'place', text: 'Pole placement' }),
    h('option', { value: 'K', text: 'Gain K entered directly' }));
  ui.domainDiscrete = h('option', { value: 'discrete', text: 'Discrete (lqrd at dt)' });
  ui.domain = h('select', { id: 'domain-select' },
    h('option', { value: 'continuous', text: 'Continuous' }), ui.domainDiscrete);
  ui.domainHint = h('p', { class: 'hint', id: 'domain-hint' });
  ui.methodEditor = h('div', { id: 'method-editor' });

  ui.estimator = h('select', { id: 'estimator-select' },
    h('option', { value: 'high_pass', text: 'High-pass derivative (default)' }),
    h('option', { value: 'finite_difference', text: 'Finite difference' }),
    h('option', { value: 'luenberger', text: 'Luenberger observer' }),
    h('option', { value: 'kalman', text: 'Kalman filter' }));
  ui.estCutoff = numInput({ id: 'est-cutoff', value: String(DEFAULT_CUTOFF) });
  ui.estPoles = h('input', { type: 'text', id: 'est-poles', autocomplete: 'off', spellcheck: 'false', class: 'wide' });
  ui.estQn = h('input', { type: 'text', id: 'est-qn', autocomplete: 'off', spellcheck: 'false', class: 'wide', placeholder: 'server default' });
  ui.estRn = h('input', { type: 'text', id: 'est-rn', autocomplete: 'off', spellcheck: 'false', class: 'wide', placeholder: 'server default' });
  ui.estFields = {
    high_pass: h('div', { class: 'est-fields', dataset: { estimator: 'high_pass' } },
      h('div', { class: 'row' }, h('label', { for: 'est-cutoff', text: 'Cutoff' }), ui.estCutoff, h('span', { class: 'unit', text: 'rad/s' })),
      h('p', { class: 'hint', text: 'Velocities from the encoders through s·ω/(s + ω) (seed 003 eq. 33).' })),
    finite_difference: h('div', { class: 'est-fields', dataset: { estimator: 'finite_difference' }, hidden: true },
      h('p', { class: 'hint', text: 'Velocities by differencing successive encoder readings (seed 001).' })),
    luenberger: h('div', { class: 'est-fields', dataset: { estimator: 'luenberger' }, hidden: true },
      h('div', { class: 'row' }, h('label', { for: 'est-poles', text: 'Observer poles' }), ui.estPoles),
      h('p', { class: 'hint', text: 's-plane, n of them, separated by commas; complex as -30±5j.' })),
    kalman: h('div', { class: 'est-fields', dataset: { estimator: 'kalman' }, hidden: true },
      h('div', { class: 'row' }, h('label', { for: 'est-qn', text: 'Qn_diag' }), ui.estQn),
      h('div', { class: 'row' }, h('label', { for: 'est-rn', text: 'Rn_diag' }), ui.estRn),
      h('p', { class: 'hint', text: 'Process and measurement noise variances; empty fields take the server’s defaults (encoder quantization).' })),
  };
  const estBox = h('fieldset', { class: 'subgroup', id: 'estimator-fields' },
    h('legend', { text: 'Velocity estimator (used by runs)' }),
    h('div', { class: 'row' }, h('label', { for: 'estimator-select', text: 'Estimator' }), ui.estimator),
    Object.values(ui.estFields));

  ui.swingEnabled = h('input', { type: 'checkbox', id: 'swingup-enabled' });
  ui.swingInputs = {};
  const swingRows = SWINGUP_FIELDS.map((f) => {
    const input = numInput({ id: f.id, placeholder: f.placeholder, disabled: true, title: `${f.help}; empty: ${f.placeholder} (server default)` });
    ui.swingInputs[f.key] = input;
    return h('div', { class: 'grid-row' }, h('label', { for: f.id, text: f.label, title: f.help }), input, h('span', { class: 'unit', text: f.unit }));
  });
  ui.catchDeg = numInput({ id: 'catch-deg', placeholder: 'always on', title: 'balance only within this angle of upright; empty: always on' });
  ui.swingBox = h('fieldset', { class: 'subgroup', id: 'swingup-fields', hidden: true },
    h('legend', { text: 'Swing-up (rotary plants)' }),
    h('div', { class: 'row' }, ui.swingEnabled, h('label', { for: 'swingup-enabled', text: 'Energy swing-up from hanging' })),
    ui.swingUnavailable = h('p', { class: 'hint', id: 'swingup-unavailable', hidden: true,
      text: 'Swing-up needs the motor and arm parameters of the QUBE model; this rig has none, so only the catch range applies.' }),
    h('div', { class: 'grid-rows' }, swingRows,
      h('div', { class: 'grid-row' }, h('label', { for: 'catch-deg', text: 'catch_deg' }), ui.catchDeg, h('span', { class: 'unit', text: 'deg' }))),
    h('p', { class: 'hint', text: `Empty swing-up fields take the server’s defaults (docs/models.md, “QUBE swing-up”). catch_deg: balance within this angle of upright, swing up outside (${DEFAULT_CATCH_DEG}° when swing-up is turned on).` }));

  ui.designButton = h('button', { type: 'button', id: 'design-button', class: 'primary', text: 'Design' });
  ui.designStatus = h('span', { class: 'hint', id: 'design-status', 'aria-live': 'polite' });
  ui.designError = h('div', { id: 'design-error', class: 'error', role: 'alert' });
  ui.controllerBox = h('div', { id: 'controller-editor' },
    h('div', { class: 'row two' },
      h('div', { class: 'field' }, h('label', { for: 'method-select', text: 'Method' }), ui.method),
      h('div', { class: 'field' }, h('label', { for: 'domain-select', text: 'Domain' }), ui.domain)),
    ui.domainHint,
    ui.methodEditor,
    estBox,
    ui.swingBox);
  const ctrlSec = panelSection('Controller', 'dp-controller', ui.controllerBox,
    h('div', { class: 'row design-row' }, ui.designButton, ui.designStatus),
    ui.designError);

  // Result.
  ui.resultEmpty = h('p', { class: 'hint', id: 'result-empty', text: 'No design yet: set the controller and press Design (or Enter in a field).' });
  ui.stale = h('p', { class: 'stale-hint', id: 'design-stale', hidden: true, role: 'status' });
  ui.kResult = h('table', { id: 'k-result', class: 'matrix k-table' });
  ui.closedPoles = h('ul', { id: 'closed-loop-poles', class: 'pole-list' });
  ui.designMeta = h('p', { class: 'hint', id: 'design-meta' });
  ui.result = h('div', { id: 'design-result', hidden: true },
    ui.stale,
    h('div', { class: 'result-k' }, h('span', { class: 'label-inline', text: 'Gain K (u = −K x)' }), ui.kResult),
    h('div', { class: 'poles-line' }, h('span', { class: 'label-inline', text: 'Closed-loop poles' }), ui.closedPoles),
    ui.designMeta);
  ui.plot = document.createElementNS('http://www.w3.org/2000/svg', 'svg');
  ui.plot.id = 'pole-plot';
  ui.plot.classList.add('pole-plot');
  ui.whole = h('input', { type: 'checkbox', id: 'zplane-whole' });
  ui.wholeRow = h('div', { class: 'row', hidden: true }, ui.whole, h('label', { for: 'zplane-whole', text: 'Show the whole unit circle' }));
  const resultSec = panelSection('Result', 'dp-result', ui.resultEmpty, ui.result,
    h('div', { class: 'plot-head' }, h('span', { class: 'label-inline', text: 'Pole map' })), ui.plot, ui.wholeRow);

  root.classList.add('design');
  root.append(plantSec, paramSec, modelSec, ctrlSec, resultSec);
}

// ---- plant ------------------------------------------------------------------------------

// Switches to plant `id`. Nothing changes until GET /api/plants/{id} answers: until then the
// previous plant (its parameters, model and editor) stays in use, a pending model update of
// it included; on failure the selector returns to it and #plant-error says why.
function loadPlant(id) {
  plantPending = doLoadPlant(id).catch(reportUnexpected);
  return plantPending;
}

async function doLoadPlant(id) {
  const seq = ++plantSeq;
  editSeq++;
  ui.plantSelect.value = id;
  ui.plantError.textContent = '';
  ui.modelStatus.textContent = `loading ${id}…`;
  let detail;
  try {
    detail = await api.plant(id);
  } catch (e) {
    if (seq !== plantSeq) return;
    ui.modelStatus.textContent = '';
    if (plantId !== null) ui.plantSelect.value = plantId;
    const name = state.plants.find((p) => p.id === id)?.name || id;
    ui.plantError.textContent = `Could not load ${name}: ${e.message}` +
      (plantId !== null ? ` (still showing ${state.plant?.name || plantId})` : '');
    return;
  }
  if (seq !== plantSeq) return;
  // Commit: from here on the panel is the new plant's.
  clearTimeout(modelTimer);
  modelTimer = null;
  modelSeq++;
  modelPending = null;
  modelError = null;
  plantId = id;
  ui.plantSelect.value = id;
  ui.modelStatus.textContent = '';
  ui.paramsError.textContent = '';
  ui.modelSummary.classList.remove('outdated');
  state.plant = detail;
  state.params = {};
  defaults = Object.fromEntries(detail.parameters.map((p) => [p.name, p.value]));
  defaultText = Object.fromEntries(detail.parameters.map((p) => [p.name, paramText(p.value)]));

  const svg = schematicSVG(id, detail.name);
  ui.schematicBox.querySelector('svg')?.remove();
  ui.schematicBox.prepend(svg);
  ui.plantInfo.textContent = `${detail.name}. States: ${detail.states.map((s, i) => `${s} (${detail.units[i]})`).join(', ')}; input ${detail.inputs.join(', ')}` +
    (detail.limits?.saturation_v ? `, ±${detail.limits.saturation_v} V.` : '.');

  renderParams(detail);
  renderModel(detail);
  buildEditors(detail);
  resetResult();
  bus.emit('plant-changed', { plant: detail });
}

// A parameter's value for its input: at most 10 significant digits, so 5.7197916666666667e-5
// fits the field; the exact default stays in use while the text is unchanged.
function paramText(v) {
  const full = String(v);
  if (full.length <= 11) return full;
  const short = Number(v.toPrecision(10));
  const a = Math.abs(short);
  return a !== 0 && (a < 1e-3 || a >= 1e9) ? short.toExponential() : String(short);
}

function renderParams(plant) {
  ui.paramsBody.replaceChildren();
  for (const p of plant.parameters) {
    const inputId = `param-${p.name}`;
    const descId = `param-desc-${p.name}`;
    const input = numInput({
      id: inputId, value: paramText(p.value), title: `${p.description} (default ${p.value} ${p.unit})`,
      'aria-describedby': descId, dataset: { param: p.name },
    });
    const tr = h('tr', { dataset: { name: p.name } },
      h('th', { scope: 'row' }, h('label', { for: inputId, title: p.description }, h('code', { text: p.name }))),
      h('td', {}, input, h('span', { class: 'sr-only', id: descId, text: `${p.description}; default ${p.value} ${p.unit}` })),
      h('td', { class: 'unit', text: p.unit === '-' ? '–' : p.unit, title: p.unit === '-' ? 'dimensionless' : p.unit }));
    ui.paramsBody.append(tr);
  }
  updateEditedMarks();
}

function paramInput(name) {
  return ui.paramsBody.querySelector(`input[data-param="${CSS.escape(name)}"]`);
}

// The overrides: values that differ from the defaults. Throws FieldError for a non-number.
function readParams() {
  const out = {};
  const errors = [];
  for (const input of ui.paramsBody.querySelectorAll('input[data-param]')) {
    const name = input.dataset.param;
    try {
      if (input.value.trim() === defaultText[name]) continue;
      const v = parseNumber(input, `params.${name}`);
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
  for (const input of ui.paramsBody.querySelectorAll('input[data-param]')) {
    const name = input.dataset.param;
    const s = input.value.trim();
    const edited = s !== defaultText[name] && decimal(s) !== defaults[name];
    input.closest('tr').classList.toggle('edited', edited);
    if (edited) count++;
  }
  ui.paramsReset.disabled = count === 0;
  ui.paramsEdited.textContent = count ? `${count} edited` : '';
  ui.paramsSummaryNote.textContent = count ? `${count} edited` : '';
}

function scheduleModel() {
  clearTimeout(modelTimer);
  modelTimer = setTimeout(() => {
    modelTimer = null;
    modelPending = updateModel();
  }, DEBOUNCE_MS);
}

// Runs a pending (debounced) model update now and waits until no update is pending or running
// (one started while waiting included). modelError then tells whether the model is current.
async function settleModel() {
  for (;;) {
    if (modelTimer) {
      clearTimeout(modelTimer);
      modelTimer = null;
      modelPending = updateModel();
    }
    const p = modelPending;
    if (p) await p;
    if (!modelTimer && p === modelPending) return;
  }
}

// Waits for a pending plant load and model update, also ones started meanwhile.
async function settle() {
  for (;;) {
    const pl = plantPending;
    if (pl) await pl;
    await settleModel();
    if (pl === plantPending && !modelTimer) return;
  }
}

// Shows a parameter problem inline: #params-error and the inputs marked.
function showParamsError(message, inputs) {
  clearInvalid(ui.paramsBody);
  ui.paramsError.textContent = message;
  setInvalid(inputs, message);
  ui.modelSummary.classList.add('outdated');
  ui.modelStatus.textContent = 'shown for the last valid parameters';
}

// POST /api/plants/{id}/model for the table's overrides. Never rejects; sets modelError.
async function updateModel() {
  const seq = ++modelSeq;
  const id = plantId;
  try {
    clearInvalid(ui.paramsBody);
    ui.paramsError.textContent = '';
    let overrides;
    try {
      overrides = readParams();
    } catch (e) {
      if (!(e instanceof FieldError)) throw e;
      modelError = { field: e.field, message: e.message };
      showParamsError(e.message, e.inputs);
      return;
    }
    ui.modelStatus.textContent = 'updating…';
    let detail;
    try {
      detail = await api.model(id, overrides);
    } catch (e) {
      if (!(e instanceof ApiError)) throw e;
      if (seq !== modelSeq || id !== plantId) return;
      const name = /^params\.(.+)$/.exec(e.field || '')?.[1];
      modelError = { field: name ? `params.${name}` : (e.field || 'params'), message: e.message };
      showParamsError(e.message, name ? [paramInput(name)] : []);
      return;
    }
    if (seq !== modelSeq || id !== plantId) return;
    modelError = null;
    state.params = overrides;
    state.plant = detail;
    ui.modelStatus.textContent = '';
    ui.modelSummary.classList.remove('outdated');
    renderModel(detail);
    redrawPoles();
    bus.emit('plant-changed', { plant: detail });
  } catch (e) {
    if (seq === modelSeq && id === plantId) {
      modelError = { field: 'params', message: `the model update failed: ${e.message || e}` };
      ui.modelStatus.textContent = '';
    }
    reportUnexpected(e);
  }
}

// state.paramsReady: the parameters a run may use, once nothing is pending (see state.js).
async function paramsReady() {
  await settle();
  if (!state.plant) return { ok: false, field: 'plant', message: 'plant: no plant loaded yet' };
  let params;
  try {
    params = readParams();
  } catch (e) {
    if (!(e instanceof FieldError)) throw e;
    showParamsError(e.message, e.inputs);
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

// ---- model summary ----------------------------------------------------------------------

function matrixTable(table, M, rowNames, colNames, caption) {
  table.replaceChildren(
    h('caption', { class: 'sr-only', text: caption }),
    h('thead', {}, h('tr', {}, rowNames ? h('td', {}) : null, colNames.map((c) => h('th', { scope: 'col', text: c })))),
    h('tbody', {}, M.map((row, i) => h('tr', {},
      rowNames ? h('th', { scope: 'row', text: rowNames[i] }) : null,
      row.map((v) => h('td', { title: String(v), dataset: { value: String(v) }, text: fmt(v, 4) }))))));
}

function poleItems(list, poles, discrete) {
  list.replaceChildren(...poles.map((p) => {
    const unstable = isUnstable(p, discrete);
    return h('li', {
      class: unstable ? 'unstable' : '', title: poleFull(p) + (unstable ? ' (unstable)' : ''),
      dataset: { re: String(p[0]), im: String(p[1]) },
    }, formatPole(p, 4), discrete && p[1] ? h('span', { class: 'mag', text: ` |z| ${fmt(Math.hypot(p[0], p[1]), 4)}` }) : null);
  }));
}

function renderModel(plant) {
  const lin = plant.linearization?.[OP];
  if (!lin) {
    ui.matrixA.replaceChildren();
    ui.matrixB.replaceChildren();
    ui.openPoles.replaceChildren();
    ui.controllable.textContent = `no ${OP} operating point`;
    return;
  }
  matrixTable(ui.matrixA, lin.A, plant.states, plant.states, `A, ${OP}: rows and columns ${plant.states.join(', ')}`);
  matrixTable(ui.matrixB, lin.B, null, plant.inputs.map((_, i) => inputName(plant, i)), `B, ${OP}: rows ${plant.states.join(', ')}; columns the inputs`);
  poleItems(ui.openPoles, lin.open_loop_poles, false);
  const rank = lin.ctrb_rank;
  ui.controllable.textContent = lin.controllable ? `controllable (rank ${rank})` : `not controllable (rank ${rank})`;
  ui.controllable.className = lin.controllable ? 'pass' : 'fail';
}

// ---- controller editor ------------------------------------------------------------------

function buildLqr(plant) {
  const names = plant.states;
  const n = names.length;
  const diagOnly = h('input', { type: 'checkbox', id: 'q-diagonal-only', checked: true });
  const q = [];
  const body = h('tbody');
  for (let i = 0; i < n; i++) {
    q.push([]);
    const tr = h('tr', {}, h('th', { scope: 'row', text: names[i] }));
    for (let j = 0; j < n; j++) {
      const input = numInput({
        value: i === j ? '1' : '0', disabled: i !== j, dataset: { q: `${i},${j}` },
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
  const r = numInput({ id: 'r-input', value: '1' });
  const el = h('div', { class: 'method-lqr' },
    h('div', { class: 'row' }, diagOnly, h('label', { for: 'q-diagonal-only', text: 'Diagonal Q only' })),
    h('div', { class: 'qgrid-scroll' }, grid),
    hintQ,
    h('div', { class: 'row' }, h('label', { for: 'r-input', text: 'R' }), r,
      h('span', { class: 'hint', text: `input weight (× I, ${plant.inputs.length} input${plant.inputs.length > 1 ? 's' : ''}); cost ∫ xᵀQx + uᵀRu dt` })));
  return { el, q, diagOnly, r };
}

function negText(s) {
  const t = s.trim().replace(/^\+/, '');
  if (t === '' || decimal(t) === 0) return '0';
  return t.startsWith('-') ? t.slice(1) : `-${t}`;
}

function buildPlace(plant) {
  const n = plant.states.length;
  const init = PLACE_DEFAULTS[plant.id] && PLACE_DEFAULTS[plant.id].length === n
    ? PLACE_DEFAULTS[plant.id]
    : Array.from({ length: n }, (_, k) => [-2 * (k + 1), 0]);
  const re = [], im = [], notes = [], rows = [];
  const body = h('tbody');
  for (let k = 0; k < n; k++) {
    re.push(numInput({ value: String(init[k][0]), dataset: { poleRe: String(k) }, 'aria-label': `pole ${k + 1}, real part` }));
    im.push(numInput({ value: String(init[k][1]), dataset: { poleIm: String(k) }, 'aria-label': `pole ${k + 1}, imaginary part` }));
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
  return { el, re, im, followers };
}

function buildK(plant) {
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
  copy.addEventListener('click', () => {
    if (!lastK) return;
    lastK.forEach((row, i) => row.forEach((v, j) => { if (k[i]?.[j]) k[i][j].value = String(v); }));
    edited();
  });
  const el = h('div', { class: 'method-k' },
    h('div', { class: 'qgrid-scroll' }, table),
    h('div', { class: 'row' }, copy),
    h('p', { class: 'hint', text: 'u = −K x in SI units (V per m, rad, m/s, rad/s). Design shows K and the closed-loop poles eig(A − BK), computed in the browser.' }));
  return { el, k, copy };
}

function buildEditors(plant) {
  editors = { lqr: buildLqr(plant), place: buildPlace(plant), K: buildK(plant) };
  const rotary = ROTARY.has(plant.id);
  ui.swingBox.hidden = !rotary;
  ui.swingEnabled.disabled = !SWING_UP.has(plant.id);
  ui.swingUnavailable.hidden = !rotary || SWING_UP.has(plant.id);
  if (!SWING_UP.has(plant.id) && ui.swingEnabled.checked) {
    ui.swingEnabled.checked = false;
    syncSwingUp();
  }
  if (!rotary) {
    ui.swingEnabled.checked = false;
    ui.catchDeg.value = '';
    syncSwingUp();
  }
  const n = plant.states.length;
  const measured = plant.states.filter((s) => !s.endsWith('_dot'));
  ui.estPoles.value = OBSERVER_DEFAULTS[plant.id] || Array.from({ length: n }, (_, k) => -40 - 5 * k).join(', ');
  ui.estQn.value = '';
  ui.estRn.value = '';
  ui.estQn.placeholder = `server default; ${n} entries (states)`;
  ui.estRn.placeholder = `server default; ${measured.length} (${measured.join(', ')})`;
  ui.estQn.title = `process noise variances, ${n} entries: ${plant.states.join(', ')}`;
  ui.estRn.title = `measurement noise variances, ${measured.length} entries: ${measured.join(', ')}`;
  showMethod();
}

function showMethod() {
  const m = method();
  const ed = editors[m];
  ui.methodEditor.replaceChildren(ed ? ed.el : '');
  if (editors.K) editors.K.copy.disabled = !lastK;
  syncDomain();
}

function syncDomain() {
  const lqr = method() === 'lqr';
  ui.domainDiscrete.disabled = !lqr;
  if (!lqr && ui.domain.value === 'discrete') ui.domain.value = 'continuous';
  if (lqr && ui.domain.value === 'discrete')
    ui.domainHint.textContent = `Discrete LQR (method lqrd): the gain for a zero-order hold at the run’s dt, Ts = ${dtText()} (Run panel). Poles in the z-plane.`;
  else if (lqr) ui.domainHint.textContent = 'Continuous LQR on the upright linearization (the gain is then applied every dt).';
  else if (method() === 'place')
    ui.domainHint.textContent = 'Pole placement uses the continuous model: s-plane poles. Discrete is for LQR only.';
  else ui.domainHint.textContent = 'A gain entered directly; no design call. Discrete is for LQR only.';
  redrawPoles();
}

function syncSwingUp() {
  const on = ui.swingEnabled.checked;
  for (const input of Object.values(ui.swingInputs)) input.disabled = !on;
  if (on && ui.catchDeg.value.trim() === '') {
    ui.catchDeg.value = String(DEFAULT_CATCH_DEG);
    autoCatch = true;
  } else if (!on && autoCatch && ui.catchDeg.value.trim() === String(DEFAULT_CATCH_DEG)) {
    ui.catchDeg.value = '';
    autoCatch = false;
  }
}

function syncEstimator() {
  for (const [type, box] of Object.entries(ui.estFields)) box.hidden = type !== ui.estimator.value;
}

// ---- reading the editor -----------------------------------------------------------------

function readLqr() {
  const ed = editors.lqr;
  const names = state.plant.states;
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

function readPoles() {
  const ed = editors.place;
  const n = ed.re.length;
  const f = ed.followers();
  const poles = [];
  for (let k = 0; k < n; k++) {
    const re = parseNumber(ed.re[k], `poles[${k}].re`);
    const im = parseNumber(ed.im[k], `poles[${k}].im`);
    poles.push([re, im]);
  }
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

// A blank entry is 0, as its placeholder shows.
function readK() {
  return editors.K.k.map((row, i) => row.map((input, j) =>
    parseNumber(input, `K[${i}][${j}] (${state.plant.states[j]})`, { allowEmpty: true }) ?? 0));
}

// The "controller" request fields of the gain (no estimator / swing-up).
function readGainSpec() {
  const m = method();
  if (m === 'lqr') {
    const w = readLqr();
    return isDiscrete() ? { method: 'lqrd', Ts: readDt(), ...w } : { method: 'lqr', ...w };
  }
  if (m === 'place') return { method: 'place', poles: readPoles() };
  return { K: readK() };
}

function readEstimator() {
  const type = ui.estimator.value;
  if (type === 'high_pass') {
    const c = parseNumber(ui.estCutoff, 'estimator.cutoff_rad_s');
    if (!(c > 0)) throw new FieldError('estimator.cutoff_rad_s', 'must be > 0 rad/s', [ui.estCutoff]);
    return c === DEFAULT_CUTOFF ? null : { type, cutoff_rad_s: c };
  }
  if (type === 'finite_difference') return { type };
  if (type === 'luenberger') {
    const poles = parseList(ui.estPoles, 'estimator.poles', { complex: true });
    return { type, poles };
  }
  const e = { type };
  const qn = parseList(ui.estQn, 'estimator.Qn_diag', { allowEmpty: true });
  const rn = parseList(ui.estRn, 'estimator.Rn_diag', { allowEmpty: true });
  if (qn) e.Qn_diag = qn;
  if (rn) e.Rn_diag = rn;
  return e;
}

function readSwingUp() {
  const out = {};
  if (!ROTARY.has(plantId)) return out;
  if (ui.swingEnabled.checked && SWING_UP.has(plantId)) {
    const su = {};
    for (const f of SWINGUP_FIELDS) {
      const v = parseNumber(ui.swingInputs[f.key], `swing_up.${f.key}`, { allowEmpty: true });
      if (v !== undefined) su[f.key] = v;
    }
    out.swing_up = su;
  }
  const c = parseNumber(ui.catchDeg, 'catch_deg', { allowEmpty: true });
  if (c !== undefined) {
    if (c < 0) throw new FieldError('catch_deg', 'must be >= 0 deg (0: always on)', [ui.catchDeg]);
    out.catch_deg = c;
  }
  return out;
}

// state.controllerSpec: the run spec's "controller" for what the editor holds now.
function controllerSpec() {
  if (!state.plant || !editors.lqr) throw new Error('controller: no plant loaded yet');
  try {
    const c = readGainSpec();
    const est = readEstimator();
    if (est) c.estimator = est;
    Object.assign(c, readSwingUp());
    return c;
  } catch (e) {
    if (!(e instanceof FieldError)) throw e;
    setInvalid(e.inputs, e.message);
    // The Run panel's dt is a run field, not a controller one.
    const run = e.field === 'dt_s';
    const err = new Error(run ? e.message : `controller.${e.message}`);
    err.field = run ? 'dt_s' : `controller.${e.field.replace(/ \(.*\)$/, '')}`;
    throw err;
  }
}

// The inputs an API error's `field` names (the message helps when the field has no index).
function inputsForField(field = '', message = '') {
  const f = field.replace(/^controller\./, '');
  const idxIn = (name) => {
    const m = new RegExp(`${name}\\[(\\d+)\\]`).exec(message);
    return m ? Number(m[1]) : undefined;
  };
  let m;
  if ((m = /^params\.(.+)$/.exec(f))) return [paramInput(m[1])].filter(Boolean);
  const lqr = editors.lqr, place = editors.place, kEd = editors.K;
  if (lqr && (m = /^Q_diag(?:\[(\d+)\])?$/.exec(f))) {
    const i = m[1] !== undefined ? Number(m[1]) : idxIn('Q_diag');
    return i !== undefined && lqr.q[i] ? [lqr.q[i][i]] : lqr.q.map((row, k) => row[k]);
  }
  if (lqr && (m = /^Q(?:\[(\d+)\](?:\[(\d+)\])?)?$/.exec(f))) {
    if (m[1] !== undefined && m[2] !== undefined) return [lqr.q[Number(m[1])]?.[Number(m[2])]].filter(Boolean);
    if (m[1] !== undefined) return lqr.q[Number(m[1])] || [];
    return lqr.q.flat().filter((i) => !i.disabled);
  }
  if (lqr && /^R(\[|$)/.test(f)) return [lqr.r];
  if (place && (m = /^poles(?:\[(\d+)\])?/.exec(f))) {
    const k = m[1] !== undefined ? Number(m[1]) : idxIn('poles');
    return k !== undefined && place.re[k] ? [place.re[k], place.im[k]] : [...place.re, ...place.im];
  }
  if (kEd && /^K(\[|$)/.test(f)) return kEd.k.flat();
  if ((m = /^estimator(?:\.(\w+))?/.exec(f))) {
    const map = { cutoff_rad_s: ui.estCutoff, poles: ui.estPoles, Qn_diag: ui.estQn, Rn_diag: ui.estRn, type: ui.estimator };
    if (m[1] && map[m[1]]) return [map[m[1]]];
    return [ui.estimator];
  }
  if ((m = /^swing_up(?:\.(\w+))?/.exec(f))) return [m[1] && ui.swingInputs[m[1]] ? ui.swingInputs[m[1]] : ui.swingEnabled];
  if (f === 'catch_deg') return [ui.catchDeg];
  if (f === 'method') return [ui.method];
  return [];
}

// ---- design -----------------------------------------------------------------------------

function showDesignError(message, inputs) {
  ui.designError.textContent = message;
  setInvalid(inputs, message);
  if (inputs.length && inputs[0]) ui.designError.dataset.field = inputs[0].dataset.q ?? inputs[0].id ?? '';
}

// An exception nothing expected (a bug, or an answer of an unexpected shape): shown in
// #design-error rather than lost in an unhandled rejection; the console keeps the stack.
function reportUnexpected(e) {
  console.error(e);
  if (!ui.designError) return;
  ui.designError.textContent = `Unexpected error in the design panel: ${e && e.message ? e.message : String(e)}`;
  ui.designError.dataset.field = 'unexpected';
}

function clearDesignErrors() {
  ui.designError.textContent = '';
  delete ui.designError.dataset.field;
  clearInvalid(ui.controllerBox);
}

// The last result no longer matches the editor: say so once, and tell the other panels.
function markStale(reason = 'The editor changed since this design: K is stale. Press Design to update it.') {
  if (!lastResult || !lastResult.fresh) return;
  lastResult.fresh = false;
  state.design = null;
  ui.stale.textContent = reason;
  ui.stale.hidden = false;
  ui.result.classList.add('stale');
  redrawPoles();
  bus.emit('design-cleared', {});
}

function resetResult() {
  const had = !!(lastResult && lastResult.fresh);
  lastResult = null;
  state.design = null;
  ui.result.hidden = true;
  ui.resultEmpty.hidden = false;
  ui.result.classList.remove('stale');
  ui.stale.hidden = true;
  clearDesignErrors();
  redrawPoles();
  if (had) bus.emit('design-cleared', {});
}

async function runDesign() {
  if (!state.plant) return;
  clearDesignErrors();
  designsRunning++;
  ui.designButton.disabled = true;
  ui.designStatus.textContent = 'designing…';
  try {
    await design();
  } catch (e) {
    ui.designStatus.textContent = '';
    reportUnexpected(e);
  } finally {
    designsRunning--;
    if (designsRunning === 0) {
      ui.designButton.disabled = false;
      if (ui.designStatus.textContent === 'designing…') ui.designStatus.textContent = '';
    }
  }
}

async function design() {
  // A plant switch in progress decides which plant (and editor) this is for.
  await settle();
  const seq = editSeq;
  // The inputs changed while this design was on its way: its answer, good or bad, is dropped.
  const outdated = () => {
    if (seq === editSeq) return false;
    ui.designStatus.textContent = 'The inputs changed while designing: press Design again.';
    return true;
  };
  const fail = (message, inputs = []) => {
    showDesignError(message, inputs);
    ui.designStatus.textContent = '';
    if (lastResult && lastResult.fresh) markStale('The last design failed: the K shown is from an earlier design.');
    else if (state.design) {
      state.design = null;
      bus.emit('design-cleared', {});
    }
  };
  let gain, params;
  try {
    params = readParams();
    gain = readGainSpec();
  } catch (e) {
    if (!(e instanceof FieldError)) throw e;
    if (e.field.startsWith('params.')) showParamsError(e.message, e.inputs);
    fail(e.message, e.inputs);
    return;
  }
  // The model must be the one of these parameters (settle() ran any pending update).
  if (modelError) {
    const name = /^params\.(.+)$/.exec(modelError.field)?.[1];
    fail(modelError.message, name ? [paramInput(name)].filter(Boolean) : []);
    return;
  }
  const discrete = isDiscrete();
  let request, response;
  if (gain.K) {
    const lin = linearization();
    if (!lin) {
      fail(`no ${OP} linearization for this plant: cannot compute eig(A − BK)`);
      return;
    }
    const { A, B } = lin;
    const K = gain.K;
    const Acl = A.map((row, i) => row.map((a, j) => a - B[i].reduce((s, b, l) => s + b * K[l][j], 0)));
    request = { plant: plantId, params, operating_point: OP, K };
    response = {
      K, closed_loop_poles: eigenvalues(Acl), open_loop_poles: lin.open_loop_poles, controllable: lin.controllable,
      ctrb_rank: lin.ctrb_rank, n: A.length, m: B[0].length, Ts: 0, method: 'K', computed_in_browser: true,
    };
  } else {
    request = { plant: plantId, params, operating_point: OP, ...gain };
    try {
      response = await api.design(request);
    } catch (e) {
      if (!(e instanceof ApiError)) throw e;
      if (outdated()) return;
      const inputs = inputsForField(e.field, e.message);
      let msg = e.message;
      if (e.field === 'Ts') msg += ' (Ts is the Run panel’s dt)';
      if (e.field.startsWith('params.')) showParamsError(e.message, inputs);
      fail(msg, inputs);
      return;
    }
  }
  if (outdated() || request.plant !== plantId) return;
  // An answer without a gain is not a design (thrown: runDesign shows it in #design-error).
  if (!Array.isArray(response?.K) || !response.K.every(Array.isArray) || !Array.isArray(response.closed_loop_poles))
    throw new Error('the design answer has no K or closed_loop_poles');
  lastResult = { request, response, discrete, Ts: discrete ? gain.Ts : 0, fresh: true };
  lastK = response.K;
  state.design = { request, response };
  renderResult();
  redrawPoles();
  ui.designStatus.textContent = `designed ${new Date().toLocaleTimeString()}`;
  if (editors.K) editors.K.copy.disabled = false;
  bus.emit('design-changed', { request, response });
}

function renderResult() {
  const { response, discrete, Ts } = lastResult;
  const K = response.K;
  const states = state.plant.states;
  ui.kResult.replaceChildren(
    h('caption', { class: 'sr-only', text: 'Gain K: one row per input, one column per state' }),
    h('thead', {}, h('tr', {}, h('td', {}), states.map((s) => h('th', { scope: 'col', text: s })))),
    h('tbody', {}, K.map((row, i) => h('tr', {},
      h('th', { scope: 'row', text: inputName(state.plant, i), title: `input ${i}, ${state.plant.inputs[i] || ''}` }),
      row.map((v, j) => h('td', { title: String(v), dataset: { k: `${i},${j}`, value: String(v) }, text: fmt(v, 6) }))))));
  poleItems(ui.closedPoles, response.closed_loop_poles, discrete);
  const bits = [];
  if (response.method === 'K') bits.push('K entered directly; poles eig(A − BK) computed in the browser');
  else bits.push(`method ${response.method}`);
  if (discrete) bits.push(`Ts = ${Ts} s (z-plane)`);
  if (typeof response.riccati_residual === 'number') bits.push(`Riccati residual ${fmt(response.riccati_residual, 2)}`);
  if (typeof response.max_pole_error_rel === 'number') bits.push(`pole error ${fmt(response.max_pole_error_rel, 2)} (rel.)`);
  if (Object.keys(lastResult.request.params || {}).length) bits.push(`${Object.keys(lastResult.request.params).length} edited parameter(s)`);
  const unstable = response.closed_loop_poles.some((p) => isUnstable(p, discrete));
  ui.designMeta.replaceChildren(bits.join(' · '), unstable ? h('strong', { class: 'fail', text: ' · closed loop unstable' }) : '');
  ui.stale.hidden = true;
  ui.result.classList.remove('stale');
  ui.result.hidden = false;
  ui.resultEmpty.hidden = true;
}

function redrawPoles() {
  if (!ui.plot) return;
  const lin = linearization();
  const discrete = isDiscrete();
  let closed = null, stale = false, Ts = null, dtBad = false;
  if (lastResult && lastResult.discrete === discrete) {
    closed = lastResult.response.closed_loop_poles;
    stale = !lastResult.fresh;
    if (discrete) Ts = lastResult.Ts;
  }
  if (discrete && Ts === null) {
    try {
      Ts = readDt();
    } catch {
      Ts = DEFAULT_DT;
      dtBad = true;
    }
  }
  let open = lin ? lin.open_loop_poles : [];
  if (discrete) open = open.map((p) => zOf(p, Ts));
  drawPolePlot(ui.plot, {
    open, closed, stale, discrete, whole: ui.whole.checked,
    note: discrete ? `open loop as z = e^(s·Ts), Ts = ${Ts} s${dtBad ? ' (the Run panel’s dt is not valid)' : ''}` : '',
  });
  ui.wholeRow.hidden = !discrete;
}

// ---- wiring -----------------------------------------------------------------------------

// An input the design depends on changed: answers under way are outdated, the shown K stale.
function edited(reason) {
  editSeq++;
  markStale(reason);
}

// Wraps an event handler so that an exception, thrown or rejected, shows in #design-error.
const guard = (fn) => (...args) => {
  try {
    const r = fn(...args);
    if (r && typeof r.catch === 'function') r.catch(reportUnexpected);
  } catch (e) {
    reportUnexpected(e);
  }
};

function wire() {
  ui.plantSelect.addEventListener('change', guard(() => loadPlant(ui.plantSelect.value)));

  const PARAMS_CHANGED = 'The parameters changed since this design: K is stale. Press Design to update it.';
  const onParam = (e) => {
    const input = e.target.closest('input[data-param]');
    if (!input) return;
    input.removeAttribute('aria-invalid');
    updateEditedMarks();
    edited(PARAMS_CHANGED);
    scheduleModel();
  };
  ui.paramsBody.addEventListener('input', guard(onParam));
  ui.paramsReset.addEventListener('click', guard(() => {
    for (const input of ui.paramsBody.querySelectorAll('input[data-param]')) input.value = defaultText[input.dataset.param];
    updateEditedMarks();
    edited(PARAMS_CHANGED);
    clearTimeout(modelTimer);
    modelTimer = null;
    modelPending = updateModel();
  }));

  ui.method.addEventListener('change', guard(() => {
    showMethod();
    edited();
  }));
  ui.domain.addEventListener('change', guard(() => {
    syncDomain();
    edited();
  }));
  // The method editor (Q, R, poles, K; the K editor's copy button calls edited() itself).
  ui.methodEditor.addEventListener('input', guard((e) => {
    e.target.removeAttribute?.('aria-invalid');
    edited();
  }));
  ui.methodEditor.addEventListener('change', guard((e) => {
    if (e.target.type === 'checkbox') edited();
  }));
  // The estimator and swing-up fields go into runs, not into the design: no edited() there.
  ui.estimator.addEventListener('change', guard(syncEstimator));
  ui.swingEnabled.addEventListener('change', guard(syncSwingUp));
  ui.catchDeg.addEventListener('input', () => { autoCatch = false; });
  for (const el of [ui.estimator, ui.estCutoff, ui.estPoles, ui.estQn, ui.estRn, ui.catchDeg, ...Object.values(ui.swingInputs), ui.swingEnabled])
    el.addEventListener('input', () => el.removeAttribute('aria-invalid'));
  ui.whole.addEventListener('change', guard(redrawPoles));

  ui.designButton.addEventListener('click', guard(runDesign));
  // Enter in any editor field (parameters included) designs.
  const onEnter = (e) => {
    if (e.key !== 'Enter' || e.isComposing) return;
    const t = e.target;
    if (!(t instanceof HTMLInputElement)) return;
    e.preventDefault();
    return runDesign();
  };
  ui.controllerBox.addEventListener('keydown', guard(onEnter));
  ui.paramsBody.addEventListener('keydown', guard(onEnter));

  // The discrete design depends on the Run panel's dt.
  const onDt = (e) => {
    if (e.target?.id !== 'dt-input') return;
    if (isDiscrete()) {
      syncDomain();
      edited('The run’s dt changed since this discrete design: K is stale. Press Design to update it.');
    }
  };
  document.addEventListener('input', guard(onDt));
  document.addEventListener('change', guard(onDt));
}

export async function initDesign(section) {
  buildSkeleton(section);
  wire();
  state.controllerSpec = controllerSpec;
  state.paramsReady = paramsReady;
  if (!state.plants.length) {
    ui.paramsError.textContent = 'The server lists no plants.';
    return;
  }
  const first = state.plants.find((p) => p.id === 'seesaw') || state.plants[0];
  await loadPlant(first.id);
}
