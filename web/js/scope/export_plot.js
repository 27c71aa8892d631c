// Export of one run plot (web/js/plots.js): a PNG of its canvas (on white, the canvas' own
// size) and an SVG drawn from the plotted data itself: one polyline per shown series with a
// point per drawn sample in the time window, the axes with their ticks and labels, the
// title, a legend, the balance band, the t_b markers and the cursors. Both are downloaded.

const SVG_NS = 'http://www.w3.org/2000/svg';

function node(name, attrs = {}, text) {
  const e = document.createElementNS(SVG_NS, name);
  for (const [k, v] of Object.entries(attrs)) if (v !== null && v !== undefined) e.setAttribute(k, String(v));
  if (text !== undefined) e.textContent = text;
  return e;
}

function niceStep(span, target) {
  const raw = span / Math.max(1, target);
  const p = Math.pow(10, Math.floor(Math.log10(raw)));
  const f = raw / p;
  return (f <= 1 ? 1 : f <= 2 ? 2 : f <= 5 ? 5 : 10) * p;
}

function ticks(min, max, target) {
  if (!(max > min)) return [];
  const step = niceStep(max - min, target);
  const out = [];
  for (let v = Math.ceil(min / step) * step; v <= max + step * 1e-9; v += step) out.push(Math.abs(v) < step * 1e-9 ? 0 : v);
  return out;
}

const num = (v) => (Math.round(v * 100) / 100).toString();

export function download(name, blob) {
  const url = URL.createObjectURL(blob);
  const a = document.createElement('a');
  a.href = url;
  a.download = name;
  a.hidden = true;
  document.body.append(a);
  a.click();
  a.remove();
  setTimeout(() => URL.revokeObjectURL(url), 10000);
}

// The chart's canvas as a PNG of the same size, on white.
export function exportPng(u, name) {
  const src = u.ctx.canvas;
  const c = document.createElement('canvas');
  c.width = src.width;
  c.height = src.height;
  const ctx = c.getContext('2d');
  ctx.fillStyle = '#ffffff';
  ctx.fillRect(0, 0, c.width, c.height);
  ctx.drawImage(src, 0, 0);
  return new Promise((resolve) => c.toBlob((blob) => {
    download(name, blob);
    resolve(blob);
  }, 'image/png'));
}

