// The design panel's Plant section: the rig selector (GET /api/plants), its schematic and a
// one-line summary, and the switch to another plant (GET /api/plants/{id}).
//
// A switch commits only once the server answers: until then the previous plant (its
// parameters, model and editor) stays in use; on failure the selector returns to it and
// #plant-error says why. A late answer for a plant no longer chosen is dropped.
import { api } from '../api.js';
import { state } from '../state.js';
import { schematicSVG } from '../schematics.js';
import { el as h } from '../dom.js';
import { panelSection, guard } from './fields.js';

// deps: onSwitch() (a switch starts: design answers under way are outdated),
// onCommit(detail) (the new plant is in: rebuild the panel), setStatus(text) (the model
// section's status line), reportUnexpected(e).
export function createPlantPicker({ onSwitch, onCommit, setStatus, reportUnexpected }) {
  const select = h('select', { id: 'plant-select' },
    state.plants.map((p) => h('option', { value: p.id, text: p.name })));
  const info = h('figcaption', { class: 'hint', id: 'plant-info' });
  const schematicBox = h('figure', { class: 'schematic-box' }, info);
  const error = h('div', { id: 'plant-error', class: 'error', role: 'alert' });
  const section = panelSection('Plant', 'dp-plant',
    h('div', { class: 'row' }, h('label', { for: 'plant-select', text: 'Rig' }), select),
    error,
    schematicBox);

  let plantId = null;  // the committed plant
  let seq = 0;         // bumps on every switch: late answers for an old plant are dropped
  let pending = null;  // the promise of the running (or last) load

  async function doLoad(id) {
    const mine = ++seq;
    onSwitch();
    select.value = id;
    error.textContent = '';
    setStatus(`loading ${id}…`);
    let detail;
    try {
      detail = await api.plant(id);
    } catch (e) {
      if (mine !== seq) return;
      setStatus('');
      if (plantId !== null) select.value = plantId;
      const name = state.plants.find((p) => p.id === id)?.name || id;
      error.textContent = `Could not load ${name}: ${e.message}` +
        (plantId !== null ? ` (still showing ${state.plant?.name || plantId})` : '');
      return;
    }
    if (mine !== seq) return;
    // Commit: from here on the panel is the new plant's.
    plantId = id;
    select.value = id;
    setStatus('');
    showPlant(detail);
    onCommit(detail);
  }

  function showPlant(detail) {
    const svg = schematicSVG(detail.schematic, detail.name, { states: detail.states, inputs: detail.inputs });
    schematicBox.querySelector('svg')?.remove();
    schematicBox.prepend(svg);
    info.textContent = `${detail.name}. States: ${detail.states.map((s, i) => `${s} (${detail.units[i]})`).join(', ')}; input ${detail.inputs.join(', ')}` +
      (detail.limits?.saturation_v ? `, ±${detail.limits.saturation_v} V.` : '.');
  }

  select.addEventListener('change', guard(reportUnexpected, () => load(select.value)));

  // Switches to plant `id`; resolves when the switch is committed or given up.
  function load(id) {
    pending = doLoad(id).catch(reportUnexpected);
    return pending;
  }

  return {
    section,
    select,
    load,
    id: () => plantId,
    pending: () => pending,
    showError: (text) => { error.textContent = text; },
  };
}
