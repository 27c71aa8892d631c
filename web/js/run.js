// The run panel: run settings, Run / Stop, progress and status, the live plots (plots.js),
// the metrics (metrics.js), stored runs opened from the history and overlays of several.
// Talks to the other panels only through state.js's bus (see the events listed there).
import { api } from './api.js';
import { state, bus, fmt } from './state.js';
import { RunData, RunPlots, signalGroups, plottedColumns, PALETTE } from './plots.js';
import { renderMetrics, renderOverlaySummary, renderEmpty } from './metrics.js';
import { el } from './dom.js';

const FINAL = new Set(['completed', 'stopped', 'failed', 'interrupted']);
const STATUS_TEXT = {
  idle: 'Ready', starting: 'Starting…', queued: 'Queued', running: 'Running', stopping: 'Stopping…',
  completed: 'Completed', stopped: 'Stopped', failed: 'Failed', interrupted: 'Interrupted',
  loading: 'Loading…', overlay: 'Overlay', error: 'Not started',
};
// seed 000 (Table 6 runs): the cart at -0.374 m, the seesaw resting on its stop (12.16 deg).
const SEESAW_SEED_X0 = [-0.374, 0.212232037043, 0, 0];
const DEFAULT_BAND = 0.05;  // fulcrum metrics --band default (rad)

let uid = 0;

// A labelled input: <label class="field"><span>text</span><input ...></label>
function field(text, input, extraClass = '') {
  const id = input.id || `run-f${(uid += 1)}`;
  input.id = id;
  return el('div', { class: `field ${extraClass}` }, el('label', { for: id, text }), input);
}

// A number field: text with the decimal keypad, parsed strictly by num() (a type="number"
// input silently drops what it cannot parse: Chromium turns "5,5" into 55, "-0,1" into -1).
function decimalInput(attrs) {
  return el('input', { type: 'text', inputmode: 'decimal', autocomplete: 'off', ...attrs });
}

// A decimal number: optional sign, digits with an optional '.', optional exponent.
const DECIMAL = /^[+-]?(?:\d+\.?\d*|\.\d+)(?:[eE][+-]?\d+)?$/;

class FieldError extends Error {
  constructor(field, message) {
    super(message);
    this.field = field;
  }
}

// The chosen plant with what the run panel needs (states, units, limits, balanced signal),
// completed from GET /api/plants when the design panel's object lacks some.
function chosenPlant() {
  const p = state.plant;
  if (!p || !p.id) return null;
  const listed = (state.plants || []).find((q) => q.id === p.id) || {};
  return { ...listed, ...p, states: p.states || listed.states, units: p.units || listed.units,
    limits: p.limits || listed.limits, balanced_signal: p.balanced_signal || listed.balanced_signal,
    inputs: p.inputs || listed.inputs };
}

function isRotary(plant) {
  return plant && (plant.id === 'qube' || plant.id === 'furuta' || plant.balanced_signal === 'pendulum');
}

function opPoint(plant, name) {
  const lin = plant && plant.linearization;
  const p = lin && lin[name];
  return p && Array.isArray(p.x0) ? p.x0 : null;
}

// The x0 presets of a plant: {seed: {x0, title, label}, zero, tilt?}.
function presets(plant) {
  const n = plant && plant.states ? plant.states.length : 0;
  const zero = opPoint(plant, 'upright') || new Array(n).fill(0);
  const out = {
    zero: { x0: zero, label: 'Zero', title: 'The upright operating point: every state 0 (nothing to correct)' },
  };
  if (plant && plant.id === 'seesaw') {
    out.seed = {
      x0: SEESAW_SEED_X0.slice(0, n),
      label: 'Seed start',
      title: 'Seed 000, Table 6 runs: cart at x_c = -0.374 m, seesaw resting on its stop theta = 0.212232037043 rad (12.16°), at rest',
    };
  } else if (isRotary(plant)) {
    const down = opPoint(plant, 'downright') || [0, Math.PI, 0, 0].slice(0, n);
    out.seed = {
      x0: down,
      label: 'Hanging down',
      title: `Seeds 001/003 swing-up start: the pendulum hanging down (operating point "downright", pendulum = π rad); needs swing-up in the controller`,
    };
    const tilt = zero.slice();
    const k = plant.states.indexOf('pendulum');
    if (k >= 0) tilt[k] = 0.1;
    out.tilt = { x0: tilt, label: 'Tilt 0.1 rad', title: 'Near upright: the pendulum tilted by 0.1 rad (5.7°), within reach of a balance controller' };
  } else {
    out.seed = { x0: zero.slice(), label: 'Seed start', title: 'No seed start known for this plant: the operating point' };
  }
  return out;
}

