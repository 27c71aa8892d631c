// The run panel's settings form: where the run happens (rig_choice.js: the simulator or a
// physical rig, and its mode), duration, dt, x0 (one input per state of the chosen plant,
// with its presets), saturation, sensor noise, a disturbance, an excitation (an identification
// input added to the command: PRBS, chirp, square or sine), realtime and a name; and the
// run spec they make (POST /api/runs, docs/cli.md), each number parsed strictly, an error
// naming the spec field. On a rig the simulator's settings (x0, noise, disturbance) are
// hidden and not sent, realtime is always on, and the spec has the `rig` block.
// An angle of x0 is shown and typed in the angle unit chosen (scope/angle_units.js: rad or
// deg) and always sent in radians; a preset's value is sent exactly as the plant gives it.
import { state } from '../state.js';
import { el } from '../dom.js';
import { DECIMAL } from '../numbers.js';
import { createX0Presets } from './x0_presets.js';
import { createRigChoice } from './rig_choice.js';
import { angleUnit, onAngleUnit, displayUnit, toDisplay, fromDisplay } from '../scope/angle_units.js';

let uid = 0;

export class FieldError extends Error {
  constructor(field, message) {
    super(message);
    this.field = field;
  }
}

// A labelled input: <div class="field"><label>text</label><input ...></div>
export function field(text, input, extraClass = '') {
  const id = input.id || `run-f${(uid += 1)}`;
  input.id = id;
  return el('div', { class: `field ${extraClass}` }, el('label', { for: id, text }), input);
}

// A number field: text with the decimal keypad, parsed strictly by num() (a type="number"
// input silently drops what it cannot parse: Chromium turns "5,5" into 55, "-0,1" into -1).
function decimalInput(attrs) {
  return el('input', { type: 'text', inputmode: 'decimal', autocomplete: 'off', ...attrs });
}

function num(input, name, { optional = false, min = null, max = null, positive = false } = {}) {
  const raw = input.value.trim();
  if (raw === '') {
    if (optional) return null;
    throw new FieldError(name, `${name}: enter a number`);
  }
  if (raw.includes(',')) throw new FieldError(name, `${name}: "${raw}": use "." as the decimal point`);
  if (!DECIMAL.test(raw)) throw new FieldError(name, `${name}: "${raw}" is not a number`);
  const v = Number(raw);
  if (!Number.isFinite(v)) throw new FieldError(name, `${name}: "${raw}" is out of range`);
  if (positive && !(v > 0)) throw new FieldError(name, `${name} must be positive`);
  if (min !== null && v < min) throw new FieldError(name, `${name} must be at least ${min}`);
  if (max !== null && v > max) throw new FieldError(name, `${name} must be at most ${max}`);
  return v;
}

// Measured states: the positions (the velocities are named *_dot).
const measuredOf = (plant) => (plant.states || []).filter((s) => !s.endsWith('_dot'));

