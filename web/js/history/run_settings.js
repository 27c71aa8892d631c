// The run history's "Settings of run N" box (#run-settings-box): for the run opened (bus
// open-run, from a row's Open or elsewhere) what it was run with, from GET /api/runs/{id}:
// its plant and edited parameters, the controller (method, Q_diag or Q and R, poles, or K
// given), the K it used, the start state x0, duration, dt and the rest of its spec; and
// "Load these settings" (#load-settings-button), which puts the spec back into the design
// and run panels (state.loadDesign, state.loadRunSettings) so that Run repeats it, and says
// in #load-settings-status what it loaded and what the panels have no field for.
import { api } from '../api.js';
import { state, bus, fmt } from '../state.js';
import { el } from '../dom.js';
import { describe } from './format.js';

const list = (v) => `[${v.map((x) => (Array.isArray(x) ? poleText(x) : fmt(x, 6))).join(', ')}]`;
const poleText = ([re, im]) => (im ? `${fmt(re, 6)} ${im < 0 ? '−' : '+'} ${fmt(Math.abs(im), 6)}j` : fmt(re, 6));

// A row of numbers, each cell with its full value in data-value and `attr`="i" (or "i,j").
function numbers(values, attr, names = [], units = []) {
  return el('table', { class: 'matrix spec-numbers' },
    names.length ? el('thead', {}, el('tr', {}, values[0].map((_, j) =>
      el('th', { scope: 'col', text: units[j] ? `${names[j]} (${units[j]})` : names[j] || '' })))) : null,
    el('tbody', {}, values.map((row, i) => el('tr', {}, row.map((v, j) => el('td', {
      title: String(v), text: fmt(v, 6), dataset: { value: String(v), [attr]: values.length > 1 || attr === 'k' ? `${i},${j}` : String(j) },
    }))))));
}

// {k: v, ...} as "k v, k v" (lists as lists), `first` (a key) in front without its name.
const pairs = (o, first = null) => [
  ...(first && o[first] !== undefined ? [String(o[first])] : []),
  ...Object.entries(o).filter(([k]) => k !== first).map(([k, v]) => `${k} ${Array.isArray(v) ? list(v) : v}`),
].join(', ');

// The controller as a student reads it.
function controllerLines(c = {}) {
  const out = [];
  if (c.K) out.push(['Controller', 'K entered directly']);
  else if (c.method === 'place' || (c.method === undefined && c.poles)) out.push(['Controller', `pole placement, poles ${list(c.poles || [])}`]);
  else if (c.method) {
    const how = c.method === 'lqrd' ? `discrete LQR (lqrd) at Ts = ${c.Ts} s` : c.method === 'lqr' ? 'LQR' : c.method;
    out.push(['Controller', how]);
  }
  if (c.Q_diag) out.push(['Q_diag', list(c.Q_diag)]);
  if (c.Q) out.push(['Q', c.Q.map(list).join('; ')]);
  if (c.R !== undefined) out.push(['R', Array.isArray(c.R) ? c.R.map(list).join('; ') : fmt(c.R, 6)]);
  if (c.estimator) out.push(['Estimator', pairs(c.estimator, 'type')]);
  if (c.catch_deg !== undefined) out.push(['Catch range', `${c.catch_deg} deg`]);
  if (c.swing_up) out.push(['Swing-up', Object.keys(c.swing_up).length ? `on, ${pairs(c.swing_up)}` : 'on (defaults)']);
  if (c.excitation) out.push(['Excitation', pairs(c.excitation, 'shape')]);
  for (const k of ['references', 'integral_state', 'K_i', 'K_u', 'input_delay_samples', 'N', 'operating_point'])
    if (c[k] !== undefined) out.push([k, typeof c[k] === 'object' ? JSON.stringify(c[k]) : String(c[k])]);
  return out;
}

