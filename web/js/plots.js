// Live plots of a run (web/js/run.js): the samples of one or more runs as they stream in,
// one uPlot chart per signal group. RunData (run/run_data.js) keeps every received row;
// RunPlots draws at most every DRAW_MS in an animation frame, the balance band and the t_b
// markers included (a run's t_b marker only on the plot of its own balanced signal). The
// scope on top (scope/*): y zoom and pan, autoscale, zero-aligned twin y-axes
// (scope/y_ranges.js), cursors A and B with their readouts (scope/cursors.js), a checkbox
// per signal, PNG and SVG export (scope/export_plot.js) and angles in rad or deg
// (scope/angle_units.js).

import { RunData, DRAW_CAP } from './run/run_data.js';
import { autoRanges, viewStep } from './scope/y_ranges.js';
import { exportPng, exportSvg } from './scope/export_plot.js';
import { angleUnit, onAngleUnit, angleUnitControl, displayUnit, displayFactor } from './scope/angle_units.js';
import { Cursors, CURSOR_COLORS } from './scope/cursors.js';
import { fmtTick } from './scope/format.js';

export { RunData, DRAW_CAP };

const uPlot = window.uPlot;

const DRAW_MS = 50;              // redraw at most this often

// Colours with at least 4.5:1 on white: per signal for one run, per run for an overlay.
export const PALETTE = ['#0b57d0', '#b3261e', '#116329', '#7b2cbf', '#a0522d', '#00707a', '#b0008a', '#4a5360'];
const DASHES = [[], [7, 4], [2, 3], [10, 3, 2, 3]];

function el(tag, cls, text) {
  const e = document.createElement(tag);
  e.className = cls;
  e.textContent = text;
  return e;
}

// The plotted groups of a run: the balanced signal alone, the other positions, the
// velocities, the inputs. roles: run/layout.js rolesOf() (columns by role, with units).
// With `estimates`, each state's estimate (role "estimate", named "<state>_hat") is drawn
// dashed beside it. `data-signal` of a group is its first column.
export function signalGroups(plant, roles, { estimates = false } = {}) {
  const states = roles.states.map((c) => c.name);
  const unitOf = new Map([...roles.states, ...roles.inputs, ...roles.estimates].map((c) => [c.name, c.unit]));
  const balanced = plant && states.includes(plant.balanced_signal) ? plant.balanced_signal : states[0];
  const groups = [];
  // One colour per coordinate (a position and its velocity share it): the balanced one blue,
  // the others red, green, ...; the inputs purple.
  const others = states.filter((s) => !s.endsWith('_dot') && s !== balanced);
  const inputs = roles.inputs.map((c) => c.name);
  const colorOf = (c) => {
    const k = inputs.indexOf(c);
    if (k >= 0) return k === 0 ? '#7b2cbf' : PALETTE[(PALETTE.length - 1 - k) % PALETTE.length];
    const base = c.replace(/_dot$/, '');
    if (base === balanced) return PALETTE[0];
    const j = others.indexOf(base);
    return PALETTE[1 + (j >= 0 ? j : 0) % (PALETTE.length - 1)];
  };
  const estimateOf = new Map(estimates ? roles.estimates.filter((c) => states.includes(c.name.replace(/_hat$/, '')))
    .map((c) => [c.name.replace(/_hat$/, ''), c.name]) : []);
  const col = (name) => ({ name, unit: unitOf.get(name) || '', color: colorOf(name) });
  // A state's column, then its estimate's (dashed, same colour and axis).
  const withEstimate = (name) => (estimateOf.has(name)
    ? [col(name), { name: estimateOf.get(name), unit: unitOf.get(name) || '', color: colorOf(name), estimate: true }]
    : [col(name)]);
  if (balanced) groups.push({ signal: balanced, title: `${balanced} — balanced signal`, cols: withEstimate(balanced), balanced: true });
  const positions = states.filter((s) => !s.endsWith('_dot') && s !== balanced);
  if (positions.length) groups.push({ signal: positions[0], title: positions.length > 1 ? 'Positions' : positions[0], axisName: 'position', cols: positions.flatMap(withEstimate) });
  const velocities = states.filter((s) => s.endsWith('_dot'));
  if (velocities.length) groups.push({ signal: velocities[0], title: 'Velocities', axisName: 'velocity', cols: velocities.flatMap(withEstimate) });
  if (inputs.length) groups.push({ signal: inputs[0], title: inputs.length > 1 ? 'Inputs' : `Input ${inputs[0]}`, axisName: 'input', cols: inputs.map(col) });
  return groups;
}

