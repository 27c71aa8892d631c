// The scope's two time cursors, A and B, on every run plot (web/js/plots.js): placed by a
// click on a plot (the active cursor; after A, B becomes the active one) or from the keyboard
// on a focused plot (a / b pick the cursor, arrows step it by a sample, Shift+arrow by 10,
// Home / End, Delete clears), snapped to a sample time of the first run. The bar's readout
// gives t at A and B, delta-t and 1/delta-t; each plot's readout gives, per shown signal, its
// sample at A and at B (the nearest sample of its own run) and delta-y = B - A.
import { el } from '../dom.js';
import { fmtValue } from './format.js';

export const CURSOR_COLORS = { A: '#00707a', B: '#b0008a' };

// Index of the sample of sorted `t` (length n) nearest to `v`.
export function nearestIndex(t, n, v) {
  if (!n) return -1;
  let lo = 0;
  let hi = n - 1;
  while (hi - lo > 1) {
    const mid = (lo + hi) >> 1;
    if (t[mid] <= v) lo = mid; else hi = mid;
  }
  return Math.abs(t[hi] - v) < Math.abs(t[lo] - v) ? hi : lo;
}

export class Cursors {
  // plots: the RunPlots (its runs, charts and x window).
  constructor(plots) {
    this.plots = plots;
    this.t = { A: null, B: null };
    this.active = 'A';
    const pick = (name) => {
      const b = el('button', { type: 'button', class: 'small scope-cursor-pick', id: `cursor-${name.toLowerCase()}-button`,
        'aria-pressed': name === 'A' ? 'true' : 'false',
        title: `Cursor ${name}: a click on a plot places it (keyboard: focus a plot, press ${name.toLowerCase()}, then the arrows)`,
        text: `Cursor ${name}` });
      b.addEventListener('click', () => {
        this.setActive(name);
        if (this.t[name] === null) this.place(name, this.middle());
      });
      return b;
    };
    this.pickA = pick('A');
    this.pickB = pick('B');
    this.clearButton = el('button', { type: 'button', class: 'small', id: 'cursor-clear', text: 'Clear cursors', title: 'Remove both cursors' });
    this.clearButton.addEventListener('click', () => this.clear());
    // Each value follows its name in the text ("A 1.5 s B 2.63 s Δt 1.13 s 1/Δt 0.885 Hz").
    const out = (id) => el('span', { class: 'cursor-value', id, 'data-value': '' });
    this.outA = out('cursor-a-t');
    this.outB = out('cursor-b-t');
    this.outDt = out('cursor-dt');
    this.outF = out('cursor-f');
    this.readout = el('output', { class: 'cursor-readout', id: 'cursor-readout', 'aria-live': 'polite' },
      el('span', { class: 'cursor-name a', text: 'A ' }), this.outA,
      el('span', { class: 'cursor-name b', text: ' B ' }), this.outB,
      el('span', { class: 'cursor-name', text: ' Δt ' }), this.outDt,
      el('span', { class: 'cursor-name', text: ' 1/Δt ' }), this.outF);
    this.controls = el('div', { class: 'scope-cursors', role: 'group', 'aria-label': 'Cursors' },
      this.pickA, this.pickB, this.clearButton, this.readout);
    this.update();
  }

  setActive(name) {
    this.active = name;
    this.pickA.setAttribute('aria-pressed', String(name === 'A'));
    this.pickB.setAttribute('aria-pressed', String(name === 'B'));
  }

  // The first run's sample times.
  times() {
    const r = this.plots.runs.find((x) => x.data && x.data.n);
    return r ? r.data.column('t') : new Float64Array(0);
  }

  xWindow() {
    const u = this.plots.charts[0] && this.plots.charts[0].u;
    if (u && u.scales.x.min != null) return [u.scales.x.min, u.scales.x.max];
    return [0, this.plots.dataMaxT()];
  }

  middle() {
    const [a, b] = this.xWindow();
    return (a + b) / 2;
  }

  // Places cursor `name` at the sample nearest to time `v`.
  place(name, v) {
    const t = this.times();
    const i = nearestIndex(t, t.length, v);
    if (i < 0) return;
    this.t[name] = t[i];
    this.changed();
  }

  // Moves the active cursor by `k` samples (placing it at the window's start if unset).
  step(k) {
    const t = this.times();
    if (!t.length) return;
    const name = this.active;
    const [a] = this.xWindow();
    const i = this.t[name] === null ? nearestIndex(t, t.length, a) : nearestIndex(t, t.length, this.t[name]) + k;
    this.t[name] = t[Math.max(0, Math.min(t.length - 1, i))];
    this.changed();
  }

  edge(end) {
    const t = this.times();
    if (!t.length) return;
    const [a, b] = this.xWindow();
    let i = nearestIndex(t, t.length, end ? b : a);
    if (end && t[i] > b && i > 0) i -= 1;
    if (!end && t[i] < a && i < t.length - 1) i += 1;
    this.t[this.active] = t[i];
    this.changed();
  }

  clear() {
    this.t = { A: null, B: null };
    this.setActive('A');
    this.changed();
  }

  changed() {
    for (const c of this.plots.charts) c.u.redraw(false, false);
    this.update();
  }

