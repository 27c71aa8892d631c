// Pole maps for the design panel: an s-plane (or, for discrete designs, a z-plane with the
// unit circle) drawn as SVG, plus the small complex-number helpers the panel needs
// (formatting, e^(s Ts), eigenvalues of a small real matrix).
import { fmt } from './state.js';

const SVG_NS = 'http://www.w3.org/2000/svg';

// ---- complex helpers --------------------------------------------------------------------

// "-2.413 - 2.557j", "3.142"; poles are [re, im] pairs as the API sends them.
export function formatPole(p, digits = 4) {
  const [re, im] = p;
  if (!im) return fmt(re, digits);
  const sign = im < 0 ? '-' : '+';
  return `${fmt(re, digits)} ${sign} ${fmt(Math.abs(im), digits)}j`;
}

// The full-precision text of a pole, for titles and data attributes.
export function poleFull(p) {
  const [re, im] = p;
  return im ? `${re} ${im < 0 ? '-' : '+'} ${Math.abs(im)}j` : String(re);
}

// z = e^(s Ts): where a continuous pole lands under a zero-order hold (exact for eig(A_d)).
export function zOf(p, Ts) {
  const m = Math.exp(p[0] * Ts);
  return [m * Math.cos(p[1] * Ts), m * Math.sin(p[1] * Ts)];
}

export function isUnstable(p, discrete) {
  return discrete ? Math.hypot(p[0], p[1]) > 1 + 1e-12 : p[0] > 1e-12;
}

// Eigenvalues of a small real square matrix (lists of rows), as [re, im] pairs sorted by
// real part: the characteristic polynomial (Faddeev-LeVerrier), its roots by the
// Durand-Kerner iteration, polished by Newton steps. Good for the n <= 6 of the rigs.
export function eigenvalues(M) {
  const n = M.length;
  if (n === 0) return [];
  // c[k]: coefficient of lambda^k; c[n] = 1.
  const c = new Array(n + 1).fill(0);
  c[n] = 1;
  let Mk = M.map((row) => row.map(() => 0));
  for (let k = 1; k <= n; k++) {
    const next = M.map(() => new Array(n).fill(0));
    for (let i = 0; i < n; i++)
      for (let j = 0; j < n; j++) {
        let s = 0;
        for (let l = 0; l < n; l++) s += M[i][l] * Mk[l][j];
        next[i][j] = s + (i === j ? c[n - k + 1] : 0);
      }
    Mk = next;
    let tr = 0;
    for (let i = 0; i < n; i++) for (let l = 0; l < n; l++) tr += M[i][l] * Mk[l][i];
    c[n - k] = -tr / k;
  }
  const evalP = (zr, zi) => {
    // Horner with the derivative.
    let pr = c[n], pi = 0, dr = 0, di = 0;
    for (let k = n - 1; k >= 0; k--) {
      const ndr = dr * zr - di * zi + pr, ndi = dr * zi + di * zr + pi;
      dr = ndr; di = ndi;
      const npr = pr * zr - pi * zi + c[k], npi = pr * zi + pi * zr;
      pr = npr; pi = npi;
    }
    return [pr, pi, dr, di];
  };
  const bound = 1 + Math.max(...c.slice(0, n).map(Math.abs));
  const radius = Math.min(bound, Math.max(1, Math.pow(Math.abs(c[0]) || 1, 1 / n)));
  let roots = Array.from({ length: n }, (_, k) => {
    const a = (2 * Math.PI * k) / n + 0.4;
    return [radius * Math.cos(a), radius * Math.sin(a)];
  });
  for (let it = 0; it < 2000; it++) {
    let moved = 0;
    roots = roots.map((r, i) => {
      const [pr, pi] = evalP(r[0], r[1]);
      let qr = 1, qi = 0;
      roots.forEach((s, j) => {
        if (j === i) return;
        const dr = r[0] - s[0], di = r[1] - s[1];
        const nr = qr * dr - qi * di, ni = qr * di + qi * dr;
        qr = nr; qi = ni;
      });
      const den = qr * qr + qi * qi || 1e-300;
      const wr = (pr * qr + pi * qi) / den, wi = (pi * qr - pr * qi) / den;
      moved = Math.max(moved, Math.hypot(wr, wi) / (1 + Math.hypot(r[0], r[1])));
      return [r[0] - wr, r[1] - wi];
    });
    if (moved < 1e-15) break;
  }
  roots = roots.map((r) => {
    let [zr, zi] = r;
    for (let k = 0; k < 3; k++) {
      const [pr, pi, dr, di] = evalP(zr, zi);
      const den = dr * dr + di * di;
      if (!(den > 0)) break;
      zr -= (pr * dr + pi * di) / den;
      zi -= (pi * dr - pr * di) / den;
    }
    // Repeated roots converge slowly: a tiny imaginary part is rounding, not oscillation.
    if (Math.abs(zi) < 1e-7 * (1 + Math.abs(zr))) zi = 0;
    return [zr, zi];
  });
  const big = Math.max(...roots.map((r) => Math.hypot(r[0], r[1])), 1);
  roots = roots.map(([zr, zi]) => [Math.abs(zr) < 1e-12 * big ? 0 : zr, zi]);
  return roots.sort((a, b) => a[0] - b[0] || a[1] - b[1]);
}