// The states a run has no values for (a hardware run's state columns are all NaN: a real rig
// does not know its states), each to be drawn from its estimate ("<state>_hat", role
// "estimate") when the run has one: Map state -> estimate column.
export function estimateFallback(groups, data) {
  const out = new Map();
  for (const g of groups) {
    for (const c of g.cols) {
      if (c.estimate || out.has(c.name)) continue;
      const est = `${c.name}_hat`;
      if (data.index.has(est) && data.noValues(c.name)) out.set(c.name, est);
    }
  }
  return out;
}

export function plottedColumns(groups) {
  const out = ['t'];
  for (const g of groups) for (const c of g.cols) if (!out.includes(c.name)) out.push(c.name);
  return out;
}

const AXIS = {
  stroke: '#1b1f24',
  grid: { stroke: '#e3e7ec', width: 1 },
  ticks: { stroke: '#c9d0d8', width: 1, size: 4 },
  font: '11px system-ui, -apple-system, "Segoe UI", Roboto, sans-serif',
  labelFont: '600 11px system-ui, -apple-system, "Segoe UI", Roboto, sans-serif',
};

// The charts in #plots. show() builds them for a set of runs: [{key, label, color, data,
// tb, fallback, plant}] (one run: colours per signal; several: one colour per run, dashes per
// signal). A run's `fallback` (estimateFallback()) draws those states from their estimates,
// solid, the legend and the title saying so. A run's t_b marker is drawn only on the plot of
// its plant's balanced signal, and only when that run has a series there.
const YZOOM = 2;       // one zoom step of the y buttons and keys
const PAN = 0.1;       // one pan step: a tenth of the view

export class RunPlots {
  constructor(container) {
    this.el = container;
    this.charts = [];      // {group, u, el, refs: [{run, col, factor, unit, label}], keys, yView}
    this.runs = [];
    this.band = 0.05;
    this.xMax = null;
    this.zoom = null;
    this.pending = false;
    this.lastDraw = 0;
    this.syncing = false;
    this.cursors = new Cursors(this);
    this.bar = document.createElement('div');
    this.bar.className = 'scope-bar';
    this.bar.id = 'scope-bar';
    this.bar.setAttribute('role', 'group');
    this.bar.setAttribute('aria-label', 'Scope: cursors and angle unit');
    const hint = el('span', 'hint scope-hint',
      'Click a plot: cursor A, then B. On a focused plot: wheel zooms y (Shift+wheel or Shift+drag pans), a / b pick a cursor, arrows step it, + / − zoom, PageUp / PageDown pan, 0 autoscales.');
    this.bar.append(angleUnitControl(), this.cursors.controls, hint);
    if (container.parentNode) container.before(this.bar);
    onAngleUnit(() => this.rebuild());
    this.resizer = new ResizeObserver(() => this.resize());
    this.resizer.observe(this.el);
  }

  clear(message = '') {
    for (const c of this.charts) c.u.destroy();
    this.charts = [];
    this.runs = [];
    this.zoom = null;
    this.el.replaceChildren();
    this.el.classList.toggle('empty', true);
    if (message) {
      const p = document.createElement('p');
      p.className = 'plots-placeholder';
      p.textContent = message;
      this.el.append(p);
    }
    this.cursors.update();
  }

  // Draws the same runs again (the angle unit changed): cursors, time zoom and the hidden
  // signals stay; the y views are autoscaled in the new unit.
  rebuild() {
    if (!this.last) return;
    this.show(this.last);
  }

