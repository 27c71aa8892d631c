// Which column of a run is what. The server describes a run's columns in its `layout`
// (GET /api/runs/{id}, and the WebSocket "samples" frames):
//   [{name: "t", unit: "s", role: "time"}, {name, unit, role: "state"}, ...,
//    {name: "u", unit: "V", role: "input"}, {role: "estimate"}, {role: "measurement"}, {role: "mode"}]
// The run panel picks states, inputs and estimates by role from it, never by position.
import { state } from '../state.js';

// {time, states, inputs, estimates, measurements, modes}: arrays of {name, unit}.
function fromLayout(layout) {
  const out = { time: null, states: [], inputs: [], estimates: [], measurements: [], modes: [] };
  const key = { state: 'states', input: 'inputs', estimate: 'estimates', measurement: 'measurements', mode: 'modes' };
  for (const c of layout) {
    if (!c || typeof c.name !== 'string') continue;
    const col = { name: c.name, unit: typeof c.unit === 'string' ? c.unit : '' };
    if (c.role === 'time') out.time = col;
    else if (key[c.role]) out[key[c.role]].push(col);
  }
  return out;
}

// The roles of a run's columns: from its layout; for a run without one, the plant's states
// and inputs (u, or u_0, u_1, ...) among its columns (or all of them when the columns are not
// known yet, as for a run started here).
export function rolesOf(run, plant) {
  if (run && Array.isArray(run.layout) && run.layout.length) return fromLayout(run.layout);
  const cols = run && Array.isArray(run.columns) ? run.columns : null;
  const has = (c) => !cols || cols.includes(c);
  const states = plant && Array.isArray(plant.states) ? plant.states : [];
  const units = plant && Array.isArray(plant.units) ? plant.units : [];
  const inputUnits = plant && Array.isArray(plant.inputs) && plant.inputs.length ? plant.inputs : ['V'];
  const inputNames = inputUnits.length > 1 ? inputUnits.map((_, i) => `u_${i}`) : ['u'];
  return {
    time: { name: 't', unit: 's' },
    states: states.map((name, i) => ({ name, unit: units[i] || '' })).filter((c) => has(c.name)),
    inputs: inputNames.map((name, i) => ({ name, unit: inputUnits[i] || '' })).filter((c) => has(c.name)),
    estimates: [],
    measurements: [],
    modes: [],
  };
}

// The chosen plant with what the run panel needs (states, units, limits, balanced signal,
// presets), completed from GET /api/plants when the design panel's object lacks some.
export function chosenPlant() {
  const p = state.plant;
  if (!p || !p.id) return null;
  const listed = (state.plants || []).find((q) => q.id === p.id) || {};
  const merged = { ...listed, ...p };
  for (const k of ['states', 'units', 'limits', 'balanced_signal', 'inputs', 'presets'])
    merged[k] = p[k] || listed[k];
  return merged;
}

// The plant of a stored run: the chosen one, one the server lists, or, for a plant it no
// longer knows, one made of the run's layout.
export function plantFor(run) {
  const id = run && run.plant;
  const chosen = chosenPlant();
  if (chosen && chosen.id === id && chosen.states) return chosen;
  const known = (state.plants || []).find((p) => p.id === id);
  if (known) return known;
  const roles = rolesOf(run, null);
  const states = roles.states.map((c) => c.name);
  return {
    id, name: id, states, units: roles.states.map((c) => c.unit), inputs: roles.inputs.map((c) => c.unit),
    balanced_signal: states[0],
  };
}
