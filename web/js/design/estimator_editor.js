// The design panel's velocity estimator (used by runs, not by the design): high-pass
// derivative, finite difference, Luenberger observer (poles from the plant's
// default_design.observer_poles to start with) or Kalman filter. read() is the run spec's
// controller.estimator, or null for the server's default.
import { el as h } from '../dom.js';
import { FieldError, numInput, parseNumber, parseList, poleText } from './fields.js';

const DEFAULT_CUTOFF = 50;  // rad/s, the server's default cutoff

// Measured states: the positions the encoders read (the velocities are named *_dot).
const measuredOf = (plant) => plant.states.filter((s) => !s.endsWith('_dot'));

export function createEstimatorEditor() {
  const select = h('select', { id: 'estimator-select' },
    h('option', { value: 'high_pass', text: 'High-pass derivative (default)' }),
    h('option', { value: 'finite_difference', text: 'Finite difference' }),
    h('option', { value: 'luenberger', text: 'Luenberger observer' }),
    h('option', { value: 'kalman', text: 'Kalman filter' }));
  const cutoff = numInput({ id: 'est-cutoff', value: String(DEFAULT_CUTOFF) });
  const textInput = (attrs) => h('input', { type: 'text', autocomplete: 'off', spellcheck: 'false', class: 'wide', ...attrs });
  const poles = textInput({ id: 'est-poles' });
  const qn = textInput({ id: 'est-qn', placeholder: 'server default' });
  const rn = textInput({ id: 'est-rn', placeholder: 'server default' });
  const fields = {
    high_pass: h('div', { class: 'est-fields', dataset: { estimator: 'high_pass' } },
      h('div', { class: 'row' }, h('label', { for: 'est-cutoff', text: 'Cutoff' }), cutoff, h('span', { class: 'unit', text: 'rad/s' })),
      h('p', { class: 'hint', text: 'Velocities from the encoders through s·ω/(s + ω) (seed 003 eq. 33).' })),
    finite_difference: h('div', { class: 'est-fields', dataset: { estimator: 'finite_difference' }, hidden: true },
      h('p', { class: 'hint', text: 'Velocities by differencing successive encoder readings (seed 001).' })),
    luenberger: h('div', { class: 'est-fields', dataset: { estimator: 'luenberger' }, hidden: true },
      h('div', { class: 'row' }, h('label', { for: 'est-poles', text: 'Observer poles' }), poles),
      h('p', { class: 'hint', text: 's-plane, n of them, separated by commas; complex as -30±5j.' })),
    kalman: h('div', { class: 'est-fields', dataset: { estimator: 'kalman' }, hidden: true },
      h('div', { class: 'row' }, h('label', { for: 'est-qn', text: 'Qn_diag' }), qn),
      h('div', { class: 'row' }, h('label', { for: 'est-rn', text: 'Rn_diag' }), rn),
      h('p', { class: 'hint', text: 'Process and measurement noise variances; empty fields take the server’s defaults (encoder quantization).' })),
  };
  const box = h('fieldset', { class: 'subgroup', id: 'estimator-fields' },
    h('legend', { text: 'Velocity estimator (used by runs)' }),
    h('div', { class: 'row' }, h('label', { for: 'estimator-select', text: 'Estimator' }), select),
    Object.values(fields));

  const sync = () => {
    for (const [type, f] of Object.entries(fields)) f.hidden = type !== select.value;
  };
  select.addEventListener('change', sync);
  for (const input of [select, cutoff, poles, qn, rn]) input.addEventListener('input', () => input.removeAttribute('aria-invalid'));

  function build(plant) {
    const n = plant.states.length;
    const measured = measuredOf(plant);
    const observer = plant.default_design?.observer_poles;
    poles.value = Array.isArray(observer) && observer.length === n
      ? observer.map((p) => poleText(Array.isArray(p) ? p : [p, 0])).join(', ')
      : Array.from({ length: n }, (_, k) => -40 - 5 * k).join(', ');
    qn.value = '';
    rn.value = '';
    qn.placeholder = `server default; ${n} entries (states)`;
    rn.placeholder = `server default; ${measured.length} (${measured.join(', ')})`;
    qn.title = `process noise variances, ${n} entries: ${plant.states.join(', ')}`;
    rn.title = `measurement noise variances, ${measured.length} entries: ${measured.join(', ')}`;
  }

  function read() {
    const type = select.value;
    if (type === 'high_pass') {
      const c = parseNumber(cutoff, 'estimator.cutoff_rad_s');
      if (!(c > 0)) throw new FieldError('estimator.cutoff_rad_s', 'must be > 0 rad/s', [cutoff]);
      return c === DEFAULT_CUTOFF ? null : { type, cutoff_rad_s: c };
    }
    if (type === 'finite_difference') return { type };
    if (type === 'luenberger') return { type, poles: parseList(poles, 'estimator.poles', { complex: true }) };
    const e = { type };
    const q = parseList(qn, 'estimator.Qn_diag', { allowEmpty: true });
    const r = parseList(rn, 'estimator.Rn_diag', { allowEmpty: true });
    if (q) e.Qn_diag = q;
    if (r) e.Rn_diag = r;
    return e;
  }

  // A stored run's controller.estimator (absent: the default high-pass) into the editor, as
  // if typed. Returns the fields it could not take.
  function load(e) {
    const skipped = [];
    const est = e || { type: 'high_pass' };
    if (!fields[est.type]) return [`controller.estimator.type ${est.type}`];
    select.value = est.type;
    if (est.type === 'high_pass') cutoff.value = String(est.cutoff_rad_s ?? DEFAULT_CUTOFF);
    if (est.type === 'luenberger' && Array.isArray(est.poles))
      poles.value = est.poles.map((p) => poleText(Array.isArray(p) ? p : [p, 0])).join(', ');
    if (est.type === 'kalman') {
      qn.value = Array.isArray(est.Qn_diag) ? est.Qn_diag.join(', ') : '';
      rn.value = Array.isArray(est.Rn_diag) ? est.Rn_diag.join(', ') : '';
    }
    const known = { high_pass: ['cutoff_rad_s'], finite_difference: [], luenberger: ['poles'], kalman: ['Qn_diag', 'Rn_diag'] }[est.type];
    for (const k of Object.keys(est)) if (k !== 'type' && !known.includes(k)) skipped.push(`controller.estimator.${k}`);
    for (const input of [select, cutoff, poles, qn, rn]) input.removeAttribute('aria-invalid');
    sync();
    return skipped;
  }

  // The inputs of an API field "estimator[.name]" (without "controller."), or null.
  function inputsFor(f) {
    const m = /^estimator(?:\.(\w+))?/.exec(f);
    if (!m) return null;
    const map = { cutoff_rad_s: cutoff, poles, Qn_diag: qn, Rn_diag: rn, type: select };
    return [m[1] && map[m[1]] ? map[m[1]] : select];
  }

  return { box, build, read, load, inputsFor };
}