  // groups: signalGroups(); runs: [{key, label, color, data: RunData, tb: null}]
  show(args) {
    const { groups, runs, xMax, band } = args;
    const sameRuns = this.last && this.last.runs.length === runs.length && this.last.runs.every((r, i) => r.id === runs[i].id);
    const keep = sameRuns ? { zoom: this.zoom, hidden: this.hiddenKeys() } : null;
    this.last = args;
    this.clear();
    if (keep) this.zoom = keep.zoom;
    else this.cursors.t = { A: null, B: null };
    const hidden = keep ? keep.hidden : new Set();
    this.el.classList.toggle('empty', false);
    this.groups = groups;
    this.runs = runs;
    this.xMax = xMax || null;
    this.band = band > 0 ? band : 0.05;
    const overlay = runs.length > 1;
    this.overlay = overlay;
    const pref = angleUnit();
    const width = this.cellWidth();
    groups.forEach((group) => {
      const cell = document.createElement('figure');
      cell.className = 'plot';
      cell.dataset.signal = group.signal;
      cell.dataset.signals = group.cols.map((c) => c.name).join(' ');
      cell.dataset.points = '0';
      cell.setAttribute('role', 'group');
      const shownUnit = (c) => displayUnit(c.unit, pref);
      const units = [...new Set(group.cols.map(shownUnit))];
      const head = document.createElement('div');
      head.className = 'plot-head';
      const cap = document.createElement('figcaption');
      cap.className = 'plot-title';
      cap.textContent = group.title;
      if (overlay && group.cols.length > 1) {
        const key = group.cols.map((c, ci) => `${c.name} ${['solid', 'dashed', 'dotted', 'dash-dot'][ci % 4]}`).join(', ');
        cap.append(el('span', 'plot-key', ` — ${key}`));
      }
      cell.setAttribute('aria-label', `${group.title}: ${group.cols.map((c) => `${c.name}${c.unit ? ` (${shownUnit(c)})` : ''}`).join(', ')} against t (s)`);
      head.append(cap);
      cell.append(head);
      this.el.append(cell);

      const series = [{ label: 't (s)', value: (u, v) => (v == null ? '—' : v.toFixed(3)) }];
      const refs = [];
      const meta = [];
      const fromEstimates = new Set();  // the states of this group drawn from their estimates
      runs.forEach((run, ri) => {
        const fb = run.fallback instanceof Map ? run.fallback : new Map();
        const substitutes = new Map([...fb].map(([st, est]) => [est, st]));
        group.cols.forEach((c, ci) => {
          let col = c.name;
          let label = overlay ? `${run.label}${group.cols.length > 1 ? ` ${c.name}` : ''}` : c.name;
          let estimate = Boolean(c.estimate);
          if (!c.estimate && fb.has(c.name)) {
            fromEstimates.add(c.name);
            // One run: its estimate has a series of its own, drawn solid in this one's place.
            if (!overlay && group.cols.some((d) => d.estimate && d.name === fb.get(c.name))) return;
            col = fb.get(c.name);
            label = `${label} (estimate)`;
            estimate = false;
          } else if (c.estimate && substitutes.has(c.name)) {
            label = `${c.name} (estimate: ${substitutes.get(c.name)} not measured)`;
            estimate = false;
          }
          if (!run.data.index.has(col)) return;
          const color = overlay ? run.color : c.color;
          const dash = overlay ? DASHES[ci % DASHES.length] : DASHES[estimate ? 1 : 0];
          const unit = shownUnit(c);
          series.push({
            label,
            scale: unit || '_',
            stroke: color,
            width: estimate ? 1 : 1.25,
            dash,
            spanGaps: overlay,
            points: { show: false },
            show: !hidden.has(`${ri}:${col}`),
            value: (u, v) => (v == null ? '—' : fmtTick(v)),
          });
          refs.push({ run: ri, col, factor: displayFactor(c.unit, pref), unit, label });
          meta.push({ label, color, dash, width: estimate ? 1 : 1.25 });
        });
      });
      cell.dataset.series = refs.map((r) => r.col).join(' ');
      if (fromEstimates.size) {
        cell.dataset.fallback = [...fromEstimates].join(' ');
        const why = `${[...fromEstimates].join(', ')}: no values in this run (a rig does not measure its states), drawn from the estimates`;
        cap.append(el('span', 'plot-key', ' — from the estimates'));
        cap.title = why;
        cell.setAttribute('aria-label', `${cell.getAttribute('aria-label')}; ${why}`);
      }
      const keys = units.map((unit) => unit || '_');
      // The balance band is in the balanced signal's unit, shown as that unit is.
      const balancedCol = group.balanced ? group.cols.find((c) => c.name === group.signal) : null;
      const bandFactor = balancedCol ? displayFactor(balancedCol.unit, pref) : 1;
      const chart = { group, u: null, el: cell, refs, keys, yView: null, meta, bandFactor, auto: null };
      const scales = { x: { time: false, range: (u, min, max) => this.xRange(min, max) } };
      const axes = [{ ...AXIS, label: 't (s)', labelSize: 16, size: 30, values: (u, vals) => vals.map(fmtTick) }];
      const axisMeta = [];
      units.forEach((unit, k) => {
        const key = unit || '_';
        scales[key] = {
          auto: true,
          range: (u) => this.yRange(chart, u, key),
        };
        const names = group.cols.filter((c) => shownUnit(c) === unit && !c.estimate).map((c) => c.name);
        const label = `${names.length > 1 ? (group.axisName || names[0]) : names[0]}${unit ? ` (${unit})` : ''}`;
        axisMeta.push({ scale: key, label, side: k === 0 ? 'left' : 'right' });
        axes.push({
          ...AXIS,
          scale: key,
          side: k === 0 ? 3 : 1,
          grid: k === 0 ? AXIS.grid : { show: false },
          label,
          labelSize: 16,
          size: 52,
          values: (u, vals) => vals.map(fmtTick),
        });
      });
      chart.axes = axisMeta;
      const opts = {
        width,
        height: 168,
        series,
        scales,
        axes,
        // An overlay has #overlay-legend (colour per run) and the dash key in the title.
        legend: { show: !overlay, live: true },
        cursor: {
          sync: { key: 'fulcrum-run-plots' },
          drag: { x: true, y: false, setScale: false },
          points: { size: 5 },
        },
        hooks: {
          drawClear: group.balanced ? [(u) => this.drawBand(u, chart)] : [],
          draw: [(u) => this.drawMarkers(u, chart), (u) => this.cursors.draw(u)],
          setSelect: [(u) => this.onSelect(u)],
          setSeries: [() => this.seriesChanged(chart)],
        },
      };
      const data = [new Float64Array(0), ...refs.map(() => new Float64Array(0))];
      const u = new uPlot(opts, data, cell);
      chart.u = u;
      u.over.addEventListener('dblclick', () => this.setZoom(null));
      this.scopeControls(chart, head);
      chart.readout = el('div', 'scope-readout', '');
      chart.readout.hidden = true;
      cell.append(chart.readout);
      this.charts.push(chart);
    });
    this.drawNow();
    this.cursors.update();
  }

