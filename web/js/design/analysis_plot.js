// Small SVG charts for the Analysis section (web/js/design/analysis_view.js): lines over a
// linear or logarithmic x axis, horizontal reference lines (a saturation, 0 dB, -180 deg),
// vertical markers (t_b, a crossover) and points (poles). No DOM outside the <svg> it fills.
import { fmt } from '../state.js';

const SVG_NS = 'http://www.w3.org/2000/svg';
const W = 320, H = 150, PAD = { l: 46, r: 8, t: 16, b: 26 };

function node(tag, attrs = {}, text) {
  const e = document.createElementNS(SVG_NS, tag);
  for (const [k, v] of Object.entries(attrs)) if (v !== undefined && v !== null) e.setAttribute(k, String(v));
  if (text !== undefined) e.textContent = text;
  return e;
}

// "Nice" tick values covering [lo, hi].
function ticks(lo, hi, count = 4) {
  const span = hi - lo;
  if (!(span > 0)) return [lo];
  const raw = span / count;
  const mag = 10 ** Math.floor(Math.log10(raw));
  const step = [1, 2, 5, 10].map((s) => s * mag).find((s) => span / s <= count + 0.5) || 10 * mag;
  const out = [];
  for (let v = Math.ceil(lo / step) * step; v <= hi + step * 1e-9; v += step) out.push(Math.abs(v) < step * 1e-9 ? 0 : v);
  return out;
}