export function initRun(section) {
  // ---- the DOM ------------------------------------------------------------------------------
  const durationInput = decimalInput({ id: 'duration-input', value: '20', title: 'Run length, s (at most 3600)' });
  const dtInput = decimalInput({ id: 'dt-input', value: '0.001', title: 'Control period, s (at most 0.1)' });
  const x0Box = el('div', { class: 'x0-inputs' });
  const presetSeed = el('button', { type: 'button', id: 'x0-preset-seed', class: 'small' }, 'Seed start');
  const presetTilt = el('button', { type: 'button', id: 'x0-preset-tilt', class: 'small', hidden: true }, 'Tilt');
  const presetZero = el('button', { type: 'button', id: 'x0-preset-zero', class: 'small' }, 'Zero');
  const satInput = decimalInput({ id: 'saturation-input', placeholder: 'none', title: 'Console input limit, V; blank = no limit' });
  const noiseInput = decimalInput({ id: 'noise-input', placeholder: 'none', title: 'Gaussian sensor noise, standard deviation in each measured state\'s unit; blank = none' });
  const distType = el('select', { id: 'disturbance-type' },
    el('option', { value: 'none', text: 'none' }),
    el('option', { value: 'input_step', text: 'input step' }),
    el('option', { value: 'input_impulse', text: 'input impulse' }));
  const distTime = decimalInput({ id: 'disturbance-time', value: '5', title: 'When the disturbance starts, s' });
  const distMag = decimalInput({ id: 'disturbance-magnitude', value: '1', title: 'Added to the input voltage, V (impulse: for one control period)' });
  const realtimeBox = el('input', { type: 'checkbox', id: 'realtime-checkbox', checked: true });
  const nameInput = el('input', { type: 'text', id: 'run-name', maxlength: '200', placeholder: 'optional', autocomplete: 'off' });

  const runButton = el('button', { type: 'submit', id: 'run-button', class: 'primary' }, 'Run');
  const stopButton = el('button', { type: 'button', id: 'stop-button', class: 'danger', disabled: true }, 'Stop');
  const progress = el('progress', { id: 'run-progress', max: '1', value: '0', 'aria-label': 'Run progress (t / duration)' });
  const statusEl = el('span', { id: 'run-status', class: 'run-status', 'data-status': 'idle', role: 'status', 'aria-live': 'polite', text: STATUS_TEXT.idle });
  const timeEl = el('span', { id: 'run-time', class: 'run-time mono', 'aria-hidden': 'true' });
  const idEl = el('span', { id: 'run-id', class: 'run-id' });
  const droppedEl = el('span', { id: 'run-dropped', class: 'run-dropped', hidden: true });
  const errorEl = el('div', { id: 'run-error', class: 'error', role: 'alert' });
  // The run started here, while the plots show another: "run N is running — Show".
  const liveText = el('span', { class: 'live-run-text' });
  const liveShow = el('button', { type: 'button', id: 'live-run-show', class: 'small', text: 'Show' });
  const liveBar = el('div', { id: 'live-run-bar', class: 'live-run-bar', role: 'status', hidden: true },
    el('span', { class: 'live-run-dot', 'aria-hidden': 'true' }), liveText, liveShow);
  const legendEl = el('div', { id: 'overlay-legend', class: 'overlay-legend', hidden: true, 'aria-label': 'Overlaid runs' });
  const plotsEl = el('div', { id: 'plots', class: 'plots' });
  const metricsPanel = el('section', { id: 'metrics-panel', class: 'metrics-panel', 'aria-label': 'Run metrics' });

  const form = el('form', { class: 'run-settings', novalidate: true, 'aria-label': 'Run settings' },
    el('div', { class: 'settings-row' },
      field('Duration (s)', durationInput, 'narrow'),
      field('dt (s)', dtInput, 'narrow'),
      el('fieldset', { class: 'x0-group' }, el('legend', { text: 'Initial state x0' }),
        x0Box,
        el('div', { class: 'x0-presets', role: 'group', 'aria-label': 'Initial state presets' }, presetSeed, presetTilt, presetZero))),
    el('div', { class: 'settings-row' },
      field('Saturation (V)', satInput, 'narrow'),
      field('Sensor noise std', noiseInput, 'narrow'),
      el('fieldset', { class: 'dist-group' }, el('legend', { text: 'Disturbance' }),
        field('Type', distType),
        field('at t (s)', distTime, 'narrow'),
        field('Magnitude (V)', distMag, 'narrow')),
      el('div', { class: 'field check-field' },
        el('span', { class: 'field-spacer', 'aria-hidden': 'true', text: ' ' }),
        el('label', { class: 'check', for: 'realtime-checkbox' }, realtimeBox, document.createTextNode(' Realtime'))),
      field('Name', nameInput, 'grow')),
    el('div', { class: 'run-actions' },
      runButton, stopButton, progress, statusEl, timeEl, idEl, droppedEl));

  section.classList.add('run-panel');
  section.append(form, liveBar, errorEl, legendEl, plotsEl,
    el('p', { class: 'hint plots-hint', text: 'Drag across a plot to zoom in time, double-click to reset.' }),
    metricsPanel);

  const plots = new RunPlots(plotsEl);
  plots.clear('Run a controller, or open a run from the history, to see its signals here.');
  renderEmpty(metricsPanel, 'The metrics of a run appear here when it ends.');
  realtimeBox.title = 'Checked: paced at wall clock (1 kHz in real time); unchecked: as fast as possible';
  const syncDisturbance = () => {
    const on = distType.value !== 'none';
    distTime.disabled = !on;
    distMag.disabled = !on;
  };
  distType.addEventListener('change', syncDisturbance);
  syncDisturbance();

  // ---- settings per plant -------------------------------------------------------------------
  let settingsPlant = null;  // id and states the x0 inputs were built for
  let x0Inputs = [];
  let plantPresets = presets(null);

  function buildPlantSettings(plant) {
    const key = plant ? `${plant.id}:${(plant.states || []).join(',')}` : '';
    if (key === settingsPlant) return;
    settingsPlant = key;
    x0Box.replaceChildren();
    x0Inputs = [];
    plantPresets = presets(plant);
    if (!plant || !Array.isArray(plant.states)) {
      x0Box.append(el('span', { class: 'hint', text: 'Choose a plant in the design panel.' }));
      presetSeed.disabled = true;
      presetZero.disabled = true;
      presetTilt.hidden = true;
      return;
    }
    plant.states.forEach((name, i) => {
      const unit = plant.units && plant.units[i] ? plant.units[i] : '';
      const input = decimalInput({ 'data-x0': String(i), id: `x0-input-${i}` });
      x0Inputs.push(input);
      x0Box.append(field(unit ? `${name} (${unit})` : name, input, 'narrow x0-field'));
    });
    presetSeed.disabled = false;
    presetZero.disabled = false;
    presetSeed.textContent = plantPresets.seed.label;
    presetSeed.title = plantPresets.seed.title;
    presetZero.title = plantPresets.zero.title;
    presetTilt.hidden = !plantPresets.tilt;
    if (plantPresets.tilt) {
      presetTilt.textContent = plantPresets.tilt.label;
      presetTilt.title = plantPresets.tilt.title;
    }
    applyPreset(plantPresets.tilt || plantPresets.seed);
    const sat = plant.limits && typeof plant.limits.saturation_v === 'number' ? plant.limits.saturation_v : null;
    satInput.value = sat === null ? '' : String(sat);
    const measured = plant.states.filter((s) => !s.endsWith('_dot'));
    noiseInput.title = `Gaussian sensor noise std, applied to every measured state (${measured.join(', ')}) in its unit; blank = none`;
  }

  function applyPreset(p) {
    if (!p) return;
    x0Inputs.forEach((input, i) => {
      input.value = String(p.x0[i] ?? 0);
      input.removeAttribute('aria-invalid');
    });
  }
  presetSeed.addEventListener('click', () => applyPreset(plantPresets.seed));
  presetZero.addEventListener('click', () => applyPreset(plantPresets.zero));
  presetTilt.addEventListener('click', () => applyPreset(plantPresets.tilt));

  bus.on('plant-changed', () => buildPlantSettings(chosenPlant()));
  buildPlantSettings(chosenPlant());

  form.addEventListener('input', (e) => {
    if (e.target && e.target.removeAttribute) e.target.removeAttribute('aria-invalid');
  });

  // ---- the spec -----------------------------------------------------------------------------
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

  // params: the design panel's checked parameter overrides (state.paramsReady()).
  function buildSpec(params) {
    const plant = chosenPlant();
    if (!plant) throw new FieldError('plant', 'plant: choose a plant in the design panel first');
    if (!plant.states || x0Inputs.length !== plant.states.length) buildPlantSettings(plant);
    const spec = { plant: plant.id };
    if (params && Object.keys(params).length) spec.params = { ...params };
    // The limits of docs/cli.md, checked here to point at the input before a round trip.
    spec.duration_s = num(durationInput, 'duration_s', { positive: true, max: 3600 });
    spec.dt_s = num(dtInput, 'dt_s', { positive: true, max: 0.1 });
    if (spec.dt_s > spec.duration_s) throw new FieldError('dt_s', `dt_s (${spec.dt_s} s) must not exceed duration_s (${spec.duration_s} s)`);
    spec.x0 = x0Inputs.map((input, i) => num(input, `x0[${i}]`));
    let controller;
    try {
      controller = state.controllerSpec();
    } catch (e) {
      const f = e && e.field ? e.field : 'controller';
      const err = new FieldError(f.startsWith('controller') ? f : `controller.${f}`, e && e.message ? e.message : String(e));
      err.controller = true;
      throw err;
    }
    spec.controller = controller;
    spec.actuator = { saturation_v: num(satInput, 'actuator.saturation_v', { optional: true, min: 0 }) };
    const noise = num(noiseInput, 'sensors.noise_std', { optional: true, min: 0 });
    if (noise !== null) {
      const measured = (plant.states || []).filter((s) => !s.endsWith('_dot'));
      spec.sensors = { noise_std: measured.map(() => noise) };
    }
    if (distType.value !== 'none') {
      spec.disturbances = [{
        type: distType.value,
        t_s: num(distTime, 'disturbances[0].t_s', { min: 0 }),
        magnitude: num(distMag, 'disturbances[0].magnitude'),
      }];
    }
    spec.realtime = realtimeBox.checked;
    const name = nameInput.value.trim();
    if (name) spec.name = name;
    return spec;
  }

  // The run input a spec field names, if any.
  function inputFor(f) {
    if (!f) return [];
    let m = f.match(/^x0\[(\d+)\]/);
    if (m) return x0Inputs[Number(m[1])] ? [x0Inputs[Number(m[1])]] : x0Inputs;
    if (/^x0\b/.test(f)) return x0Inputs;
    if (/^duration_s/.test(f)) return [durationInput];
    if (/^dt_s/.test(f)) return [dtInput];
    if (/^actuator/.test(f)) return [satInput];
    if (/^sensors/.test(f)) return [noiseInput];
    m = f.match(/^disturbances(\[\d+\])?\.?(\w+)?/);
    if (m) {
      if (m[2] === 't_s') return [distTime];
      if (m[2] === 'magnitude') return [distMag];
      return [distType];
    }
    if (/^realtime/.test(f)) return [realtimeBox];
    if (/^name/.test(f)) return [nameInput];
    return [];
  }

  function clearError() {
    errorEl.textContent = '';
    for (const e of section.querySelectorAll('[aria-invalid="true"]')) e.removeAttribute('aria-invalid');
  }

  function showError(e, prefix = '') {
    const f = e && e.field ? e.field : '';
    let msg = e && e.message ? e.message : String(e);
    if (f && !msg.includes(f)) msg = `${f}: ${msg}`;
    if (e && e.controller) msg = `Controller (design panel) — ${msg}`;
    if (e && e.params) msg = `Plant parameters (design panel) — ${msg}`;
    errorEl.textContent = prefix ? `${prefix}${msg}` : msg;
    const inputs = inputFor(f);
    inputs.forEach((i) => i.setAttribute('aria-invalid', 'true'));
    if (inputs[0]) {
      errorEl.dataset.field = f;
      inputs[0].focus();
    } else {
      errorEl.dataset.field = f;
    }
  }

  // ---- status -------------------------------------------------------------------------------
  function setStatus(status, text) {
    statusEl.dataset.status = status;
    statusEl.textContent = text || STATUS_TEXT[status] || status;
  }

  function setRunLabel(id, name) {
    idEl.textContent = id === null || id === undefined ? '' : `run ${id}${name ? ` · ${name}` : ''}`;
    idEl.title = name || '';
  }

  function setDropped(entry) {
    if (!entry || !entry.dropped) {
      droppedEl.hidden = true;
      droppedEl.textContent = '';
      return;
    }
    droppedEl.hidden = false;
    droppedEl.textContent = `${entry.dropped} frame${entry.dropped === 1 ? '' : 's'} skipped`;
    droppedEl.title = `This browser fell behind the stream: ${entry.dropped} frames (${entry.droppedRows} samples) were not sent to it; the run itself and its CSV have every sample.`;
  }

  function setProgress(entry) {
    const d = entry.duration || 0;
    const t = entry.data.lastT();
    progress.value = d > 0 ? Math.min(1, t / d) : 0;
    timeEl.textContent = d > 0 ? `t = ${t.toFixed(2)} / ${fmt(d)} s` : '';
  }

  // The shown run when it is running (opened from the history while it goes, or our own).
  function shownLiveEntry() {
    const s = current && current.mode === 'single' ? current.entries[0] : null;
    return s && !s.finished && s.live ? s : null;
  }

  // What Stop stops: the run started here while it goes, whatever the plots show; else a
  // running run the plots show.
  function stopTarget() {
    return liveActive() ? live : shownLiveEntry();
  }

  function updateButtons() {
    const target = stopTarget();
    stopButton.disabled = !target || target.stopping;
    stopButton.title = target ? `Stop run ${target.id}` : '';
    runButton.disabled = starting || Boolean(target);
    runButton.title = target ? `Run ${target.id} is in progress: stop it first` : '';
  }

  // ---- the live run started from this page --------------------------------------------------
  // Tracked apart from what the plots show, so opening or overlaying stored runs does not
  // abandon it: Stop still stops it, Run waits for it, and while the plots show something
  // else GET /api/runs/{id} every second finds its end (then "run-finished" as when shown).
  let live = null;  // {id, plant, spec, stopping, finished, timer, polling, gen}

  function liveActive() {
    return Boolean(live && !live.finished);
  }

  function liveShown() {
    if (!liveActive() || !current || current.closed || current.mode !== 'single') return false;
    const e = current.entries[0];
    return Boolean(e && e.own && e.id === live.id && !e.finished);
  }

  function syncLive() {
    const active = liveActive();
    const shown = liveShown();
    liveBar.hidden = !active || shown;
    if (active) {
      liveText.textContent = `run ${live.id} is ${live.stopping ? 'stopping' : 'running'} — `;
      liveShow.setAttribute('aria-label', `Show run ${live.id} in the plots`);
    }
    if (active && !shown) startLivePoll();
    else stopLivePoll();
    updateButtons();
  }

  function stopLivePoll() {
    if (!live) return;
    if (live.timer) clearTimeout(live.timer);
    live.timer = null;
    live.polling = false;
    live.gen += 1;
  }

  function startLivePoll() {
    if (!live || live.polling) return;
    const me = live;
    me.polling = true;
    const gen = me.gen;
    const stale = () => me !== live || me.gen !== gen || me.finished;
    const tick = async () => {
      me.timer = null;
      if (stale()) return;
      let run = null;
      let wait = 1000;
      try {
        run = await api.run(me.id);
      } catch (e) {
        if (stale()) return;
        if (e.status === 404) {  // deleted from the history (which stops it first)
          endLive(me.id, null);
          return;
        }
        wait = 5000;  // the server is away: try again, less often
      }
      if (stale()) return;
      if (run && FINAL.has(run.status)) {
        endLive(me.id, run);
        return;
      }
      me.timer = setTimeout(tick, wait);
    };
    me.timer = setTimeout(tick, 1000);
  }

  // The live run is final (run: GET /api/runs/{id}, or null when it is gone).
  function endLive(id, run) {
    if (!live || live.id !== id || live.finished) return;
    stopLivePoll();
    live.finished = true;
    live = null;
    syncLive();
    if (run) bus.emit('run-finished', { id, run });
    bus.emit('runs-changed', {});
  }

  // The live run in the plots again: its stored samples replayed, then followed live.
  function showLive() {
    if (!liveActive() || liveShown()) return;
    clearError();
    const session = newSession('single');
    const entry = newEntry(live.id, live.plant, live.spec, null);
    entry.own = true;
    showSingle(session, entry, { own: true, storedStatus: live.stopping ? 'stopping' : 'running' });
  }

  liveShow.addEventListener('click', () => {
    if (liveActive()) bus.emit('open-run', { id: live.id });  // the history marks the row too
  });

  // ---- sessions: what the plots show now ----------------------------------------------------
  let current = null;
  let starting = false;

  function closeSocket(ws) {
    ws.onmessage = null;
    ws.onclose = null;
    ws.onerror = null;
    if (ws.readyState === WebSocket.CONNECTING) ws.onopen = () => ws.close();
    else if (ws.readyState === WebSocket.OPEN) ws.close();
  }

  function newSession(mode) {
    if (current) {
      current.closed = true;
      current.sockets.forEach(closeSocket);
      current.timers.forEach((t) => clearTimeout(t));
    }
    current = { mode, sockets: [], timers: [], entries: [], closed: false };
    syncLive();  // the live run, if not shown now, is followed by polling
    return current;
  }

  function plantFor(run) {
    const id = run && run.plant;
    const chosen = chosenPlant();
    if (chosen && chosen.id === id && chosen.states) return chosen;
    const known = (state.plants || []).find((p) => p.id === id);
    if (known) return known;
    // Unknown plant: the states are the CSV columns between t and u.
    const cols = (run && run.columns) || [];
    const iu = cols.indexOf('u');
    const states = iu > 1 ? cols.slice(1, iu) : [];
    return { id, states, units: [], balanced_signal: states[1] || states[0] };
  }

  function stream(session, entry, handlers) {
    const ws = new WebSocket(api.streamUrl(entry.id, 'start'));
    session.sockets.push(ws);
    ws.onmessage = (ev) => {
      if (session.closed) return;
      let msg;
      try {
        msg = JSON.parse(ev.data);
      } catch {
        return;
      }
      if (msg.type === 'samples') {
        entry.data.append(msg);
        handlers.samples(entry);
      } else if (msg.type === 'dropped') {
        entry.dropped = typeof msg.total_frames === 'number' ? msg.total_frames : entry.dropped + (msg.frames || 0);
        entry.droppedRows += msg.rows || 0;
        handlers.dropped(entry);
      } else if (msg.type === 'done') {
        entry.doneMsg = msg;
        handlers.done(entry, msg);
      }
    };
    ws.onclose = () => {
      if (session.closed || entry.doneMsg) return;
      handlers.lost(entry);
    };
    ws.onerror = () => {};
  }

  function newEntry(id, plant, spec, run, color = PALETTE[0], groups = null) {
    const g = groups || signalGroups(plant, run && run.columns ? run.columns : null);
    const cols = plottedColumns(g).filter((c) => !run || !run.columns || run.columns.includes(c));
    return {
      id, plant, spec: spec || (run && run.spec) || {}, run: run || null, color,
      label: `#${id}`,
      data: new RunData(cols),
      tb: run && run.metrics && typeof run.metrics.balance_time_s === 'number' ? run.metrics.balance_time_s : null,
      duration: (spec && spec.duration_s) || (run && run.spec && run.spec.duration_s) || 0,
      dropped: 0, droppedRows: 0, doneMsg: null, finished: false, live: false, stopping: false, own: false,
      groups: g,
    };
  }

  function hideLegend() {
    legendEl.hidden = true;
    legendEl.replaceChildren();
  }

  // One run in the plots: started here (own) or opened from the history.
  function showSingle(session, entry, { own, storedStatus }) {
    session.entries = [entry];
    hideLegend();
    setDropped(null);
    const band = entry.run && entry.run.metrics && entry.run.metrics.band > 0 ? entry.run.metrics.band
      : (entry.spec.metrics && entry.spec.metrics.band) || DEFAULT_BAND;
    plots.show({ groups: entry.groups, runs: [entry], xMax: entry.duration, band });
    setProgress(entry);
    setRunLabel(entry.id, (entry.run && entry.run.name) || entry.spec.name);
    entry.live = own || storedStatus === 'running' || storedStatus === 'queued';
    if (entry.run && FINAL.has(entry.run.status)) {
      renderMetrics(metricsPanel, { run: entry.run, metrics: entry.run.metrics, plant: entry.plant, data: entry.data });
      setStatus('loading', 'Loading samples…');
    } else {
      renderEmpty(metricsPanel, 'The metrics appear when the run ends.');
      setStatus(storedStatus || 'running');
    }
    syncLive();
    stream(session, entry, {
      samples: (e) => {
        setProgress(e);
        plots.schedule();
      },
      dropped: (e) => setDropped(e),
      done: (e, msg) => finish(session, e, msg.status, msg.metrics),
      lost: (e) => lost(session, e),
    });
  }

  async function finish(session, entry, status, metrics) {
    if (entry.tb === null && metrics && typeof metrics.balance_time_s === 'number') entry.tb = metrics.balance_time_s;
    if (metrics && metrics.band > 0) plots.band = metrics.band;
    plots.drawNow();
    setProgress(entry);
    if (status === 'completed') progress.value = 1;
    const wasLive = entry.live;
    let run = entry.run;
    if (wasLive || !run || !FINAL.has(run.status)) {
      try {
        run = await api.run(entry.id);
      } catch (e) {
        run = { ...(entry.run || {}), id: entry.id, status, metrics, name: entry.spec.name };
        if (!session.closed) showError(e, `Run ${entry.id} ended, but its record could not be read: `);
      }
    }
    if (session.closed) return;
    // Frames skipped while following live: the stored run has them all, replayed at our pace.
    if (run && typeof run.samples === 'number' && entry.data.n < run.samples) {
      setStatus(statusEl.dataset.status, `Loading the ${run.samples - entry.data.n} skipped samples…`);
      const full = await replayAll(session, entry);
      if (session.closed) return;
      if (full) {
        entry.data = full;
        plots.drawNow();
        setProgress(entry);
        if (entry.dropped) droppedEl.textContent = `${entry.dropped} frames skipped live, reloaded from the store`;
      }
    }
    entry.run = run;
    entry.finished = true;
    entry.live = false;
    renderMetrics(metricsPanel, { run, metrics: run.metrics || metrics, plant: entry.plant, data: entry.data });
    setRunLabel(entry.id, run.name);
    const final = run.status && FINAL.has(run.status) ? run.status : status || 'completed';
    if (final === 'failed' && run.error) errorEl.textContent = `Run ${entry.id} failed: ${run.error}`;
    setStatus(final);
    updateButtons();
    if (entry.own) {
      endLive(entry.id, run);
    } else if (wasLive) {
      bus.emit('run-finished', { id: entry.id, run });
      bus.emit('runs-changed', {});
    }
  }

  // Every stored row of a finished run again (the replay is paced by this client, so
  // nothing is dropped); resolves to the new RunData, or null when the stream fails.
  function replayAll(session, entry) {
    return new Promise((resolve) => {
      const data = new RunData(['t', ...entry.data.names]);
      const ws = new WebSocket(api.streamUrl(entry.id, 'start'));
      session.sockets.push(ws);
      let done = false;
      ws.onmessage = (ev) => {
        let msg;
        try {
          msg = JSON.parse(ev.data);
        } catch {
          return;
        }
        if (msg.type === 'samples') data.append(msg);
        else if (msg.type === 'done') {
          done = true;
          resolve(data);
        }
      };
      ws.onclose = () => {
        if (!done) resolve(null);
      };
      ws.onerror = () => {};
    });
  }

  // The stream closed before "done": wait for the stored run to be final.
  async function lost(session, entry) {
    if (session.closed) return;
    setStatus(statusEl.dataset.status, 'Stream closed: waiting for the run to end…');
    const poll = async () => {
      if (session.closed) return;
      let run = null;
      try {
        run = await api.run(entry.id);
      } catch (e) {
        if (!session.closed) {
          showError(e, `Lost run ${entry.id}: `);
          setStatus('error', 'Stream lost');
          entry.live = false;
          // Our own run: no longer followed here, so watched in the background.
          entry.own = false;
          syncLive();
        }
        return;
      }
      if (session.closed) return;
      if (FINAL.has(run.status)) {
        finish(session, entry, run.status, run.metrics);
      } else {
        session.timers.push(setTimeout(poll, 1000));
      }
    };
    poll();
  }

  // ---- Run / Stop ---------------------------------------------------------------------------
  // The design panel's parameter overrides, checked (state.paramsReady, when it has one).
  async function readyParams() {
    if (typeof state.paramsReady !== 'function') return { ok: true, params: state.params || {} };
    return state.paramsReady();
  }

  form.addEventListener('submit', async (ev) => {
    ev.preventDefault();
    if (runButton.disabled || starting || liveActive()) return;
    clearError();
    starting = true;  // Run stays disabled while the parameters are checked
    updateButtons();
    let spec;
    try {
      const p = await readyParams();
      if (!p || !p.ok) {
        const f = (p && p.field) || 'params';
        const err = new FieldError(f, (p && p.message) || 'not valid');
        err.params = true;
        throw err;
      }
      spec = buildSpec(p.params || {});
    } catch (e) {
      starting = false;
      updateButtons();
      showError(e);
      return;
    }
    setStatus('starting');
    let res;
    try {
      res = await api.startRun(spec);
    } catch (e) {
      starting = false;
      setStatus('error');
      showError(e);
      updateButtons();
      return;
    }
    starting = false;
    const plant = chosenPlant();
    live = { id: res.id, plant, spec, stopping: false, finished: false, timer: null, polling: false, gen: 0 };
    const session = newSession('single');
    const entry = newEntry(res.id, plant, spec, null);
    entry.own = true;
    bus.emit('run-started', { id: res.id, realtime: res.realtime !== undefined ? res.realtime : spec.realtime });
    showSingle(session, entry, { own: true, storedStatus: res.status || 'running' });
  });

  stopButton.addEventListener('click', async () => {
    const target = stopTarget();
    if (!target || target.stopping) return;
    const id = target.id;
    const shown = shownLiveEntry();
    const isShown = () => Boolean(shown && shown === shownLiveEntry() && shown.id === id);
    target.stopping = true;
    if (shown && shown.id === id) shown.stopping = true;
    syncLive();
    if (isShown()) setStatus('stopping');
    try {
      await api.stopRun(id);
    } catch (e) {
      target.stopping = false;
      if (shown && shown.id === id) shown.stopping = false;
      showError(e, `Stop run ${id}: `);
      if (isShown()) setStatus('running');
      syncLive();
    }
    // "done" (status stopped) follows on the stream, or the poll of the live run finds it.
  });

  // ---- stored runs --------------------------------------------------------------------------
  bus.on('open-run', async (d) => {
    const id = d && Number(d.id);
    if (!Number.isFinite(id)) return;
    if (liveActive() && id === live.id) {
      showLive();
      return;
    }
    clearError();
    const session = newSession('single');
    updateButtons();
    setStatus('loading', `Loading run ${id}…`);
    setRunLabel(id, '');
    let run;
    try {
      run = await api.run(id);
    } catch (e) {
      if (session.closed) return;
      showError(e, `Open run ${id}: `);
      setStatus('error', 'Not loaded');
      return;
    }
    if (session.closed) return;
    const entry = newEntry(id, plantFor(run), run.spec, run);
    showSingle(session, entry, { own: false, storedStatus: run.status });
  });

  bus.on('overlay', async (d) => {
    const ids = d && Array.isArray(d.ids) ? [...new Set(d.ids.map(Number).filter(Number.isFinite))] : [];
    if (!ids.length) return;
    clearError();
    const session = newSession('overlay');
    updateButtons();
    setStatus('loading', `Loading ${ids.length} run${ids.length === 1 ? '' : 's'}…`);
    setRunLabel(null);
    setDropped(null);
    progress.value = 0;
    timeEl.textContent = '';
    const got = await Promise.all(ids.map((id) => api.run(id).then((run) => ({ id, run }), (error) => ({ id, error }))));
    if (session.closed) return;
    const bad = got.filter((g) => g.error);
    if (bad.length) errorEl.textContent = `Not overlaid: ${bad.map((g) => `run ${g.id} (${g.error.message})`).join('; ')}`;
    const ok = got.filter((g) => g.run);
    if (!ok.length) {
      setStatus('error', 'Nothing to overlay');
      return;
    }
    const plant = plantFor(ok[0].run);
    const groups = signalGroups(plant, ok[0].run.columns || null);
    const entries = ok.map((g, i) => newEntry(g.id, plantFor(g.run), g.run.spec, g.run, PALETTE[i % PALETTE.length], groups));
    session.entries = entries;
    const xMax = Math.max(...entries.map((e) => e.duration || 0));
    const band = ok[0].run.metrics && ok[0].run.metrics.band > 0 ? ok[0].run.metrics.band : DEFAULT_BAND;
    plots.show({ groups, runs: entries, xMax, band });

    legendEl.replaceChildren(el('span', { class: 'legend-title', text: `Overlay of ${entries.length} runs` }));
    for (const e of entries) {
      const other = e.plant.id !== plant.id ? ` (${e.plant.id}: only the shared signals)` : '';
      legendEl.append(el('span', { class: 'legend-item', 'data-run-id': String(e.id), title: `run ${e.id}: ${e.run.name || 'unnamed'}${other}` },
        el('span', { class: 'swatch', style: `background:${e.color}`, 'aria-hidden': 'true' }),
        el('span', { class: 'legend-id', text: `#${e.id}` }),
        el('span', { class: 'legend-name', text: `${e.run.name || 'unnamed'}${other}` })));
    }
    legendEl.hidden = false;
    const summary = () => renderOverlaySummary(metricsPanel, entries.map((e) => {
      const stored = e.run && FINAL.has(e.run.status);
      return {
        id: e.id, run: e.run, color: e.color, data: e.data,
        metrics: stored ? e.run.metrics || null : (e.doneMsg && e.doneMsg.metrics) || null,
        status: stored ? e.run.status : (e.run && e.run.status) || 'loading',
      };
    }), plantFor);
    summary();
    const totalDuration = entries.reduce((s, e) => s + (e.duration || 0), 0);
    const onProgress = () => {
      const t = entries.reduce((s, e) => s + e.data.lastT(), 0);
      progress.value = totalDuration > 0 ? Math.min(1, t / totalDuration) : 0;
    };
    const settle = async (e, msg) => {
      if (!(e.run && FINAL.has(e.run.status))) {
        try {
          e.run = await api.run(e.id);
        } catch {
          if (msg) e.run = { ...e.run, status: msg.status, metrics: msg.metrics };
        }
      }
      if (session.closed) return;
      // Frames skipped while following live (as finish() does): the stored run has them all.
      if (e.run && FINAL.has(e.run.status) && typeof e.run.samples === 'number' && e.data.n < e.run.samples) {
        setStatus(statusEl.dataset.status, `Loading the ${e.run.samples - e.data.n} skipped samples of run ${e.id}…`);
        const full = await replayAll(session, e);
        if (session.closed) return;
        if (full) {
          e.data = full;
          e.reloaded = true;
        }
      }
      e.finished = true;
      if (e.tb === null && e.run && e.run.metrics && typeof e.run.metrics.balance_time_s === 'number') e.tb = e.run.metrics.balance_time_s;
      plots.drawNow();
      onProgress();
      summary();
      if (entries.every((x) => x.finished)) {
        progress.value = 1;
        const dropped = entries.reduce((s, x) => s + x.dropped, 0);
        setStatus('overlay', `${entries.length} runs overlaid`);
        if (dropped) {
          setDropped({ dropped, droppedRows: entries.reduce((s, x) => s + x.droppedRows, 0) });
          if (entries.every((x) => !x.dropped || x.reloaded)) droppedEl.textContent = `${dropped} frames skipped live, reloaded from the store`;
        }
      }
    };
    for (const e of entries) {
      stream(session, e, {
        samples: () => {
          onProgress();
          plots.schedule();
        },
        dropped: () => setDropped({ dropped: entries.reduce((s, x) => s + x.dropped, 0), droppedRows: entries.reduce((s, x) => s + x.droppedRows, 0) }),
        done: (x, msg) => settle(x, msg),
        lost: (x) => settle(x, null),
      });
    }
  });
}