  // `run:column` of every hidden series.
  hiddenKeys() {
    const out = new Set();
    for (const c of this.charts) c.refs.forEach((r, j) => { if (c.u.series[j + 1] && !c.u.series[j + 1].show) out.add(`${r.run}:${r.col}`); });
    return out;
  }

  // The toolbar of a plot (y zoom, pan, autoscale, PNG, SVG), its signal checkboxes, and the
  // wheel and keys over its plotting area.
  scopeControls(chart, head) {
    const { u, group } = chart;
    const name = group.title;
    const button = (action, text, label, fn) => {
      const b = el('button', 'small scope-button', text);
      b.type = 'button';
      b.dataset.scope = action;
      b.setAttribute('aria-label', `${label}: ${name}`);
      b.title = label;
      b.addEventListener('click', fn);
      return b;
    };
    const tools = el('div', 'plot-tools', '');
    tools.setAttribute('role', 'group');
    tools.setAttribute('aria-label', `Scope controls of ${name}`);
    tools.append(
      button('zoom-in', '+', 'Zoom in y', () => this.yStep(chart, { factor: YZOOM })),
      button('zoom-out', '−', 'Zoom out y', () => this.yStep(chart, { factor: 1 / YZOOM })),
      button('pan-up', '↑', 'Pan up (show higher values)', () => this.yStep(chart, { shift: PAN })),
      button('pan-down', '↓', 'Pan down (show lower values)', () => this.yStep(chart, { shift: -PAN })),
      button('autoscale', 'Auto', 'Auto scale y', () => this.autoscale(chart)),
      button('png', 'PNG', 'Export as PNG', () => this.exportPng(chart)),
      button('svg', 'SVG', 'Export as SVG', () => this.exportSvg(chart)));
    head.append(tools);

    const toggles = el('div', 'plot-signals', '');
    toggles.setAttribute('role', 'group');
    toggles.setAttribute('aria-label', `Signals shown in ${name}`);
    chart.toggles = chart.refs.map((ref, j) => {
      const box = document.createElement('input');
      box.type = 'checkbox';
      box.checked = u.series[j + 1].show;
      box.dataset.toggle = ref.col;
      box.dataset.run = String(this.runs[ref.run].id ?? ref.run);
      box.addEventListener('change', () => u.setSeries(j + 1, { show: box.checked }));
      const lab = el('label', 'plot-signal', '');
      const sw = el('span', 'swatch', '');
      sw.style.background = chart.meta[j].color;
      sw.setAttribute('aria-hidden', 'true');
      lab.append(box, sw, document.createTextNode(ref.label));
      lab.title = `Show or hide ${ref.label}`;
      toggles.append(lab);
      return box;
    });
    head.after(toggles);

    const over = u.over;
    over.tabIndex = 0;
    over.setAttribute('role', 'application');
    over.setAttribute('aria-label', `${name} plot: a or b picks a cursor, arrows move it, plus and minus zoom y, page up and page down pan, 0 autoscales`);
    // The wheel zooms y over a focused plot (a click or Tab focuses it) or with Ctrl held;
    // over one not focused it scrolls the panel as anywhere else.
    over.addEventListener('wheel', (e) => {
      if (document.activeElement !== over && !e.ctrlKey) return;
      e.preventDefault();
      const rect = over.getBoundingClientRect();
      const at = 1 - (e.clientY - rect.top) / rect.height;
      if (e.shiftKey) this.yStep(chart, { shift: (e.deltaY < 0 ? 1 : -1) * PAN });
      else this.yStep(chart, { factor: e.deltaY < 0 ? 1.25 : 1 / 1.25, at });
    }, { passive: false });
    over.addEventListener('keydown', (e) => {
      let done = true;
      if (e.key === '+' || e.key === '=') this.yStep(chart, { factor: YZOOM });
      else if (e.key === '-' || e.key === '_') this.yStep(chart, { factor: 1 / YZOOM });
      else if (e.key === 'PageUp' || e.key === 'ArrowUp') this.yStep(chart, { shift: PAN });
      else if (e.key === 'PageDown' || e.key === 'ArrowDown') this.yStep(chart, { shift: -PAN });
      else if (e.key === '0') this.autoscale(chart);
      else done = this.cursors.key(e);
      if (done) e.preventDefault();
    });
    // Shift+drag pans y: the value under the pointer follows it (uPlot's time selection and
    // the cursor click do not see this drag).
    chart.el.addEventListener('mousedown', (e) => {
      if (!e.shiftKey || e.button !== 0 || !over.contains(e.target)) return;
      e.stopPropagation();
      e.preventDefault();
      over.focus();
      const start = this.yRanges(chart);
      const y0 = e.clientY;
      const h = over.getBoundingClientRect().height || 1;
      const move = (m) => {
        const f = (m.clientY - y0) / h;
        chart.yView = new Map([...start].map(([k, [min, max]]) => [k, [min + f * (max - min), max + f * (max - min)]]));
        for (const [k, [min, max]] of chart.yView) u.setScale(k, { min, max });
      };
      const up = () => {
        window.removeEventListener('mousemove', move, true);
        window.removeEventListener('mouseup', up, true);
      };
      window.addEventListener('mousemove', move, true);
      window.addEventListener('mouseup', up, true);
    }, true);
    this.cursors.attach(chart);
  }

