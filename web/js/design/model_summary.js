// The design panel's Model section: the linearization at the upright operating point
// (ẋ = A x + B u), the open-loop poles and controllability, from the plant detail
// (GET /api/plants/{id} or POST .../model).
import { fmt } from '../state.js';
import { formatPole, poleFull, isUnstable } from '../splane.js';
import { el as h } from '../dom.js';
import { panelSection, inputName } from './fields.js';

// The operating point the panel designs for.
export const OP = 'upright';

// The plant's linearization at OP, or null.
export const linearizationOf = (plant) => plant?.linearization?.[OP] || null;

function matrixTable(table, M, rowNames, colNames, caption) {
  table.replaceChildren(
    h('caption', { class: 'sr-only', text: caption }),
    h('thead', {}, h('tr', {}, rowNames ? h('td', {}) : null, colNames.map((c) => h('th', { scope: 'col', text: c })))),
    h('tbody', {}, M.map((row, i) => h('tr', {},
      rowNames ? h('th', { scope: 'row', text: rowNames[i] }) : null,
      row.map((v) => h('td', { title: String(v), dataset: { value: String(v) }, text: fmt(v, 4) }))))));
}

// A list of poles, one <li> each with data-re / data-im; unstable ones marked.
export function poleItems(list, poles, discrete) {
  list.replaceChildren(...poles.map((p) => {
    const unstable = isUnstable(p, discrete);
    return h('li', {
      class: unstable ? 'unstable' : '', title: poleFull(p) + (unstable ? ' (unstable)' : ''),
      dataset: { re: String(p[0]), im: String(p[1]) },
    }, formatPole(p, 4), discrete && p[1] ? h('span', { class: 'mag', text: ` |z| ${fmt(Math.hypot(p[0], p[1]), 4)}` }) : null);
  }));
}

export function createModelSummary() {
  const status = h('span', { class: 'hint', id: 'model-status', 'aria-live': 'polite' });
  const matrixA = h('table', { id: 'matrix-A', class: 'matrix' });
  const matrixB = h('table', { id: 'matrix-B', class: 'matrix' });
  const openPoles = h('ul', { id: 'open-loop-poles', class: 'pole-list' });
  const controllable = h('p', { id: 'controllable' });
  const box = h('div', { id: 'model-summary' },
    h('p', { class: 'hint' }, 'Linearization at the ', h('strong', { text: OP }), ' operating point: ẋ = A x + B u. ', status),
    h('div', { class: 'matrices' },
      h('figure', { class: 'matrix-fig' }, h('figcaption', { text: 'A' }), matrixA),
      h('figure', { class: 'matrix-fig' }, h('figcaption', { text: 'B' }), matrixB)),
    h('div', { class: 'poles-line' }, h('span', { class: 'label-inline', text: 'Open-loop poles' }), openPoles),
    controllable);
  const section = panelSection('Model', 'dp-model', box);

  function render(plant) {
    const lin = linearizationOf(plant);
    if (!lin) {
      matrixA.replaceChildren();
      matrixB.replaceChildren();
      openPoles.replaceChildren();
      controllable.textContent = `no ${OP} operating point`;
      return;
    }
    matrixTable(matrixA, lin.A, plant.states, plant.states, `A, ${OP}: rows and columns ${plant.states.join(', ')}`);
    matrixTable(matrixB, lin.B, null, plant.inputs.map((_, i) => inputName(plant, i)), `B, ${OP}: rows ${plant.states.join(', ')}; columns the inputs`);
    poleItems(openPoles, lin.open_loop_poles, false);
    const rank = lin.ctrb_rank;
    controllable.textContent = lin.controllable ? `controllable (rank ${rank})` : `not controllable (rank ${rank})`;
    controllable.className = lin.controllable ? 'pass' : 'fail';
  }

  return {
    section,
    render,
    // The status beside the heading ("loading …", "updating…", ...).
    setStatus: (text) => { status.textContent = text; },
    // The matrices shown are for earlier parameters than the table holds.
    setOutdated: (on) => box.classList.toggle('outdated', on),
  };
}