  // A click on a plot (not a drag): the active cursor there; B is next after A.
  attach(chart) {
    const over = chart.u.over;
    let down = null;
    over.addEventListener('mousedown', (e) => { down = { x: e.clientX, y: e.clientY }; });
    over.addEventListener('mouseup', (e) => {
      if (!down || Math.hypot(e.clientX - down.x, e.clientY - down.y) > 3 || e.button !== 0) return;
      down = null;
      const rect = over.getBoundingClientRect();
      const name = this.active;
      this.place(name, chart.u.posToVal(e.clientX - rect.left, 'x'));
      if (name === 'A' && this.t.B === null) this.setActive('B');
    });
  }

  // Keys on a focused plot; true when the key was a cursor key.
  key(e) {
    const k = e.key;
    if (k === 'a' || k === 'A' || k === 'b' || k === 'B') {
      const name = k.toUpperCase();
      this.setActive(name);
      if (this.t[name] === null) this.place(name, this.middle());
      return true;
    }
    if (k === 'ArrowLeft' || k === 'ArrowRight') {
      this.step((k === 'ArrowLeft' ? -1 : 1) * (e.shiftKey ? 10 : 1));
      return true;
    }
    if (k === 'Home' || k === 'End') {
      this.edge(k === 'End');
      return true;
    }
    if (k === 'Delete' || k === 'Escape') {
      this.clear();
      return true;
    }
    return false;
  }

  // The draw hook of every plot: a line per placed cursor, named.
  draw(u) {
    const px = window.uPlot.pxRatio;
    const { left, top, width, height } = u.bbox;
    const ctx = u.ctx;
    ctx.save();
    ctx.font = `700 ${10 * px}px system-ui, sans-serif`;
    ctx.textBaseline = 'bottom';
    for (const name of ['A', 'B']) {
      const v = this.t[name];
      if (v === null) continue;
      const x = u.valToPos(v, 'x', true);
      if (x < left - 1 || x > left + width + 1) continue;
      ctx.strokeStyle = CURSOR_COLORS[name];
      ctx.lineWidth = 1.25 * px;
      ctx.beginPath();
      ctx.moveTo(x, top);
      ctx.lineTo(x, top + height);
      ctx.stroke();
      ctx.fillStyle = 'rgba(255, 255, 255, 0.9)';
      ctx.fillRect(x + 2 * px, top + height - 13 * px, 10 * px, 12 * px);
      ctx.fillStyle = CURSOR_COLORS[name];
      ctx.fillText(name, x + 3 * px, top + height - 2 * px);
    }
    ctx.restore();
  }

  // Both readouts: the bar's times, each plot's values.
  update() {
    const { A, B } = this.t;
    const set = (o, v, unit) => {
      o.dataset.value = v === null || !Number.isFinite(v) ? '' : String(v);
      o.textContent = v === null || !Number.isFinite(v) ? '—' : `${fmtValue(v)}${unit}`;
    };
    set(this.outA, A, ' s');
    set(this.outB, B, ' s');
    const dt = A !== null && B !== null ? B - A : null;
    set(this.outDt, dt, ' s');
    set(this.outF, dt ? 1 / dt : null, ' Hz');
    this.clearButton.disabled = A === null && B === null;
    for (const c of this.plots.charts) this.updateChart(c);
  }

  updateChart(chart) {
    const box = chart.readout;
    if (!box) return;
    const { A, B } = this.t;
    if (A === null && B === null) {
      box.hidden = true;
      box.replaceChildren();
      return;
    }
    box.hidden = false;
    const at = (ref, v) => {
      if (v === null) return null;
      const run = this.plots.runs[ref.run];
      const t = run.data.column('t');
      const i = nearestIndex(t, t.length, v);
      if (i < 0) return null;
      const y = run.data.column(ref.col)[i];
      return { t: t[i], y: Number.isNaN(y) ? null : y * ref.factor };
    };
    const cell = (kind, v, unit) => el('td', { class: 'num', 'data-col': kind, 'data-value': v === null ? '' : String(v),
      text: v === null ? '—' : `${fmtValue(v)}${unit ? ` ${unit}` : ''}` });
    const rows = [];
    chart.refs.forEach((ref, j) => {
      const s = chart.u.series[j + 1];
      if (!s || !s.show) return;
      const a = at(ref, A);
      const b = at(ref, B);
      const ya = a ? a.y : null;
      const yb = b ? b.y : null;
      rows.push(el('tr', { 'data-series': ref.col, 'data-run': String(this.plots.runs[ref.run].id ?? ref.run) },
        el('th', { scope: 'row', text: ref.label }),
        cell('a', ya, ref.unit), cell('b', yb, ref.unit),
        cell('dy', ya !== null && yb !== null ? yb - ya : null, ref.unit)));
    });
    box.replaceChildren(el('table', { class: 'scope-readout-table' },
      el('caption', { text: `${chart.group.title} at the cursors` }),
      el('thead', {}, el('tr', {}, el('th', { scope: 'col', text: 'signal' }), el('th', { scope: 'col', text: 'A' }),
        el('th', { scope: 'col', text: 'B' }), el('th', { scope: 'col', text: 'Δy (B − A)' }))),
      el('tbody', {}, ...rows)));
  }
}
