// The run panel's initial-state presets: one button per entry of the plant's `presets`
// (GET /api/plants: [{id, label, title, x0, default?}]), with id `x0-preset-<id>`. A new
// plant's x0 starts at the preset marked `default`, else at the first one.
import { el } from '../dom.js';

const safeId = (id) => String(id).replace(/[^A-Za-z0-9_-]/g, '_');

// apply(x0): puts a preset's state into the x0 inputs.
export function createX0Presets({ apply }) {
  const group = el('div', { class: 'x0-presets', role: 'group', 'aria-label': 'Initial state presets' });
  let presets = [];

  // The presets of `plant` (n states); resolves to the one a new plant starts at, or null.
  function build(plant) {
    const n = plant && Array.isArray(plant.states) ? plant.states.length : 0;
    presets = (plant && Array.isArray(plant.presets) ? plant.presets : [])
      .filter((p) => p && p.id !== undefined && Array.isArray(p.x0) && p.x0.length === n);
    group.replaceChildren(...presets.map((p) => {
      const b = el('button', { type: 'button', id: `x0-preset-${safeId(p.id)}`, class: 'small', title: p.title || null,
        text: p.label || String(p.id), dataset: { preset: String(p.id) } });
      b.addEventListener('click', () => apply(p.x0));
      return b;
    }));
    if (!presets.length && n) group.append(el('span', { class: 'hint', text: 'no presets' }));
    return presets.find((p) => p.default === true) || presets[0] || null;
  }

  return { group, build };
}