// The SVG text of a chart. u: its uPlot; meta: {title, fmt, series: [{label, color, dash,
// width}] (uPlot series 1..), axes: [{scale, label, side}] (y, in order), band: {scale, b} or
// null, marks: [{t, color, text}], cursors: [{name, t}]}.
export function buildSvg(u, meta) {
  const W = 800;
  const H = 340;
  const two = meta.axes.length > 1;
  const P = { left: 70, right: two ? 70 : 20, top: 48, bottom: 44 };
  const pw = W - P.left - P.right;
  const ph = H - P.top - P.bottom;
  const xs = u.scales.x;
  const X = (t) => P.left + ((t - xs.min) / (xs.max - xs.min)) * pw;
  const Yk = (key) => {
    const s = u.scales[key];
    return (v) => P.top + ((s.max - v) / (s.max - s.min)) * ph;
  };
  const fmt = meta.fmt || ((v) => String(v));
  const svg = node('svg', { xmlns: SVG_NS, width: W, height: H, viewBox: `0 0 ${W} ${H}`, 'font-family': 'sans-serif', 'font-size': 11,
    'data-plot-left': P.left, 'data-plot-top': P.top, 'data-plot-width': pw, 'data-plot-height': ph });
  svg.append(node('title', {}, meta.title));
  svg.append(node('rect', { x: 0, y: 0, width: W, height: H, fill: '#ffffff' }));
  const clipId = 'plot-area';
  const defs = node('defs');
  const clip = node('clipPath', { id: clipId });
  clip.append(node('rect', { x: P.left, y: P.top, width: pw, height: ph }));
  defs.append(clip);
  svg.append(defs);
  svg.append(node('text', { x: P.left, y: 18, 'font-size': 14, 'font-weight': 600, fill: '#1b1f24' }, meta.title));

  // Grid and ticks: time below, the first y-axis left, a second one right.
  const grid = node('g', { class: 'grid', stroke: '#e3e7ec', 'stroke-width': 1 });
  const axes = node('g', { class: 'axes', fill: '#1b1f24' });
  for (const t of ticks(xs.min, xs.max, pw / 70)) {
    const x = X(t);
    grid.append(node('line', { x1: num(x), y1: P.top, x2: num(x), y2: P.top + ph }));
    axes.append(node('text', { x: num(x), y: P.top + ph + 15, 'text-anchor': 'middle', class: 'tick-x' }, fmt(t)));
  }
  meta.axes.forEach((ax, k) => {
    const s = u.scales[ax.scale];
    if (!s || s.min == null) return;
    const Y = Yk(ax.scale);
    const left = k === 0;
    for (const v of ticks(s.min, s.max, ph / 40)) {
      const y = Y(v);
      if (left) grid.append(node('line', { x1: P.left, y1: num(y), x2: P.left + pw, y2: num(y) }));
      axes.append(node('text', { x: left ? P.left - 5 : P.left + pw + 5, y: num(y + 3.5), 'text-anchor': left ? 'end' : 'start', class: `tick-y${k}` }, fmt(v)));
    }
    const lx = left ? 14 : W - 10;
    const ly = P.top + ph / 2;
    axes.append(node('text', { x: lx, y: ly, 'text-anchor': 'middle', 'font-weight': 600, class: 'axis-label', transform: `rotate(-90 ${lx} ${ly})` }, ax.label));
  });
  axes.append(node('text', { x: P.left + pw / 2, y: H - 8, 'text-anchor': 'middle', 'font-weight': 600, class: 'axis-label' }, 't (s)'));
  svg.append(grid);

  const area = node('g', { 'clip-path': `url(#${clipId})` });
  if (meta.band && u.scales[meta.band.scale]) {
    const Y = Yk(meta.band.scale);
    const y0 = Y(meta.band.b);
    const y1 = Y(-meta.band.b);
    area.append(node('rect', { class: 'band', x: P.left, y: num(y0), width: pw, height: num(y1 - y0), fill: 'rgba(17, 99, 41, 0.10)', stroke: 'rgba(17, 99, 41, 0.55)', 'stroke-dasharray': '4 3' }));
  }
  // One polyline per run of finite samples (a gap, NaN or null, breaks it).
  const x = u.data[0];
  const i0 = x.findIndex((t) => t >= xs.min);
  let i1 = x.length - 1;
  while (i1 >= 0 && x[i1] > xs.max) i1 -= 1;
  meta.series.forEach((s, j) => {
    const idx = j + 1;
    if (!u.series[idx] || !u.series[idx].show) return;
    const ys = u.data[idx];
    const Y = Yk(u.series[idx].scale);
    const g = node('g', { class: 'series', 'data-series': s.label, stroke: s.color, fill: 'none', 'stroke-width': s.width || 1.25,
      'stroke-dasharray': s.dash && s.dash.length ? s.dash.join(' ') : null });
    let pts = [];
    const flush = () => {
      if (pts.length) g.append(node('polyline', { points: pts.join(' ') }));
      pts = [];
    };
    for (let i = Math.max(0, i0); i0 >= 0 && i <= i1; i += 1) {
      const v = ys[i];
      if (v == null || Number.isNaN(v)) { flush(); continue; }
      pts.push(`${num(X(x[i]))},${num(Y(v))}`);
    }
    flush();
    area.append(g);
  });
  for (const m of meta.marks || []) {
    if (!(m.t >= xs.min && m.t <= xs.max)) continue;
    area.append(node('line', { class: 'tb-marker', x1: num(X(m.t)), y1: P.top, x2: num(X(m.t)), y2: P.top + ph, stroke: m.color, 'stroke-dasharray': '5 3', 'stroke-width': 1.5 }));
    area.append(node('text', { x: num(X(m.t) + 4), y: P.top + 12, fill: m.color, 'font-weight': 600 }, m.text));
  }
  for (const c of meta.cursors || []) {
    if (!(c.t >= xs.min && c.t <= xs.max)) continue;
    area.append(node('line', { class: 'cursor', 'data-cursor': c.name, x1: num(X(c.t)), y1: P.top, x2: num(X(c.t)), y2: P.top + ph, stroke: c.color, 'stroke-width': 1.25 }));
    area.append(node('text', { x: num(X(c.t) + 3), y: P.top + ph - 4, fill: c.color, 'font-weight': 700 }, c.name));
  }
  svg.append(area);
  svg.append(node('rect', { x: P.left, y: P.top, width: pw, height: ph, fill: 'none', stroke: '#8a95a3' }));
  svg.append(axes);

  // Legend: the shown series, in a row under the title.
  const legend = node('g', { class: 'legend' });
  let lx = P.left;
  meta.series.forEach((s, j) => {
    if (!u.series[j + 1] || !u.series[j + 1].show) return;
    legend.append(node('line', { x1: lx, y1: 32, x2: lx + 18, y2: 32, stroke: s.color, 'stroke-width': 2, 'stroke-dasharray': s.dash && s.dash.length ? s.dash.join(' ') : null }));
    legend.append(node('text', { x: lx + 22, y: 36, fill: '#1b1f24' }, s.label));
    lx += 30 + s.label.length * 6.5;
  });
  svg.append(legend);
  return `<?xml version="1.0" encoding="UTF-8"?>\n${new XMLSerializer().serializeToString(svg)}\n`;
}

export function exportSvg(u, meta, name) {
  const text = buildSvg(u, meta);
  download(name, new Blob([text], { type: 'image/svg+xml' }));
  return text;
}
