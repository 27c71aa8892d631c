// The design panel's Result section: the gain K (one [data-k="i,j"] cell per entry, full
// precision in data-value), the closed-loop poles, what the design was, a stale mark once
// the editor changed, and the pole map (s-plane, or z-plane for a discrete design).
import { state, fmt } from '../state.js';
import { drawPolePlot, zOf, isUnstable } from '../splane.js';
import { el as h } from '../dom.js';
import { panelSection, inputName } from './fields.js';
import { poleItems, linearizationOf } from './model_summary.js';
import { dtOrDefault } from './controller_editor.js';
import { createCopySnippets } from './copy_snippets.js';

// deps: current() (the last result {request, response, discrete, Ts, fresh}, or null),
// isDiscrete() (the editor is set to a discrete design).
export function createResultView({ current, isDiscrete }) {
  const empty = h('p', { class: 'hint', id: 'result-empty', text: 'No design yet: set the controller and press Design (or Enter in a field).' });
  const stale = h('p', { class: 'stale-hint', id: 'design-stale', hidden: true, role: 'status' });
  const kResult = h('table', { id: 'k-result', class: 'matrix k-table' });
  const closedPoles = h('ul', { id: 'closed-loop-poles', class: 'pole-list' });
  const meta = h('p', { class: 'hint', id: 'design-meta' });
  // The model of a K entered directly (no server answer): the plant's linearization.
  const snippets = createCopySnippets({
    current,
    fallback: () => {
      const lin = linearizationOf(state.plant);
      return lin && { A: lin.A, B: lin.B, states: state.plant.states, plant: state.plant.id };
    },
  });
  const result = h('div', { id: 'design-result', hidden: true },
    stale,
    h('div', { class: 'result-k' }, h('span', { class: 'label-inline', text: 'Gain K (u = −K x)' }), kResult),
    h('div', { class: 'poles-line' }, h('span', { class: 'label-inline', text: 'Closed-loop poles' }), closedPoles),
    meta,
    snippets.el);
  const plot = document.createElementNS('http://www.w3.org/2000/svg', 'svg');
  plot.id = 'pole-plot';
  plot.classList.add('pole-plot');
  const whole = h('input', { type: 'checkbox', id: 'zplane-whole' });
  const wholeRow = h('div', { class: 'row', hidden: true }, whole, h('label', { for: 'zplane-whole', text: 'Show the whole unit circle' }));
  const section = panelSection('Result', 'dp-result', empty, result,
    h('div', { class: 'plot-head' }, h('span', { class: 'label-inline', text: 'Pole map' })), plot, wholeRow);

  function redrawPoles() {
    const lin = linearizationOf(state.plant);
    const discrete = isDiscrete();
    const last = current();
    let closed = null, isStale = false, Ts = null, dtBad = false;
    if (last && last.discrete === discrete) {
      closed = last.response.closed_loop_poles;
      isStale = !last.fresh;
      if (discrete) Ts = last.Ts;
    }
    if (discrete && Ts === null) ({ Ts, dtBad } = dtOrDefault());
    let open = lin ? lin.open_loop_poles : [];
    if (discrete) open = open.map((p) => zOf(p, Ts));
    drawPolePlot(plot, {
      open, closed, stale: isStale, discrete, whole: whole.checked,
      note: discrete ? `open loop as z = e^(s·Ts), Ts = ${Ts} s${dtBad ? ' (the Run panel’s dt is not valid)' : ''}` : '',
    });
    wholeRow.hidden = !discrete;
  }
  whole.addEventListener('change', redrawPoles);

  // Shows the current result, fresh.
  function show() {
    const { request, response, discrete, Ts } = current();
    const K = response.K;
    const plant = state.plant;
    kResult.replaceChildren(
      h('caption', { class: 'sr-only', text: 'Gain K: one row per input, one column per state' }),
      h('thead', {}, h('tr', {}, h('td', {}), plant.states.map((s) => h('th', { scope: 'col', text: s })))),
      h('tbody', {}, K.map((row, i) => h('tr', {},
        h('th', { scope: 'row', text: inputName(plant, i), title: `input ${i}, ${plant.inputs[i] || ''}` }),
        row.map((v, j) => h('td', { title: String(v), dataset: { k: `${i},${j}`, value: String(v) }, text: fmt(v, 6) }))))));
    poleItems(closedPoles, response.closed_loop_poles, discrete);
    const bits = [];
    if (response.method === 'K') bits.push('K entered directly; poles eig(A − BK) computed in the browser');
    else bits.push(`method ${response.method}`);
    if (discrete) bits.push(`Ts = ${Ts} s (z-plane)`);
    if (typeof response.riccati_residual === 'number') bits.push(`Riccati residual ${fmt(response.riccati_residual, 2)}`);
    if (typeof response.max_pole_error_rel === 'number') bits.push(`pole error ${fmt(response.max_pole_error_rel, 2)} (rel.)`);
    const edited = Object.keys(request.params || {}).length;
    if (edited) bits.push(`${edited} edited parameter(s)`);
    const unstable = response.closed_loop_poles.some((p) => isUnstable(p, discrete));
    meta.replaceChildren(bits.join(' · '), unstable ? h('strong', { class: 'fail', text: ' · closed loop unstable' }) : '');
    stale.hidden = true;
    result.classList.remove('stale');
    result.hidden = false;
    empty.hidden = true;
    snippets.enable(true);
    redrawPoles();
  }

  // The result shown no longer matches the editor.
  function markStale(reason) {
    stale.textContent = reason;
    stale.hidden = false;
    result.classList.add('stale');
    snippets.enable(false);
    redrawPoles();
  }

  // No result.
  function clear() {
    result.hidden = true;
    empty.hidden = false;
    result.classList.remove('stale');
    stale.hidden = true;
    snippets.enable(false);
    redrawPoles();
  }

  return { section, show, markStale, clear, redrawPoles };
}
