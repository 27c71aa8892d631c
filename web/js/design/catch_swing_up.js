// The design panel's catch range and energy swing-up (run spec controller.catch_deg and
// controller.swing_up), shown as the plant's facts say (GET /api/plants/{id}):
//   catch: {applies, default_deg}  balancing only within catch_deg of upright makes sense
//   swing_up: {available, reason}  the server has a swing-up model for this rig (or why not)
// Turning swing-up on fills catch_deg with catch.default_deg when it is empty.
import { el as h } from '../dom.js';
import { FieldError, numInput, parseNumber } from './fields.js';

// Server defaults of the swing-up (docs/models.md, the swing-up section after seed 003), shown as placeholders.
const SWINGUP_FIELDS = [
  { key: 'k_e', id: 'swingup-k-e', label: 'k_e', unit: '(m/s²)/J', placeholder: '1000', help: 'energy pumping gain' },
  { key: 'a_max', id: 'swingup-a-max', label: 'a_max', unit: 'm/s²', placeholder: '5', help: 'largest pivot acceleration' },
  { key: 'energy_ratio', id: 'swingup-energy-ratio', label: 'energy_ratio', unit: 'E_r/2mgl', placeholder: '1.1', help: 'target energy over the upright energy' },
];

export function createCatchSwingUp() {
  const enabled = h('input', { type: 'checkbox', id: 'swingup-enabled' });
  const inputs = {};
  const rows = SWINGUP_FIELDS.map((f) => {
    const input = numInput({ id: f.id, placeholder: f.placeholder, disabled: true, title: `${f.help}; empty: ${f.placeholder} (server default)` });
    inputs[f.key] = input;
    return h('div', { class: 'grid-row' }, h('label', { for: f.id, text: f.label, title: f.help }), input, h('span', { class: 'unit', text: f.unit }));
  });
  const catchDeg = numInput({ id: 'catch-deg', placeholder: 'always on', title: 'balance only within this angle of upright; empty: always on' });
  const unavailable = h('p', { class: 'hint', id: 'swingup-unavailable', hidden: true });
  const hint = h('p', { class: 'hint' });
  const box = h('fieldset', { class: 'subgroup', id: 'swingup-fields', hidden: true },
    h('legend', { text: 'Swing-up and catch range' }),
    h('div', { class: 'row' }, enabled, h('label', { for: 'swingup-enabled', text: 'Energy swing-up from hanging' })),
    unavailable,
    h('div', { class: 'grid-rows' }, rows,
      h('div', { class: 'grid-row' }, h('label', { for: 'catch-deg', text: 'catch_deg' }), catchDeg, h('span', { class: 'unit', text: 'deg' }))),
    hint);

  let shown = false;      // this plant has a catch range or a swing-up
  let available = false;  // ... and the server can swing it up
  let defaultDeg = null;  // catch_deg filled in when swing-up is turned on
  let autoCatch = false;  // catch_deg was filled in by turning swing-up on

  function sync() {
    const on = enabled.checked;
    for (const input of Object.values(inputs)) input.disabled = !on;
    if (on && catchDeg.value.trim() === '' && defaultDeg !== null) {
      catchDeg.value = String(defaultDeg);
      autoCatch = true;
    } else if (!on && autoCatch && catchDeg.value.trim() === String(defaultDeg)) {
      catchDeg.value = '';
      autoCatch = false;
    }
  }
  enabled.addEventListener('change', sync);
  catchDeg.addEventListener('input', () => { autoCatch = false; });
  for (const input of [catchDeg, enabled, ...Object.values(inputs)]) input.addEventListener('input', () => input.removeAttribute('aria-invalid'));

  function build(plant) {
    const applies = plant.catch?.applies === true;
    available = plant.swing_up?.available === true;
    shown = applies || available;
    defaultDeg = typeof plant.catch?.default_deg === 'number' ? plant.catch.default_deg : null;
    box.hidden = !shown;
    enabled.disabled = !available;
    unavailable.hidden = !shown || available;
    unavailable.textContent = available ? '' : `Swing-up is not available: ${plant.swing_up?.reason || 'the server has no swing-up for this rig'}. Only the catch range applies.`;
    hint.textContent = 'Empty swing-up fields take the server’s defaults (docs/models.md). catch_deg: balance within this angle of upright, swing up outside' +
      (defaultDeg !== null ? ` (${defaultDeg}° when swing-up is turned on).` : '.');
    if (enabled.checked && !available) {
      enabled.checked = false;
      sync();
    }
    if (!shown) {
      enabled.checked = false;
      catchDeg.value = '';
      sync();
    }
  }

  // {swing_up?, catch_deg?} of the run spec's controller.
  function read() {
    const out = {};
    if (!shown) return out;
    if (enabled.checked && available) {
      const su = {};
      for (const f of SWINGUP_FIELDS) {
        const v = parseNumber(inputs[f.key], `swing_up.${f.key}`, { allowEmpty: true });
        if (v !== undefined) su[f.key] = v;
      }
      out.swing_up = su;
    }
    const c = parseNumber(catchDeg, 'catch_deg', { allowEmpty: true });
    if (c !== undefined) {
      if (c < 0) throw new FieldError('catch_deg', 'must be >= 0 deg (0: always on)', [catchDeg]);
      out.catch_deg = c;
    }
    return out;
  }

  // A stored run's controller.swing_up and controller.catch_deg into the fields, as if typed.
  // Returns the fields it could not take.
  function load(c) {
    const skipped = [];
    if (!shown) {
      if (c.swing_up !== undefined) skipped.push('controller.swing_up (this plant has none)');
      if (c.catch_deg !== undefined) skipped.push('controller.catch_deg (this plant has no catch range)');
      return skipped;
    }
    const su = c.swing_up && typeof c.swing_up === 'object' ? c.swing_up : null;
    if (su && !available) skipped.push('controller.swing_up (not available on this plant)');
    for (const f of SWINGUP_FIELDS) inputs[f.key].value = su && typeof su[f.key] === 'number' ? String(su[f.key]) : '';
    if (su) for (const k of Object.keys(su)) if (!SWINGUP_FIELDS.some((f) => f.key === k)) skipped.push(`controller.swing_up.${k}`);
    catchDeg.value = typeof c.catch_deg === 'number' ? String(c.catch_deg) : '';
    autoCatch = false;
    enabled.checked = Boolean(su) && available;
    for (const input of [catchDeg, enabled, ...Object.values(inputs)]) input.removeAttribute('aria-invalid');
    for (const input of Object.values(inputs)) input.disabled = !enabled.checked;
    return skipped;
  }

  // The inputs of an API field swing_up[.name] or catch_deg (without "controller."), or null.
  function inputsFor(f) {
    if (f === 'catch_deg') return [catchDeg];
    const m = /^swing_up(?:\.(\w+))?/.exec(f);
    if (!m) return null;
    return [m[1] && inputs[m[1]] ? inputs[m[1]] : enabled];
  }

  return { box, build, read, load, inputsFor };
}
