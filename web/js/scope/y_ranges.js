// The y ranges of a run plot (web/js/plots.js): autoscale from the shown series in the time
// window, the balance band kept in view, and on a plot with two y-axes (the velocities: m/s
// and rad/s) one common zero fraction, so both axes' zeros lie on the same line. A y view
// (zoom, pan) maps every axis of a plot by the same fraction-space step, which keeps the
// zeros aligned.

const uPlot = window.uPlot;

// Per scale key: [min, max] of the shown series of uPlot `u` inside the x window (series 0's
// min/max, which uPlot sets to the window before it ranges the y scales).
export function extents(u) {
  const x = u.data && u.data[0];
  const out = new Map();
  if (!x || !x.length) return out;
  const xs = u.series[0];
  const lo = Number.isFinite(xs.min) ? xs.min : -Infinity;
  const hi = Number.isFinite(xs.max) ? xs.max : Infinity;
  let i0 = 0;
  let i1 = x.length - 1;
  while (i0 < i1 && x[i0] < lo) i0 += 1;
  while (i1 > i0 && x[i1] > hi) i1 -= 1;
  for (let s = 1; s < u.series.length; s += 1) {
    const ser = u.series[s];
    const key = ser.scale;
    if (!out.has(key)) out.set(key, [Infinity, -Infinity]);
    if (!ser.show) continue;
    const ys = u.data[s];
    if (!ys) continue;
    const e = out.get(key);
    for (let i = i0; i <= i1; i += 1) {
      const v = ys[i];
      if (v == null || Number.isNaN(v)) continue;
      if (v < e[0]) e[0] = v;
      if (v > e[1]) e[1] = v;
    }
  }
  return out;
}

function widen(lo, hi) {
  let a = Number.isFinite(lo) ? lo : -1;
  let b = Number.isFinite(hi) ? hi : 1;
  if (!(Number.isFinite(lo) && Number.isFinite(hi))) { a = -1; b = 1; }
  if (b - a < 1e-9) {
    const d = Math.abs(b) * 0.1 || 0.1;
    a -= d;
    b += d;
  }
  return [a, b];
}

// The autoscaled range of every scale of a plot. keys: its y scale keys in axis order;
// band: the half-width kept in view on the first scale (the balanced signal), or 0.
export function autoRanges(u, keys, band) {
  const ext = extents(u);
  const raw = keys.map((k, i) => {
    let [lo, hi] = ext.get(k) || [Infinity, -Infinity];
    if (i === 0 && band > 0) {
      lo = Math.min(Number.isFinite(lo) ? lo : 0, -1.6 * band);
      hi = Math.max(Number.isFinite(hi) ? hi : 0, 1.6 * band);
    }
    return widen(lo, hi);
  });
  if (keys.length < 2) {
    return new Map(keys.map((k, i) => [k, uPlot.rangeNum(raw[i][0], raw[i][1], 0.08, true)]));
  }
  const aligned = alignZero(raw);
  return new Map(keys.map((k, i) => [k, aligned[i]]));
}

// Ranges [lo, hi] (each 8 % padded) with one zero fraction: every range holds 0 at the same
// height, and still holds its own data.
export function alignZero(ranges) {
  const rs = ranges.map(([lo, hi]) => [Math.min(lo, 0), Math.max(hi, 0)]);
  const fr = rs.map(([lo, hi]) => -lo / (hi - lo));
  const a = Math.max(...fr);
  const b = Math.min(...fr);
  let f = (a + b) / 2;
  if (a === 0) f = 0;
  else if (b === 1) f = 1;
  return rs.map(([lo, hi]) => {
    const n = -lo;
    let span;
    if (f <= 0) span = hi;
    else if (f >= 1) span = n;
    else span = Math.max(n / f, hi / (1 - f));
    const l = -f * span;
    const h = l + span;
    const pad = 0.08 * span;
    return [l - pad, h + pad];
  });
}

// One y-view step of a plot's ranges (Map key -> [min, max]), the same for every axis in
// fraction space: zoom by `factor` about fraction `at` (0 bottom, 1 top), then shift by
// `shift` spans (positive: the view moves up, the traces down).
export function viewStep(ranges, { factor = 1, at = 0.5, shift = 0 }) {
  const out = new Map();
  for (const [k, [min, max]] of ranges) {
    const span = max - min;
    const c = min + at * span;
    const lo = c - (c - min) / factor;
    const hi = c + (max - c) / factor;
    const d = shift * (hi - lo);
    out.set(k, [lo + d, hi + d]);
  }
  return out;
}