  seriesChanged(chart) {
    chart.refs.forEach((r, j) => {
      const box = chart.toggles && chart.toggles[j];
      if (box) box.checked = chart.u.series[j + 1].show;
    });
    chart.el.dataset.hidden = chart.refs.filter((r, j) => !chart.u.series[j + 1].show).map((r) => r.col).join(' ');
    this.cursors.updateChart(chart);
  }

  // The plot's y ranges now: Map key -> [min, max].
  yRanges(chart) {
    return new Map(chart.keys.map((k) => [k, [chart.u.scales[k].min, chart.u.scales[k].max]]));
  }

  yStep(chart, step) {
    chart.yView = viewStep(this.yRanges(chart), step);
    for (const [k, [min, max]] of chart.yView) chart.u.setScale(k, { min, max });
  }

  autoscale(chart) {
    chart.yView = null;
    const x = chart.u.scales.x;
    chart.u.setScale('x', { min: x.min, max: x.max });
  }

  fileName(chart, ext) {
    const ids = this.runs.map((r) => r.id).filter((id) => id !== undefined && id !== null);
    return `fulcrum-run-${ids.join('-') || 'plot'}-${chart.group.signal}.${ext}`;
  }

  exportPng(chart) {
    return exportPng(chart.u, this.fileName(chart, 'png'));
  }