export function createRunSettings() {
  const title = el('h3', { class: 'run-settings-title', id: 'run-settings-title' });
  const body = el('div', { class: 'run-settings-body' });
  const load = el('button', { type: 'button', id: 'load-settings-button', class: 'primary', text: 'Load these settings', disabled: true,
    title: 'Put this run\'s plant, parameters, controller, start state and run settings into the design and run panels: Run repeats it' });
  const close = el('button', { type: 'button', class: 'run-settings-close', text: 'Close', 'aria-label': 'close the run settings' });
  const status = el('p', { id: 'load-settings-status', class: 'hint', role: 'status', 'aria-live': 'polite' });
  const box = el('section', { id: 'run-settings-box', class: 'run-settings-box', hidden: true, 'aria-labelledby': 'run-settings-title' },
    el('div', { class: 'row' }, title, el('span', { class: 'spacer' }), close),
    body, el('div', { class: 'row' }, load), status);

  let shownId = null;
  let run = null;   // the stored run shown (GET /api/runs/{id})
  let seq = 0;

  function render(r) {
    const s = r.spec || {};
    const plant = (state.plants || []).find((p) => p.id === s.plant) || {};
    const rows = [['Plant', `${s.plant || r.plant || '?'}${plant.name ? ` (${plant.name})` : ''}`]];
    const edited = Object.entries(s.params || {});
    if (edited.length) rows.push(['Edited parameters', edited.map(([k, v]) => `${k} = ${v}`).join(', ')]);
    rows.push(...controllerLines(s.controller));
    rows.push(['Duration, dt', `${s.duration_s ?? 20} s, ${s.dt_s ?? 0.001} s${s.realtime === false ? ', fast' : ', real time'}`]);
    if (s.actuator && s.actuator.saturation_v !== undefined) rows.push(['Saturation', s.actuator.saturation_v === null ? 'none' : `${s.actuator.saturation_v} V`]);
    if (s.sensors && s.sensors.noise_std) rows.push(['Sensor noise std', list(s.sensors.noise_std)]);
    if (s.disturbances && s.disturbances.length) rows.push(['Disturbances', s.disturbances.map((d) => `${d.type} at ${d.t_s} s, ${d.magnitude}`).join('; ')]);
    if (s.rig) rows.push(['Rig', `${s.rig.driver} ${s.rig.port || ''} ${s.rig.mode || ''}`.trim()]);
    const dl = el('dl', { class: 'spec-list' }, rows.flatMap(([k, v]) => [el('dt', { text: k }), el('dd', { text: v })]));
    const K = Array.isArray(r.K) && r.K.length ? r.K : null;
    const x0 = Array.isArray(s.x0) ? s.x0 : null;
    body.replaceChildren(dl,
      el('div', { class: 'spec-k', id: 'run-settings-k' }, el('span', { class: 'label-inline', text: 'K used (u = −K x)' }),
        K ? numbers(K, 'k', plant.states || []) : el('span', { class: 'hint', text: ' not stored' })),
      el('div', { class: 'spec-x0', id: 'run-settings-x0' }, el('span', { class: 'label-inline', text: 'Start state x0' }),
        x0 ? numbers([x0], 'x0', plant.states || [], plant.units || []) : el('span', { class: 'hint', text: s.rig ? ' where the rig was' : ' the plant\'s default' })));
  }

  async function show(id) {
    const mine = ++seq;
    shownId = id;
    run = null;
    box.hidden = false;
    box.dataset.runId = String(id);
    delete box.dataset.loaded;
    title.textContent = `Settings of run ${id}`;
    status.textContent = 'loading…';
    load.disabled = true;
    let r;
    try {
      r = await api.run(id);
    } catch (e) {
      if (mine !== seq) return;
      status.textContent = `Could not read run ${id}: ${describe(e)}`;
      body.replaceChildren();
      return;
    }
    if (mine !== seq) return;
    run = r;
    title.textContent = `Settings of run ${id}${r.name ? ` “${r.name}”` : ''}`;
    render(r);
    const importedOnly = !r.spec || !r.spec.plant || r.source === 'imported';
    load.disabled = importedOnly;
    status.textContent = importedOnly ? 'An imported run has no settings to load.' : '';
  }

  async function loadIntoPanels() {
    if (!run || !run.spec) return;
    const id = run.id;
    load.disabled = true;
    status.textContent = `loading run ${id}'s settings into the panels…`;
    try {
      const skipped = [...await state.loadDesign(run.spec), ...state.loadRunSettings(run.spec)];
      if (shownId !== id) return;
      status.textContent = `Run ${id}'s settings are in the design and run panels: Run repeats it` +
        (skipped.length ? `. Not loaded (the panels have no field for them): ${skipped.join('; ')}.` : '.');
      box.dataset.loaded = skipped.length ? 'partial' : 'all';
    } catch (e) {
      status.textContent = `Could not load run ${id}'s settings: ${describe(e)}`;
      box.dataset.loaded = 'failed';
    } finally {
      if (shownId === id) load.disabled = false;
    }
  }

  load.addEventListener('click', () => loadIntoPanels());
  close.addEventListener('click', () => {
    seq++;
    shownId = null;
    run = null;
    box.hidden = true;
  });
  bus.on('open-run', (d) => {
    const id = d && Number(d.id);
    if (Number.isFinite(id) && id !== shownId) show(id);
  });

  return { box, show, shownId: () => shownId };
}