// ---- drawing ----------------------------------------------------------------------------

function el(name, attrs = {}, text) {
  const e = document.createElementNS(SVG_NS, name);
  for (const [k, v] of Object.entries(attrs)) e.setAttribute(k, String(v));
  if (text !== undefined) e.textContent = text;
  return e;
}

function niceStep(span, target) {
  const raw = span / target;
  const p = Math.pow(10, Math.floor(Math.log10(raw)));
  const f = raw / p;
  return (f <= 1 ? 1 : f <= 2 ? 2 : f <= 5 ? 5 : 10) * p; // never closer than asked
}

function tickText(v, step) {
  if (Math.abs(v) < step * 1e-6) return '0';
  const decimals = Math.max(0, -Math.floor(Math.log10(step) + 1e-9));
  const a = Math.abs(v);
  if (a >= 1e5) return v.toExponential(1);
  return v.toFixed(Math.min(decimals, 6));
}

const W = 400, H = 250;
const PAD = { left: 44, right: 12, top: 12, bottom: 32 };

let clipCount = 0;

// Draws into the <svg> (its children are replaced). opts:
//   open:      open-loop poles [[re, im], ...] (already in the plane drawn)
//   closed:    closed-loop poles, or null
//   stale:     the closed-loop poles belong to an older editor state (drawn faded)
//   discrete:  draw the z-plane with the unit circle instead of the s-plane
//   whole:     z-plane only: show the whole unit circle, not just the poles
//   note:      a line of text under the legend (e.g. how open-loop poles were mapped)
export function drawPolePlot(svg, opts) {
  const { open = [], closed = null, stale = false, discrete = false, whole = false, note = '' } = opts;
  svg.setAttribute('viewBox', `0 0 ${W} ${H}`);
  svg.setAttribute('role', 'img');
  svg.replaceChildren();
  svg.dataset.plane = discrete ? 'z' : 's';

  const planeName = discrete ? 'z-plane' : 's-plane';
  const titleText = `Pole map, ${planeName}: ${open.length} open-loop pole${open.length === 1 ? '' : 's'}` +
    (closed ? `, ${closed.length} closed-loop pole${closed.length === 1 ? '' : 's'}${stale ? ' (stale)' : ''}` : '');
  const titleId = `${svg.id || 'pole-plot'}-title`;
  svg.append(el('title', { id: titleId }, titleText));
  svg.setAttribute('aria-labelledby', titleId);

  // Range: every pole, the boundary point (s = 0 or z = 1), margins; equal scale on both axes.
  const pts = [...open, ...(closed || [])].filter((p) => Number.isFinite(p[0]) && Number.isFinite(p[1]));
  const xs = pts.map((p) => p[0]), ys = pts.map((p) => p[1]);
  if (discrete) {
    xs.push(1);
    if (whole || pts.length === 0) xs.push(-1.05, 1.05), ys.push(-1.05, 1.05);
  } else {
    xs.push(0);
  }
  ys.push(0);
  let x0 = Math.min(...xs), x1 = Math.max(...xs), y0 = Math.min(...ys), y1 = Math.max(...ys);
  let span = Math.max(x1 - x0, y1 - y0);
  if (!(span > 0)) span = discrete ? 0.1 : 2;
  const margin = span * 0.12;
  x0 -= margin; x1 += margin; y0 -= margin; y1 += margin;
  const pw = W - PAD.left - PAD.right, ph = H - PAD.top - PAD.bottom;
  const scale = Math.min(pw / (x1 - x0), ph / (y1 - y0));
  // Grow the range of the slack axis so both axes have the same units per pixel.
  const cx = (x0 + x1) / 2, cy = (y0 + y1) / 2;
  x0 = cx - pw / scale / 2; x1 = cx + pw / scale / 2;
  y0 = cy - ph / scale / 2; y1 = cy + ph / scale / 2;
  const X = (x) => PAD.left + (x - x0) * scale;
  const Y = (y) => PAD.top + (y1 - y) * scale;

  const clipId = `pole-clip-${++clipCount}`;
  const defs = el('defs');
  const clip = el('clipPath', { id: clipId });
  clip.append(el('rect', { x: PAD.left, y: PAD.top, width: pw, height: ph }));
  defs.append(clip);
  svg.append(defs);

  const plot = el('g', { 'clip-path': `url(#${clipId})` });
  svg.append(plot);
  plot.append(el('rect', { x: PAD.left, y: PAD.top, width: pw, height: ph, class: 'plot-bg' }));

  // The unstable region, shaded, and the stability boundary.
  if (discrete) {
    plot.append(el('rect', { x: PAD.left, y: PAD.top, width: pw, height: ph, class: 'unstable-region' }));
    plot.append(el('circle', { cx: X(0), cy: Y(0), r: scale, class: 'stable-region' }));
  } else if (X(0) < W - PAD.right) {
    const xz = Math.max(PAD.left, X(0));
    plot.append(el('rect', { x: xz, y: PAD.top, width: W - PAD.right - xz, height: ph, class: 'unstable-region' }));
  }

  // Grid and ticks.
  // One step on both axes (equal scale), labels at least ~44 px apart.
  const step = niceStep(x1 - x0, pw / 44);
  const grid = el('g', { class: 'grid' });
  const ticks = el('g', { class: 'ticks' });
  for (let v = Math.ceil(x0 / step) * step; v <= x1 + step * 1e-9; v += step) {
    grid.append(el('line', { x1: X(v), y1: PAD.top, x2: X(v), y2: PAD.top + ph }));
    ticks.append(el('text', { x: X(v), y: PAD.top + ph + 13, 'text-anchor': 'middle' }, tickText(v, step)));
  }
  for (let v = Math.ceil(y0 / step) * step; v <= y1 + step * 1e-9; v += step) {
    grid.append(el('line', { x1: PAD.left, y1: Y(v), x2: PAD.left + pw, y2: Y(v) }));
    ticks.append(el('text', { x: PAD.left - 4, y: Y(v) + 3.5, 'text-anchor': 'end' }, tickText(v, step)));
  }
  plot.append(grid);

  // Axes through the origin; the boundary (imaginary axis or unit circle) emphasised.
  plot.append(el('line', { x1: PAD.left, y1: Y(0), x2: PAD.left + pw, y2: Y(0), class: 'axis' }));
  if (discrete) {
    plot.append(el('line', { x1: X(0), y1: PAD.top, x2: X(0), y2: PAD.top + ph, class: 'axis' }));
    const c = el('circle', { cx: X(0), cy: Y(0), r: scale, class: 'boundary' });
    c.append(el('title', {}, 'unit circle |z| = 1: the stability boundary'));
    plot.append(c);
  } else {
    const b = el('line', { x1: X(0), y1: PAD.top, x2: X(0), y2: PAD.top + ph, class: 'boundary' });
    b.append(el('title', {}, 'imaginary axis Re s = 0: the stability boundary'));
    plot.append(b);
  }

  // Poles.
  const marks = el('g', { class: 'poles' });
  const r = 5;
  for (const p of open) {
    const g = el('g', { class: 'pole-open', transform: `translate(${X(p[0]).toFixed(2)} ${Y(p[1]).toFixed(2)})` });
    g.dataset.re = String(p[0]);
    g.dataset.im = String(p[1]);
    g.append(el('title', {}, `open-loop pole ${poleFull(p)}${isUnstable(p, discrete) ? ' (unstable)' : ''}`));
    g.append(el('rect', { x: -r - 2, y: -r - 2, width: 2 * r + 4, height: 2 * r + 4, class: 'hit' }));
    g.append(el('path', { d: `M${-r},${-r} L${r},${r} M${-r},${r} L${r},${-r}` }));
    marks.append(g);
  }
  for (const p of closed || []) {
    const g = el('g', {
      class: `pole-closed${stale ? ' stale' : ''}`,
      transform: `translate(${X(p[0]).toFixed(2)} ${Y(p[1]).toFixed(2)})`,
    });
    g.dataset.re = String(p[0]);
    g.dataset.im = String(p[1]);
    g.append(el('title', {}, `closed-loop pole ${poleFull(p)}${isUnstable(p, discrete) ? ' (unstable)' : ''}${stale ? ', stale' : ''}`));
    g.append(el('circle', { r: r + 0.5 }));
    marks.append(g);
  }
  svg.append(marks);

  // Frame, tick labels, axis names.
  svg.append(el('rect', { x: PAD.left, y: PAD.top, width: pw, height: ph, class: 'frame' }));
  svg.append(ticks);
  svg.append(el('text', { x: PAD.left + pw, y: H - 4, 'text-anchor': 'end', class: 'axis-label' }, discrete ? 'Re z' : 'Re s (1/s)'));
  svg.append(el('text', { x: 11, y: PAD.top + ph / 2, 'text-anchor': 'middle', class: 'axis-label',
    transform: `rotate(-90 11 ${PAD.top + ph / 2})` }, discrete ? 'Im z' : 'Im s (rad/s)'));

  // Legend: in the first corner of the frame (top left, top right, bottom left, bottom
  // right) where it covers no pole and no region label, else under the plot (the picture
  // grows by its height). It never hides a pole.
  const rows = [['open', 'open loop'], ...(closed ? [['closed', stale ? 'closed loop (stale)' : 'closed loop']] : [])];
  const lh = 8 + rows.length * 15 + (note ? 13 : 0);
  const lw = note ? Math.max(128, note.length * 5.6 + 12) : 128;
  const reach = r + 3;  // a pole mark's half size, with a little air
  const obstacles = [...open, ...(closed || [])].filter((p) => Number.isFinite(p[0]) && Number.isFinite(p[1]))
    .map((p) => { const px = X(p[0]), py = Y(p[1]); return [px - reach, py - reach, px + reach, py + reach]; });
  if (!discrete) {
    const yl = PAD.top + ph - 5;
    obstacles.push([X(0) - 44, yl - 11, X(0) + 60, yl + 2]);
  }
  const free = (x, y) => obstacles.every(([a, b, c, d]) => c < x || a > x + lw || d < y || b > y + lh);
  const corners = [
    ['top-left', PAD.left + 6, PAD.top + 6],
    ['top-right', PAD.left + pw - 6 - lw, PAD.top + 6],
    ['bottom-left', PAD.left + 6, PAD.top + ph - 6 - lh],
    ['bottom-right', PAD.left + pw - 6 - lw, PAD.top + ph - 6 - lh],
  ];
  let place = corners.find(([, x, y]) => x >= PAD.left && free(x, y));
  if (!place) {
    place = ['below', PAD.left, H + 2];
    svg.setAttribute('viewBox', `0 0 ${W} ${H + lh + 6}`);
  }
  svg.dataset.legend = place[0];
  const legend = el('g', { class: 'legend', transform: `translate(${place[1]} ${place[2]})` });
  legend.append(el('rect', { x: 0, y: 0, width: lw, height: lh, rx: 3, class: 'legend-box' }));
  rows.forEach(([kind, text], i) => {
    const y = 12 + i * 15;
    if (kind === 'open') legend.append(el('path', { d: `M6,${y - 4} L14,${y + 4} M6,${y + 4} L14,${y - 4}`, class: 'legend-open' }));
    else legend.append(el('circle', { cx: 10, cy: y, r: 4.5, class: `legend-closed${stale ? ' stale' : ''}` }));
    legend.append(el('text', { x: 22, y: y + 4 }, text));
  });
  if (note) legend.append(el('text', { x: 6, y: 8 + rows.length * 15 + 8, class: 'legend-note' }, note));
  svg.append(legend);

  // Which side is which.
  if (!discrete) {
    if (X(0) > PAD.left + 60 && X(0) <= W - PAD.right)
      svg.append(el('text', { x: X(0) - 4, y: PAD.top + ph - 5, 'text-anchor': 'end', class: 'region-label' }, 'stable'));
    if (X(0) >= PAD.left && X(0) + 56 < W - PAD.right)
      svg.append(el('text', { x: X(0) + 4, y: PAD.top + ph - 5, class: 'region-label bad' }, 'unstable'));
  }
  return { x0, x1, y0, y1 };
}