  svgMeta(chart) {
    const band = chart.group.balanced ? { scale: chart.keys[0], b: this.band * chart.bandFactor } : null;
    return {
      title: chart.group.title,
      fmt: fmtTick,
      series: chart.meta,
      axes: chart.axes,
      band,
      marks: this.marksOf(chart).map((m) => ({ t: m.tb, color: m.color, text: `t_b = ${m.tb.toFixed(3)} s` })),
      cursors: ['A', 'B'].filter((n) => this.cursors.t[n] !== null).map((n) => ({ name: n, t: this.cursors.t[n], color: CURSOR_COLORS[n] })),
    };
  }

  exportSvg(chart) {
    return exportSvg(chart.u, this.svgMeta(chart), this.fileName(chart, 'svg'));
  }

  xRange(min, max) {
    if (this.zoom) return [this.zoom.min, this.zoom.max];
    const hi = Math.max(this.xMax || 0, Number.isFinite(max) ? max : 0) || 1;
    return [0, hi];
  }

  // A y scale's range: the plot's y view when zoomed or panned, else autoscaled from its
  // shown series (all the plot's axes at once: their zeros aligned).
  yRange(chart, u, key) {
    if (chart.yView && chart.yView.has(key)) return chart.yView.get(key);
    const band = chart.group.balanced ? this.band * chart.bandFactor : 0;
    const ranges = autoRanges(u, chart.keys, band);
    return ranges.get(key) || [-1, 1];
  }

  onSelect(u) {
    const w = u.select.width;
    if (w < 4) return;
    const min = u.posToVal(u.select.left, 'x');
    const max = u.posToVal(u.select.left + w, 'x');
    u.setSelect({ left: 0, top: 0, width: 0, height: 0 }, false);
    if (max > min) this.setZoom({ min, max });
  }

  setZoom(z) {
    this.zoom = z;
    for (const c of this.charts) {
      const [min, max] = this.xRange(0, this.dataMaxT());
      c.u.setScale('x', { min, max });
    }
    this.cursors.update();
  }

  dataMaxT() {
    return Math.max(0, ...this.runs.map((r) => r.data.lastT()));
  }

  drawBand(u, chart) {
    const b = this.band * chart.bandFactor;
    const key = chart.keys[0];
    if (!key || !u.scales[key] || u.scales[key].min == null) return;
    const ctx = u.ctx;
    const { left, top, width, height } = u.bbox;
    const y0 = Math.max(top, Math.min(top + height, u.valToPos(b, key, true)));
    const y1 = Math.max(top, Math.min(top + height, u.valToPos(-b, key, true)));
    ctx.save();
    ctx.fillStyle = 'rgba(17, 99, 41, 0.10)';
    ctx.fillRect(left, y0, width, y1 - y0);
    ctx.strokeStyle = 'rgba(17, 99, 41, 0.55)';
    ctx.lineWidth = uPlot.pxRatio;
    ctx.setLineDash([4 * uPlot.pxRatio, 3 * uPlot.pxRatio]);
    ctx.beginPath();
    ctx.moveTo(left, y0); ctx.lineTo(left + width, y0);
    ctx.moveTo(left, y1); ctx.lineTo(left + width, y1);
    ctx.stroke();
    ctx.setLineDash([]);
    ctx.fillStyle = '#116329';
    ctx.font = `${10 * uPlot.pxRatio}px system-ui, sans-serif`;
    ctx.textAlign = 'right';
    ctx.textBaseline = 'bottom';
    ctx.fillText(`band ±${fmtTick(b)}`, left + width - 4 * uPlot.pxRatio, y0 - 2 * uPlot.pxRatio);
    ctx.restore();
  }

  // The t_b markers a plot carries: a run's own, on the plot of its plant's balanced signal
  // (or the estimate drawn in its place), when that run has a series there.
  marksOf(chart) {
    return this.runs.map((r, ri) => {
      const balanced = (r.plant && r.plant.balanced_signal) || chart.group.signal;
      const own = chart.group.signal === balanced
        && chart.refs.some((ref) => ref.run === ri && (ref.col === balanced || ref.col === `${balanced}_hat`));
      return own && Number.isFinite(r.tb) ? { id: r.id, tb: r.tb, color: this.overlay ? r.color : '#1b1f24', label: r.label } : null;
    }).filter(Boolean);
  }