// actions: the row of Run / Stop / progress, put at the end of the form.
export function createSettings({ actions }) {
  const duration = decimalInput({ id: 'duration-input', value: '20', title: 'Run length, s (at most 3600)' });
  const dt = decimalInput({ id: 'dt-input', value: '0.001', title: 'Control period, s (at most 0.1)' });
  const x0Box = el('div', { class: 'x0-inputs' });
  const sat = decimalInput({ id: 'saturation-input', placeholder: 'none', title: 'Console input limit, V; blank = no limit' });
  const noise = decimalInput({ id: 'noise-input', placeholder: 'none', title: 'Gaussian sensor noise, standard deviation in each measured state\'s unit; blank = none' });
  const distType = el('select', { id: 'disturbance-type' },
    el('option', { value: 'none', text: 'none' }),
    el('option', { value: 'input_step', text: 'input step' }),
    el('option', { value: 'input_impulse', text: 'input impulse' }));
  const distTime = decimalInput({ id: 'disturbance-time', value: '5', title: 'When the disturbance starts, s' });
  const distMag = decimalInput({ id: 'disturbance-magnitude', value: '1', title: 'Added to the input voltage, V (impulse: for one control period)' });
  // An identification input on the command (controller.excitation, docs/cli.md): with K = 0
  // in the design panel, the input of an open-loop run.
  const excShape = el('select', { id: 'excitation-shape', title: 'A test signal added to the controller\'s command (seed 003 section 4.2)' },
    el('option', { value: 'none', text: 'none' }),
    el('option', { value: 'prbs', text: 'PRBS' }),
    el('option', { value: 'chirp', text: 'chirp' }),
    el('option', { value: 'square', text: 'square' }),
    el('option', { value: 'sine', text: 'sine' }));
  const excAmp = decimalInput({ id: 'excitation-amplitude', value: '1', title: 'Amplitude, V' });
  const excLow = decimalInput({ id: 'excitation-f-low', value: '0.2', title: 'PRBS: the band\'s low edge; chirp: the start; square and sine: the frequency, Hz' });
  const excHigh = decimalInput({ id: 'excitation-f-high', value: '5', title: 'PRBS: the band\'s high edge; chirp: the end (swept over the run), Hz' });
  const realtime = el('input', { type: 'checkbox', id: 'realtime-checkbox', checked: true,
    title: 'Checked: paced at wall clock (1 kHz in real time); unchecked: as fast as possible' });
  const name = el('input', { type: 'text', id: 'run-name', maxlength: '200', placeholder: 'optional', autocomplete: 'off' });

  let x0Inputs = [];
  let x0Units = [];   // the SI unit of each x0 input's state
  // An x0 input shows its state in the angle unit chosen (scope/angle_units.js); the value
  // set from a preset keeps its exact SI value (data-si) until the student types.
  const showX0 = (input, i, si) => {
    // In degrees to 12 digits (the seed's 0.212232037043 rad is 12.16 deg, not 12.16000000002).
    const shown = toDisplay(si, x0Units[i]);
    input.value = String(shown === si ? si : Number(shown.toPrecision(12)));
    input.dataset.si = String(si);
    input.dataset.shown = input.value;
  };
  const applyX0 = (x0) => x0Inputs.forEach((input, i) => {
    showX0(input, i, Number(x0[i] ?? 0));
    input.removeAttribute('aria-invalid');
  });
  const x0Label = (s, unit) => {
    const shown = displayUnit(unit, angleUnit());
    return shown ? `${s} (${shown})` : s;
  };
  const presets = createX0Presets({ apply: applyX0 });
  const rig = createRigChoice({ onChange: () => syncRig() });

  // The simulator's own settings, hidden on a rig (which starts where it is, measures what it
  // does and runs in its own real time).
  const x0Group = el('fieldset', { class: 'x0-group' }, el('legend', { text: 'Initial state x0' }), x0Box, presets.group);
  const noiseField = field('Sensor noise std', noise, 'narrow');
  const distGroup = el('fieldset', { class: 'dist-group' }, el('legend', { text: 'Disturbance' }),
    field('Type', distType),
    field('at t (s)', distTime, 'narrow'),
    field('Magnitude (V)', distMag, 'narrow'));
  const excGroup = el('fieldset', { class: 'dist-group exc-group' }, el('legend', { text: 'Excitation' }),
    field('Signal', excShape),
    field('Amplitude (V)', excAmp, 'narrow'),
    field('f low (Hz)', excLow, 'narrow'),
    field('f high (Hz)', excHigh, 'narrow'));
  const rigNote = el('p', { id: 'rig-sim-note', class: 'hint rig-sim-note', hidden: true,
    text: 'On a rig the run starts where the rig is and measures what it does: no start state, sensor noise or disturbance; always in real time.' });
  const realtimeTitle = realtime.title;

  const form = el('form', { class: 'run-settings', novalidate: true, 'aria-label': 'Run settings' },
    rig.row,
    el('div', { class: 'settings-row' },
      field('Duration (s)', duration, 'narrow'),
      field('dt (s)', dt, 'narrow'),
      x0Group, rigNote),
    el('div', { class: 'settings-row' },
      field('Saturation (V)', sat, 'narrow'),
      noiseField,
      distGroup,
      excGroup,
      el('div', { class: 'field check-field' },
        el('span', { class: 'field-spacer', 'aria-hidden': 'true', text: ' ' }),
        el('label', { class: 'check', for: 'realtime-checkbox' }, realtime, document.createTextNode(' Realtime'))),
      field('Name', name, 'grow')),
    rig.box,
    actions);

  let realtimeBefore = realtime.checked;  // the simulator's choice, back when it is chosen again
  let onRig = false;
  function syncRig() {
    const now = Boolean(rig.chosen());
    x0Group.hidden = now;
    noiseField.hidden = now;
    distGroup.hidden = now;
    rigNote.hidden = !now;
    if (now && !onRig) {
      realtimeBefore = realtime.checked;
      realtime.checked = true;
    } else if (!now && onRig) {
      realtime.checked = realtimeBefore;
    }
    realtime.disabled = now;
    realtime.title = now ? 'A rig runs in its own real time' : realtimeTitle;
    onRig = now;
  }

  const syncDisturbance = () => {
    const on = distType.value !== 'none';
    distTime.disabled = !on;
    distMag.disabled = !on;
  };
  distType.addEventListener('change', syncDisturbance);
  syncDisturbance();
  const syncExcitation = () => {
    const k = excShape.value;
    excAmp.disabled = k === 'none';
    excLow.disabled = k === 'none';
    excHigh.disabled = k !== 'prbs' && k !== 'chirp';
  };
  excShape.addEventListener('change', syncExcitation);
  syncExcitation();
  form.addEventListener('input', (e) => {
    if (e.target && e.target.removeAttribute) e.target.removeAttribute('aria-invalid');
  });

  let builtFor = null;  // id and states the x0 inputs were built for

  // The inputs of a plant (from the design panel): x0 per state, its presets, its saturation.
  function build(plant) {
    rig.build(plant);
    const key = plant ? `${plant.id}:${(plant.states || []).join(',')}` : '';
    if (key === builtFor) return;
    builtFor = key;
    x0Box.replaceChildren();
    x0Inputs = [];
    if (!plant || !Array.isArray(plant.states)) {
      x0Box.append(el('span', { class: 'hint', text: 'Choose a plant in the design panel.' }));
      presets.build(null);
      return;
    }
    x0Units = [];
    plant.states.forEach((s, i) => {
      const unit = plant.units && plant.units[i] ? plant.units[i] : '';
      const input = decimalInput({ 'data-x0': String(i), id: `x0-input-${i}`, 'data-unit': unit });
      x0Inputs.push(input);
      x0Units.push(unit);
      const f = field(x0Label(s, unit), input, 'narrow x0-field');
      f.dataset.state = s;
      x0Box.append(f);
    });
    const start = presets.build(plant);
    applyX0(start ? start.x0 : plant.states.map(() => 0));
    const limit = plant.limits && typeof plant.limits.saturation_v === 'number' ? plant.limits.saturation_v : null;
    sat.value = limit === null ? '' : String(limit);
    noise.title = `Gaussian sensor noise std, applied to every measured state (${measuredOf(plant).join(', ')}) in its unit; blank = none`;
  }

  // An x0 input's value in SI: the preset's exact value while the text is what was shown,
  // else the typed number in the unit shown.
  function x0Value(input, i) {
    const v = num(input, `x0[${i}]`);
    if (input.dataset.si !== undefined && input.value === input.dataset.shown) return Number(input.dataset.si);
    return fromDisplay(v, x0Units[i], angleUnit());
  }

  // The angle unit changed: each x0 input shows its SI value in the new unit.
  onAngleUnit((next) => {
    const prev = next === 'deg' ? 'rad' : 'deg';
    x0Inputs.forEach((input, i) => {
      const label = input.parentNode && input.parentNode.querySelector('label');
      if (label && input.parentNode.dataset.state) label.textContent = x0Label(input.parentNode.dataset.state, x0Units[i]);
      const raw = input.value.trim();
      let si = null;
      if (input.dataset.si !== undefined && input.value === input.dataset.shown) si = Number(input.dataset.si);
      else if (DECIMAL.test(raw) && Number.isFinite(Number(raw))) si = fromDisplay(Number(raw), x0Units[i], prev);
      if (si !== null) showX0(input, i, si);
    });
  });

  // The run spec for `plant`; params: the design panel's checked parameter overrides
  // (state.paramsReady()). Throws FieldError naming the field.
  function spec(plant, params) {
    if (!plant) throw new FieldError('plant', 'plant: choose a plant in the design panel first');
    if (!plant.states || x0Inputs.length !== plant.states.length) build(plant);
    const s = { plant: plant.id };
    if (params && Object.keys(params).length) s.params = { ...params };
    // The limits of docs/cli.md, checked here to point at the input before a round trip.
    s.duration_s = num(duration, 'duration_s', { positive: true, max: 3600 });
    s.dt_s = num(dt, 'dt_s', { positive: true, max: 0.1 });
    if (s.dt_s > s.duration_s) throw new FieldError('dt_s', `dt_s (${s.dt_s} s) must not exceed duration_s (${s.duration_s} s)`);
    const hardware = rig.block();
    if (!hardware) s.x0 = x0Inputs.map((input, i) => x0Value(input, i));
    try {
      s.controller = state.controllerSpec();
    } catch (e) {
      const f = e && e.field ? e.field : 'controller';
      const err = new FieldError(f.startsWith('controller') ? f : `controller.${f}`, e && e.message ? e.message : String(e));
      err.controller = true;
      throw err;
    }
    if (excShape.value !== 'none') {
      const k = excShape.value;
      const e = { shape: k, amplitude: num(excAmp, 'controller.excitation.amplitude') };
      const lo = num(excLow, 'controller.excitation.f_low', { positive: true });
      if (k === 'prbs' || k === 'chirp') {
        const hi = num(excHigh, 'controller.excitation.f_high', { positive: true });
        if (!(hi > lo)) throw new FieldError('controller.excitation.band_hz', `controller.excitation: f high (${hi} Hz) must be above f low (${lo} Hz)`);
        if (k === 'prbs') e.band_hz = [lo, hi];
        else Object.assign(e, { f0_hz: lo, f1_hz: hi, sweep_s: s.duration_s });
      } else {
        e.period_s = 1 / lo;
      }
      s.controller.excitation = e;
    }
    s.actuator = { saturation_v: num(sat, 'actuator.saturation_v', { optional: true, min: 0 }) };
    const std = hardware ? null : num(noise, 'sensors.noise_std', { optional: true, min: 0 });
    if (std !== null) s.sensors = { noise_std: measuredOf(plant).map(() => std) };
    if (!hardware && distType.value !== 'none') {
      s.disturbances = [{
        type: distType.value,
        t_s: num(distTime, 'disturbances[0].t_s', { min: 0 }),
        magnitude: num(distMag, 'disturbances[0].magnitude'),
      }];
    }
    s.realtime = hardware ? true : realtime.checked;
    if (hardware) s.rig = hardware;
    const n = name.value.trim();
    if (n) s.name = n;
    return s;
  }

  // The start the design panel's Analysis previews from: {x0 (SI; null on a rig), saturation_v
  // (V, null for none)}. Throws FieldError naming the input.
  function start(plant) {
    if (!plant) return { x0: null, saturation_v: null };
    if (!plant.states || x0Inputs.length !== plant.states.length) build(plant);
    const x0 = rig.block() ? null : x0Inputs.map((input, i) => x0Value(input, i));
    return { x0, saturation_v: num(sat, 'actuator.saturation_v', { optional: true, min: 0 }) };
  }

  // "Load this run's settings": a stored run's spec into the form, as if typed (the x0 inputs
  // are those of its plant, which the design panel switched to first). Returns the spec fields
  // the form has no input for.
  function load(s) {
    const skipped = [];
    const put = (input, v) => {
      input.value = v;
      input.removeAttribute('aria-invalid');
    };
    const known = ['plant', 'params', 'parameter_set', 'duration_s', 'dt_s', 'x0', 'controller', 'actuator', 'sensors', 'disturbances', 'realtime', 'name', 'rig'];
    for (const k of Object.keys(s)) if (!known.includes(k)) skipped.push(k);
    if (s.rig) skipped.push('rig (choose it in "Run on")');
    put(duration, String(s.duration_s ?? 20));
    put(dt, String(s.dt_s ?? 0.001));
    if (Array.isArray(s.x0) && s.x0.length === x0Inputs.length) applyX0(s.x0);
    else if (s.x0 !== undefined) skipped.push('x0');
    const act = s.actuator || {};
    const plantSat = state.plant && state.plant.limits ? state.plant.limits.saturation_v : null;
    const satV = act.saturation_v !== undefined ? act.saturation_v : plantSat;
    put(sat, typeof satV === 'number' ? String(satV) : '');
    for (const k of Object.keys(act)) if (k !== 'saturation_v') skipped.push(`actuator.${k}`);
    const sens = s.sensors || {};
    const std = sens.noise_std;
    const oneStd = Array.isArray(std) && std.length > 0 && std.every((v) => v === std[0]);
    put(noise, oneStd ? String(std[0]) : '');
    if (std !== undefined && !oneStd) skipped.push('sensors.noise_std (not one value for every measured state)');
    for (const k of Object.keys(sens)) if (k !== 'noise_std') skipped.push(`sensors.${k}`);
    const dist = Array.isArray(s.disturbances) ? s.disturbances : [];
    const d0 = dist[0];
    if (dist.length === 1 && (d0.type === 'input_step' || d0.type === 'input_impulse')) {
      distType.value = d0.type;
      put(distTime, String(d0.t_s));
      put(distMag, String(d0.magnitude));
    } else {
      distType.value = 'none';
      if (dist.length) skipped.push('disturbances (the form has one input step or impulse)');
    }
    syncDisturbance();
    const e = s.controller && s.controller.excitation;
    excShape.value = 'none';
    if (e && ['prbs', 'chirp', 'square', 'sine'].includes(e.shape)) {
      excShape.value = e.shape;
      put(excAmp, String(e.amplitude ?? 1));
      const extra = { prbs: ['band_hz'], chirp: ['f0_hz', 'f1_hz', 'sweep_s'], square: ['period_s'], sine: ['period_s'] }[e.shape];
      if (e.shape === 'prbs' && Array.isArray(e.band_hz)) {
        put(excLow, String(e.band_hz[0]));
        put(excHigh, String(e.band_hz[1]));
      } else if (e.shape === 'chirp') {
        put(excLow, String(e.f0_hz));
        put(excHigh, String(e.f1_hz));
        if (e.sweep_s !== undefined && e.sweep_s !== s.duration_s) skipped.push('controller.excitation.sweep_s (the form sweeps over the run)');
      } else if (typeof e.period_s === 'number') {
        put(excLow, String(1 / e.period_s));
      }
      for (const k of Object.keys(e)) if (k !== 'shape' && k !== 'amplitude' && !extra.includes(k)) skipped.push(`controller.excitation.${k}`);
    } else if (e) {
      skipped.push('controller.excitation');
    }
    syncExcitation();
    if (!rig.chosen()) realtime.checked = s.realtime !== false;
    // The design panel's discrete design follows the run's dt.
    dt.dispatchEvent(new Event('input', { bubbles: true }));
    return skipped;
  }

  // The run inputs a spec field names, if any.
  function inputFor(f) {
    if (!f) return [];
    let m = f.match(/^x0\[(\d+)\]/);
    if (m) return x0Inputs[Number(m[1])] ? [x0Inputs[Number(m[1])]] : x0Inputs;
    if (/^x0\b/.test(f)) return x0Inputs;
    if (/^duration_s/.test(f)) return [duration];
    if (/^dt_s/.test(f)) return [dt];
    if (/^actuator/.test(f)) return [sat];
    if (/^sensors/.test(f)) return [noise];
    m = f.match(/^disturbances(\[\d+\])?\.?(\w+)?/);
    if (m) {
      if (m[2] === 't_s') return [distTime];
      if (m[2] === 'magnitude') return [distMag];
      return [distType];
    }
    m = f.match(/^controller\.excitation\.?(\w+)?/);
    if (m) {
      if (m[1] === 'amplitude') return [excAmp];
      if (m[1] === 'f_low' || m[1] === 'f0_hz' || m[1] === 'period_s') return [excLow];
      if (m[1] === 'f_high' || m[1] === 'f1_hz' || m[1] === 'band_hz') return [excHigh];
      return [excShape];
    }
    if (/^realtime/.test(f)) return [realtime];
    if (/^rig\b/.test(f)) return rig.inputFor(f);
    if (/^name/.test(f)) return [name];
    return [];
  }

  return { form, build, spec, start, load, inputFor, rig };
}
