// One identification as it runs and when it ends: the cost per iteration (a log-scale line
// that falls as the search goes, from /ws/identify/{id}), then the estimates with their
// standard errors (a parameter at a bound says so instead), the warnings, the fit per run and
// output (MSE, FitPercent with MATLAB's normalization), the correlations, and the overlay of
// measured against simulated outputs. "Use these parameters" sends the estimates to the
// design panel's table (bus apply-params).
import { api } from '../api.js';
import { bus, fmt } from '../state.js';
import { el as h } from '../dom.js';
import { PALETTE } from '../plots.js';

const uPlot = window.uPlot;
const SVG = 'http://www.w3.org/2000/svg';

function svg(tag, attrs) {
  const e = document.createElementNS(SVG, tag);
  for (const [k, v] of Object.entries(attrs)) e.setAttribute(k, String(v));
  return e;
}

export function createJobView() {
  const status = h('div', { id: 'identify-status', class: 'hint', role: 'status', 'aria-live': 'polite' });
  const cost = svg('svg', { id: 'identify-cost', viewBox: '0 0 300 90', role: 'img', 'aria-label': 'Cost per iteration, log scale', 'data-points': 0 });
  const results = h('div', { id: 'identify-results' });
  const overlay = h('div', { id: 'identify-overlay', class: 'id-overlay' });
  const apply = h('button', { type: 'button', id: 'identify-apply', text: 'Use these parameters', hidden: true });
  const applyNote = h('span', { id: 'identify-apply-note', class: 'hint', 'aria-live': 'polite' });
  // The estimates as a spec fragment ({"plant", "params"}) for fulcrum design / simulate.
  const download = h('a', { id: 'identify-download', class: 'button-link', hidden: true, text: 'Download as params JSON' });
  const box = h('div', { class: 'id-section id-view' }, status,
    h('figure', { class: 'id-cost' }, h('figcaption', { text: 'Cost (1/2 SSR) per iteration' }), cost),
    results, h('div', { class: 'row' }, apply, download, applyNote), overlay);

  let costs = [];
  let socket = null;
  let charts = [];
  let shown = null;  // the identification shown: {id, plant, params}

  function drawCost() {
    cost.replaceChildren();
    cost.setAttribute('data-points', costs.length);
    const pos = costs.filter((c) => c > 0);
    if (pos.length < 1) return;
    const lo = Math.log10(Math.min(...pos)), hi = Math.log10(Math.max(...pos));
    const span = hi - lo || 1;
    const n = Math.max(1, costs.length - 1);
    const pts = costs.map((c, i) => `${(10 + (i / n) * 280).toFixed(1)},${(80 - ((Math.log10(Math.max(c, 1e-300)) - lo) / span) * 70).toFixed(1)}`);
    cost.append(svg('polyline', { points: pts.join(' '), fill: 'none', stroke: PALETTE[0], 'stroke-width': 1.5 }));
    const label = svg('text', { x: 290, y: 12, 'text-anchor': 'end', 'font-size': 10 });
    label.textContent = `${costs.length - 1} iterations, cost ${fmt(costs[0])} → ${fmt(costs[costs.length - 1])}`;
    cost.append(label);
  }

  function clearCharts() {
    for (const c of charts) c.destroy();
    charts = [];
    overlay.replaceChildren();
  }

  function reset(message) {
    if (socket) socket.close();
    socket = null;
    costs = [];
    drawCost();
    clearCharts();
    results.replaceChildren();
    apply.hidden = true;
    download.hidden = true;
    applyNote.textContent = '';
    status.textContent = message || '';
    status.dataset.status = '';
  }

  function table(caption, head, rows, attrs = {}) {
    return h('table', { class: 'id-table', ...attrs }, h('caption', { text: caption }),
      h('thead', {}, h('tr', {}, ...head.map((t) => h('th', { scope: 'col', text: t })))), h('tbody', {}, ...rows));
  }

  function renderResult(j) {
    results.replaceChildren();
    clearCharts();
    const r = j.result || {};
    const params = r.parameters || {};
    const names = Object.keys(params);
    if (names.length) {
      results.append(table('Estimates (standard errors from the covariance scaled by SSR / (N - p))',
        ['Parameter', 'Estimate', 'Std. error', 'Initial', 'Unit'],
        names.map((n) => {
          const p = params[n];
          const se = p.at_bound ? `at its ${p.at_bound === 'min' ? 'lower' : 'upper'} bound` : (p.std_error === null ? '—' : `± ${fmt(p.std_error)} (${fmt(100 * p.relative_std_error, 2)} %)`);
          return h('tr', { dataset: { param: n } }, h('th', { scope: 'row' }, h('code', { text: n }), p.tied ? ` (= ${p.tied.join(', ')})` : ''),
            h('td', { dataset: { value: p.value }, text: fmt(p.value, 5) }), h('td', { class: p.at_bound ? 'warn' : '', text: se }),
            h('td', { text: fmt(p.initial) }), h('td', { text: p.unit }));
        }), { id: 'identify-estimates' }));
      const c = r.correlation;
      if (c && c.names.length > 1) {
        results.append(table('Correlation of the estimates', ['', ...c.names],
          c.matrix.map((row, i) => h('tr', {}, h('th', { scope: 'row', text: c.names[i] }),
            ...row.map((v) => h('td', { class: v !== null && i !== row.indexOf(v) && Math.abs(v) > 0.95 ? 'warn' : '', text: v === null ? '—' : v.toFixed(3) })))),
          { id: 'identify-correlation' }));
      }
    }
    const warnings = r.warnings || [];
    if (warnings.length) results.append(h('ul', { id: 'identify-warnings', class: 'warnings' }, ...warnings.map((w) => h('li', { text: w }))));
    const fitRows = [];
    for (const kind of ['estimation', 'validation']) {
      for (const [i, f] of ((r.fit && r.fit[kind]) || []).entries()) {
        for (const [out, o] of Object.entries(f.outputs)) {
          fitRows.push(h('tr', { dataset: { fit: `${kind}:${i}:${out}` } }, h('td', { text: `${kind}: ${f.data}` }), h('td', { text: out }),
            h('td', { dataset: { value: o.mse }, text: `${fmt(o.mse)} ${o.unit}²` }), h('td', { dataset: { value: o.fit_percent }, text: o.fit_percent === null ? '—' : `${o.fit_percent.toFixed(2)} %` })));
        }
      }
    }
    if (fitRows.length) results.append(table('Fit: MSE (seed 000) and FitPercent = 100 (1 − ‖y − ŷ‖ / ‖y − mean(y)‖), MATLAB\'s compare', ['Run', 'Output', 'MSE', 'FitPercent'], fitRows, { id: 'identify-fit' }));
    // The overlay: the first estimation run, and the first validation run if any.
    for (const kind of ['estimation', 'validation']) {
      const f = r.fit && r.fit[kind] && r.fit[kind][0];
      if (!f || !f.series) continue;
      for (const out of Object.keys(f.outputs)) {
        const s = f.series[out];
        const cell = h('figure', { class: 'plot', dataset: { overlay: `${kind}:${out}`, points: f.series.t.length } },
          h('figcaption', { class: 'plot-title', text: `${out}, ${kind} (${f.data}): measured and simulated` }));
        overlay.append(cell);
        const width = Math.max(260, overlay.clientWidth / 2 - 12);
        charts.push(new uPlot({
          width, height: 150, legend: { show: true }, scales: { x: { time: false } },
          series: [{ label: 't (s)' }, { label: 'measured', stroke: PALETTE[0], width: 1.2 }, { label: 'simulated', stroke: PALETTE[1], width: 1.2, dash: [6, 3] }],
          axes: [{ label: 't (s)' }, { label: f.outputs[out].unit }],
        }, [f.series.t, s.measured, s.simulated], cell));
      }
    }
    shown = { id: j.id, plant: j.plant, params: r.params || null, estimated: names };
    apply.hidden = !(j.status === 'completed' && names.length && r.params);
    download.hidden = apply.hidden;
    if (!apply.hidden) {
      const estimated = {};
      for (const n of names) estimated[n] = r.params[n];
      for (const p of Object.values(params)) for (const t of p.tied || []) estimated[t] = r.params[t];
      const text = JSON.stringify({ plant: j.plant, params: estimated }, null, 2);
      download.href = `data:application/json;charset=utf-8,${encodeURIComponent(text)}`;
      download.download = `${j.plant}-identification-${j.id}.json`;
    }
  }

  async function finish(id) {
    const j = await api.identification(id);
    status.dataset.status = j.status;
    const r = j.result || {};
    status.textContent = j.status === 'completed'
      ? `identification ${id} completed: ${r.iterations ?? 0} iterations${r.converged === false ? ' (stopped before converging)' : ''}`
      : j.status === 'cancelled' ? `identification ${id} cancelled after ${r.iterations ?? 0} iterations: the estimate so far`
        : `identification ${id} ${j.status}: ${j.error || ''}`;
    if (Array.isArray(r.cost) && r.cost.length) {
      costs = r.cost.slice();
      drawCost();
    }
    renderResult(j);
    return j;
  }

  // Follows identification `id` to its end; resolves with its row.
  function follow(id) {
    reset(`identification ${id} running…`);
    status.dataset.status = 'running';
    return new Promise((resolve) => {
      const ws = new WebSocket(api.identifyStreamUrl(id));
      socket = ws;
      let ended = false;
      const end = async () => {
        if (ended) return;
        ended = true;
        resolve(await finish(id));
      };
      ws.onmessage = (ev) => {
        const m = JSON.parse(ev.data);
        if (m.type === 'iteration') {
          costs[m.iteration] = m.cost;
          drawCost();
          status.textContent = `identification ${id}: iteration ${m.iteration}, cost ${fmt(m.cost)}`;
        } else if (m.type === 'done') {
          end();
        }
      };
      // A stream that breaks before its end: the stored row says how it ended.
      ws.onclose = () => { if (socket === ws) end(); };
    });
  }

  apply.addEventListener('click', () => {
    if (!shown || !shown.params) return;
    const values = {};
    for (const n of shown.estimated) values[n] = shown.params[n];
    // Tied parameters take the same value: they are in params too.
    for (const [n, v] of Object.entries(shown.params)) if (!(n in values)) values[n] = v;
    bus.emit('apply-params', { plant: shown.plant, params: values });
    applyNote.textContent = `the estimates of identification ${shown.id} are in the parameter table: design and run with them`;
  });

  return { box, reset, follow, finish };
}