  drawMarkers(u, chart) {
    const marks = this.marksOf(chart);
    const ids = marks.map((m) => String(m.id)).join(' ');
    if (chart.el.dataset.tbRuns !== ids) chart.el.dataset.tbRuns = ids;
    if (!marks.length) return;
    const ctx = u.ctx;
    const px = uPlot.pxRatio;
    const { left, top, width, height } = u.bbox;
    ctx.save();
    ctx.font = `600 ${10.5 * px}px system-ui, sans-serif`;
    ctx.textAlign = 'left';
    ctx.textBaseline = 'top';
    marks.forEach((m, i) => {
      const x = u.valToPos(m.tb, 'x', true);
      if (x < left - 1 || x > left + width + 1) return;
      ctx.strokeStyle = m.color;
      ctx.lineWidth = 1.5 * px;
      ctx.setLineDash([5 * px, 3 * px]);
      ctx.beginPath();
      ctx.moveTo(x, top);
      ctx.lineTo(x, top + height);
      ctx.stroke();
      ctx.setLineDash([]);
      const text = `t_b = ${m.tb.toFixed(3)} s`;
      const tw = ctx.measureText(text).width;
      const right = x + 4 * px + tw + 6 * px <= left + width;
      const tx = right ? x + 4 * px : x - 4 * px - tw - 6 * px;
      const ty = top + 4 * px + i * 15 * px;
      ctx.fillStyle = 'rgba(255, 255, 255, 0.9)';
      ctx.fillRect(tx, ty, tw + 6 * px, 13 * px);
      ctx.fillStyle = m.color;
      ctx.fillText(text, tx + 3 * px, ty + 1.5 * px);
    });
    ctx.restore();
  }

  // Asks for a redraw: in an animation frame, at most every DRAW_MS.
  schedule() {
    if (this.pending) return;
    this.pending = true;
    const wait = Math.max(0, DRAW_MS - (performance.now() - this.lastDraw));
    setTimeout(() => requestAnimationFrame(() => {
      if (!this.pending) return;
      this.drawNow();
    }), wait);
  }

  // Draws now (after "done": the final picture before the status says so).
  drawNow() {
    this.pending = false;
    this.lastDraw = performance.now();
    if (!this.charts.length) return;
    const shown = this.runs.map((r) => r.data.display());
    const scaled = (arr, f) => {
      if (f === 1) return arr;
      const out = new Float64Array(arr.length);
      for (let i = 0; i < arr.length; i += 1) out[i] = arr[i] * f;
      return out;
    };
    for (const chart of this.charts) {
      let data;
      if (this.runs.length === 1) {
        const d = shown[0];
        data = [d.t, ...chart.refs.map((ref) => scaled(d.cols[ref.col], ref.factor))];
      } else {
        // One table per run, joined on t (runs of other lengths or steps leave gaps).
        const tables = [];
        const order = [];
        this.runs.forEach((run, ri) => {
          const refs = chart.refs.filter((ref) => ref.run === ri);
          if (!refs.length) return;
          const d = shown[ri];
          tables.push([Array.from(d.t), ...refs.map((ref) => Array.from(scaled(d.cols[ref.col], ref.factor)))]);
          order.push(...refs);
        });
        data = tables.length ? uPlot.join(tables) : [[], ...chart.refs.map(() => [])];
      }
      chart.u.setData(data, true);
      const points = this.runs.reduce((s, r, ri) => s + (chart.refs.some((ref) => ref.run === ri) ? r.data.n : 0), 0);
      chart.el.dataset.points = String(points);
    }
    if (this.cursors.t.A !== null || this.cursors.t.B !== null) this.cursors.update();
  }

  cellWidth() {
    const w = this.el.clientWidth || 860;
    const cols = w >= 640 ? 2 : 1;
    return Math.max(240, Math.floor((w - (cols - 1) * 10) / cols) - 2);
  }

  resize() {
    if (!this.charts.length) return;
    const width = this.cellWidth();
    for (const c of this.charts) {
      if (Math.abs(c.u.width - width) > 1) c.u.setSize({ width, height: c.u.height });
    }
  }
}
