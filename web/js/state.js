// What the panels share: the chosen plant, its edited parameters, the last design, and a bus
// of events between panels. Each panel owns its DOM; they talk only through this module.
//
// Events (bus.emit(name, detail) / bus.on(name, fn)):
//   plant-changed   {plant}            GET /api/plants/{id} (or .../model) answer, params edited
//   design-changed  {request, response} a successful POST /api/design
//   design-cleared  {}                  inputs changed since the last design, or it failed
//   run-started     {id, realtime}
//   run-finished    {id, run}           GET /api/runs/{id} once the run is final
//   runs-changed    {}                  a run was added, renamed or deleted: history reloads
//   open-run        {id}                show a stored run in the plots and metrics
//   overlay         {ids}               draw these stored runs on the same axes
//   apply-params    {plant, params}     identified parameters into the design panel's table
import { significant } from './numbers.js';

const target = new EventTarget();

export const bus = {
  emit(name, detail = {}) {
    target.dispatchEvent(new CustomEvent(name, { detail }));
  },
  on(name, fn) {
    const h = (e) => fn(e.detail);
    target.addEventListener(name, h);
    return () => target.removeEventListener(name, h);
  },
};

export const state = {
  plants: [],          // GET /api/plants
  plant: null,         // the chosen plant's detail (states, parameters, linearization, ...)
  params: {},          // parameter overrides by name, SI units
  design: null,        // {request, response} of the last successful design, or null
  // Set by the design panel: the "controller" object of a run spec for the current editor
  // contents ({method, Q_diag, R, ...} or {K}), plus estimator / swing_up; throws an Error
  // naming the field when the editor holds something invalid.
  controllerSpec: () => {
    throw new Error('no controller yet');
  },
  // Set by the design panel; await it before starting a run. It waits for a pending plant
  // load and flushes the debounced model update, then resolves to {ok: true, params} (the
  // overrides the parameter table holds and the server accepted, a copy to put in the run
  // spec) or {ok: false, field: 'params.<name>', message} (the message shown inline).
  paramsReady: async () => ({ ok: true, params: {} }),
  // Set by the Run panel: {x0 (SI, null on a rig), saturation_v (V or null)} of its form, for
  // the design panel's Analysis; throws an Error naming the field when an input is invalid.
  runStart: () => ({ x0: null, saturation_v: null }),
  // "Load this run's settings" (the history): a stored run's spec back into the panels, as if
  // typed, so that Run repeats it. Set by the design panel (plant, params, controller; it
  // switches the plant first) and by the Run panel (duration, dt, x0, saturation, noise,
  // disturbance, excitation, realtime); each resolves to the spec fields it could not take.
  loadDesign: async () => ['the design panel is not ready'],
  loadRunSettings: () => ['the Run panel is not ready'],
};

// Formats a number for display: 4 significant digits, SI; full precision stays in data-value.
export function fmt(v, digits = 4) {
  if (v === null || v === undefined || Number.isNaN(v)) return '—';
  if (typeof v !== 'number' || !Number.isFinite(v)) return String(v);
  return significant(v, digits, digits - 1, 1e5);
}