// Fills `svg` with a chart. spec: {title, xLabel, yLabel, logX, series: [{x, y, cls, label}],
// hLines: [{y, cls, label}], vLines: [{x, cls, label}], points: [{x, y, cls, label, data}],
// equalAspect, circle (the unit circle), xRange / yRange: [lo, hi] (else the data's)}. Returns {toX, toY} for callers
// that add marks of their own.
export function drawChart(svg, spec) {
  svg.replaceChildren();
  svg.setAttribute('viewBox', `0 0 ${W} ${H}`);
  svg.setAttribute('role', 'img');
  svg.classList.add('analysis-plot');
  const fx = spec.logX ? (v) => Math.log10(v) : (v) => v;
  const xs = [], ys = [];
  for (const s of spec.series || [])
    s.x.forEach((x, i) => {
      const y = s.y[i];
      if (Number.isFinite(x) && Number.isFinite(y) && (!spec.logX || x > 0)) { xs.push(fx(x)); ys.push(y); }
    });
  for (const p of spec.points || []) if (Number.isFinite(p.x) && Number.isFinite(p.y)) { xs.push(fx(p.x)); ys.push(p.y); }
  for (const l of spec.hLines || []) if (Number.isFinite(l.y) && l.include !== false) ys.push(l.y);
  if (spec.circle) { xs.push(-1.05, 1.05); ys.push(-1.05, 1.05); }
  let [x0, x1] = spec.xRange || (xs.length ? [Math.min(...xs), Math.max(...xs)] : [0, 1]);
  let [y0, y1] = spec.yRange || (ys.length ? [Math.min(...ys), Math.max(...ys)] : [0, 1]);
  if (x1 - x0 < 1e-12) { x0 -= 1; x1 += 1; }
  if (y1 - y0 < 1e-12) { y0 -= 1; y1 += 1; }
  const padY = 0.06 * (y1 - y0);
  y0 -= padY; y1 += padY;
  if (spec.equalAspect) {
    // Same scale on both axes (a pole map): widen the shorter range.
    const pw = W - PAD.l - PAD.r, ph = H - PAD.t - PAD.b;
    const sx = (x1 - x0) / pw, sy = (y1 - y0) / ph;
    if (sx > sy) { const c = (y0 + y1) / 2, half = (sx * ph) / 2; y0 = c - half; y1 = c + half; }
    else { const c = (x0 + x1) / 2, half = (sy * pw) / 2; x0 = c - half; x1 = c + half; }
  }
  const toX = (v) => PAD.l + ((fx(v) - x0) / (x1 - x0)) * (W - PAD.l - PAD.r);
  const toY = (v) => H - PAD.b - ((v - y0) / (y1 - y0)) * (H - PAD.t - PAD.b);
  svg.append(node('title', {}, spec.title));
  svg.append(node('rect', { x: PAD.l, y: PAD.t, width: W - PAD.l - PAD.r, height: H - PAD.t - PAD.b, class: 'frame' }));
  // Axes' ticks and labels.
  const xt = spec.logX ? ticks(Math.ceil(x0), Math.floor(x1), Math.max(1, Math.floor(x1) - Math.ceil(x0))).map((e) => 10 ** e)
    : ticks(x0, x1);
  for (const v of xt) {
    const X = toX(v);
    if (X < PAD.l - 0.5 || X > W - PAD.r + 0.5) continue;
    svg.append(node('line', { x1: X, x2: X, y1: PAD.t, y2: H - PAD.b, class: 'grid' }));
    svg.append(node('text', { x: X, y: H - PAD.b + 11, class: 'tick', 'text-anchor': 'middle' }, fmt(v, 3)));
  }
  for (const v of ticks(y0, y1)) {
    const Y = toY(v);
    svg.append(node('line', { x1: PAD.l, x2: W - PAD.r, y1: Y, y2: Y, class: 'grid' }));
    svg.append(node('text', { x: PAD.l - 3, y: Y + 3, class: 'tick', 'text-anchor': 'end' }, fmt(v, 3)));
  }
  svg.append(node('text', { x: (PAD.l + W - PAD.r) / 2, y: H - 2, class: 'axis-label', 'text-anchor': 'middle' }, spec.xLabel));
  svg.append(node('text', { x: 10, y: (PAD.t + H - PAD.b) / 2, class: 'axis-label', 'text-anchor': 'middle',
    transform: `rotate(-90 10 ${(PAD.t + H - PAD.b) / 2})` }, spec.yLabel));
  svg.append(node('text', { x: PAD.l, y: 11, class: 'plot-title' }, spec.title));
  const clipId = `clip-${svg.id || Math.random().toString(36).slice(2)}`;
  const defs = node('defs');
  const clip = node('clipPath', { id: clipId });
  clip.append(node('rect', { x: PAD.l, y: PAD.t, width: W - PAD.l - PAD.r, height: H - PAD.t - PAD.b }));
  defs.append(clip);
  svg.append(defs);
  const body = node('g', { 'clip-path': `url(#${clipId})` });
  svg.append(body);
  if (spec.circle) body.append(node('circle', { cx: toX(0), cy: toY(0), r: toX(1) - toX(0), class: 'unit-circle' }));
  for (const l of spec.hLines || []) {
    if (!Number.isFinite(l.y)) continue;
    const line = node('line', { x1: PAD.l, x2: W - PAD.r, y1: toY(l.y), y2: toY(l.y), class: `hline ${l.cls || ''}` });
    if (l.label) line.append(node('title', {}, l.label));
    body.append(line);
  }
  for (const l of spec.vLines || []) {
    if (!Number.isFinite(l.x) || (spec.logX && !(l.x > 0))) continue;
    const line = node('line', { x1: toX(l.x), x2: toX(l.x), y1: PAD.t, y2: H - PAD.b, class: `vline ${l.cls || ''}` });
    if (l.label) line.append(node('title', {}, l.label));
    body.append(line);
  }
  for (const s of spec.series || []) {
    const pts = [];
    s.x.forEach((x, i) => {
      const y = s.y[i];
      if (Number.isFinite(x) && Number.isFinite(y) && (!spec.logX || x > 0)) pts.push(`${toX(x).toFixed(2)},${toY(y).toFixed(2)}`);
    });
    const line = node('polyline', { points: pts.join(' '), class: `series ${s.cls || ''}`, 'data-points': pts.length });
    if (s.label) line.append(node('title', {}, s.label));
    body.append(line);
  }
  for (const p of spec.points || []) {
    if (!Number.isFinite(p.x) || !Number.isFinite(p.y)) continue;
    const c = node('circle', { cx: toX(p.x), cy: toY(p.y), r: p.r || 3, class: `point ${p.cls || ''}` });
    for (const [k, v] of Object.entries(p.data || {})) c.setAttribute(`data-${k}`, String(v));
    if (p.label) c.append(node('title', {}, p.label));
    body.append(c);
  }
  // A legend line under the title for the series that have labels.
  let lx = W - PAD.r;
  for (const s of [...(spec.series || [])].reverse()) {
    if (!s.legend) continue;
    const t = node('text', { x: lx, y: 11, class: `legend ${s.cls || ''}`, 'text-anchor': 'end' }, s.legend);
    svg.append(t);
    lx -= 7 * s.legend.length + 10;
  }
  return { toX, toY, body };
}

export { node as svgNode };
