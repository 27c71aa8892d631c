// Every received row of a run's plotted columns (web/js/plots.js draws them): typed arrays
// that grow by doubling, and past DRAW_CAP rows an incremental min/max decimation for
// display, so a long run draws in constant time and its spikes survive.

export const DRAW_CAP = 20000;   // points per series handed to uPlot
const BUCKETS_MIN = DRAW_CAP / 4; // decimation keeps between DRAW_CAP/4 and DRAW_CAP/2 buckets

function grow(arr, need) {
  let cap = arr.length || 1024;
  while (cap < need) cap *= 2;
  const out = new Float64Array(cap);
  out.set(arr);
  return out;
}

// Incremental min/max decimation: buckets of k rows; each bucket becomes two display points
// (its first and last time, the extremes in the order they occurred), so spikes survive.
class Decimator {
  constructor(names) {
    this.names = names;
    this.k = 2;
    this.nb = 0;           // closed buckets
    this.cnt = 0;          // rows in the open bucket
    this.cap = 0;
    this.t0 = new Float64Array(0);
    this.t1 = new Float64Array(0);
    this.mn = names.map(() => new Float64Array(0));
    this.mx = names.map(() => new Float64Array(0));
    this.mnI = names.map(() => new Float64Array(0));
    this.mxI = names.map(() => new Float64Array(0));
  }

  ensure(need) {
    if (need <= this.cap) return;
    this.cap = Math.max(need, this.cap * 2, 1024);
    this.t0 = grow(this.t0, this.cap);
    this.t1 = grow(this.t1, this.cap);
    for (let c = 0; c < this.names.length; c += 1) {
      this.mn[c] = grow(this.mn[c], this.cap);
      this.mx[c] = grow(this.mx[c], this.cap);
      this.mnI[c] = grow(this.mnI[c], this.cap);
      this.mxI[c] = grow(this.mxI[c], this.cap);
    }
  }

  add(t, cols, from, to) {
    for (let i = from; i < to; i += 1) {
      const b = this.nb;
      if (this.cnt === 0) {
        this.ensure(b + 1);
        this.t0[b] = t[i];
        for (let c = 0; c < cols.length; c += 1) {
          const v = cols[c][i];
          this.mn[c][b] = v; this.mx[c][b] = v; this.mnI[c][b] = i; this.mxI[c][b] = i;
        }
      } else {
        for (let c = 0; c < cols.length; c += 1) {
          const v = cols[c][i];
          if (v < this.mn[c][b]) { this.mn[c][b] = v; this.mnI[c][b] = i; }
          if (v > this.mx[c][b]) { this.mx[c][b] = v; this.mxI[c][b] = i; }
        }
      }
      this.t1[b] = t[i];
      this.cnt += 1;
      if (this.cnt >= this.k) {
        this.nb += 1;
        this.cnt = 0;
        if (this.nb >= 2 * BUCKETS_MIN) this.halve();
      }
    }
  }

  // Merges bucket pairs: twice the rows per bucket, half the buckets.
  halve() {
    const half = this.nb >> 1;
    for (let j = 0; j < half; j += 1) {
      const a = 2 * j;
      const b = a + 1;
      this.t0[j] = this.t0[a];
      this.t1[j] = this.t1[b];
      for (let c = 0; c < this.names.length; c += 1) {
        const mn = this.mn[c]; const mx = this.mx[c]; const mnI = this.mnI[c]; const mxI = this.mxI[c];
        if (mn[b] < mn[a]) { mn[j] = mn[b]; mnI[j] = mnI[b]; } else { mn[j] = mn[a]; mnI[j] = mnI[a]; }
        if (mx[b] > mx[a]) { mx[j] = mx[b]; mxI[j] = mxI[b]; } else { mx[j] = mx[a]; mxI[j] = mxI[a]; }
      }
    }
    // An odd bucket left over becomes the start of the open one.
    if (this.nb % 2 === 1) {
      const last = this.nb - 1;
      this.t0[half] = this.t0[last];
      this.t1[half] = this.t1[last];
      for (let c = 0; c < this.names.length; c += 1) {
        this.mn[c][half] = this.mn[c][last]; this.mnI[c][half] = this.mnI[c][last];
        this.mx[c][half] = this.mx[c][last]; this.mxI[c][half] = this.mxI[c][last];
      }
      // It holds k rows, the open bucket (which is empty at this point) now holds 2k.
      this.cnt = this.k;
    }
    this.nb = half;
    this.k *= 2;
  }

  // [t, ...cols] display arrays.
  arrays() {
    const nb = this.nb + (this.cnt > 0 ? 1 : 0);
    const x = new Float64Array(2 * nb);
    const ys = this.names.map(() => new Float64Array(2 * nb));
    for (let b = 0; b < nb; b += 1) {
      x[2 * b] = this.t0[b];
      x[2 * b + 1] = this.t1[b];
      for (let c = 0; c < this.names.length; c += 1) {
        const minFirst = this.mnI[c][b] <= this.mxI[c][b];
        ys[c][2 * b] = minFirst ? this.mn[c][b] : this.mx[c][b];
        ys[c][2 * b + 1] = minFirst ? this.mx[c][b] : this.mn[c][b];
      }
    }
    return [x, ...ys];
  }
}

// Every received row of the columns we plot.
export class RunData {
  constructor(names) {
    this.names = names.filter((n) => n !== 't');
    this.n = 0;
    this.t = new Float64Array(4096);
    this.cols = this.names.map(() => new Float64Array(4096));
    this.index = new Map(this.names.map((n, i) => [n, i]));
    this.dec = null;
    this.version = 0;
  }

  // A "samples" frame of the stream; returns the rows added.
  append(frame) {
    const t = frame.t;
    if (!Array.isArray(t) || t.length === 0) return 0;
    const m = t.length;
    const need = this.n + m;
    if (need > this.t.length) {
      this.t = grow(this.t, need);
      this.cols = this.cols.map((c) => grow(c, need));
    }
    this.t.set(t, this.n);
    const at = this.n;
    this.names.forEach((name, c) => {
      const src = frame[name];
      const col = this.cols[c];
      // JSON has no NaN: the server sends a value it does not have as null, which a typed
      // array's set() would make 0.
      if (Array.isArray(src) && src.length === m) {
        for (let i = 0; i < m; i += 1) {
          const v = src[i];
          col[at + i] = typeof v === 'number' ? v : NaN;
        }
      } else col.fill(NaN, at, need);
    });
    const from = this.n;
    this.n = need;
    if (this.dec) {
      this.dec.add(this.t, this.cols, from, this.n);
    } else if (this.n > DRAW_CAP) {
      this.dec = new Decimator(this.names);
      this.dec.add(this.t, this.cols, 0, this.n);
    }
    this.version += 1;
    return m;
  }

  // True when the column has rows and not one number among them (a real rig does not know
  // its states: a hardware run's state columns are NaN).
  noValues(name) {
    const c = this.column(name);
    if (!c || !c.length) return false;
    for (let i = 0; i < c.length; i += 1) if (!Number.isNaN(c[i])) return false;
    return true;
  }

  lastT() {
    return this.n ? this.t[this.n - 1] : 0;
  }

  column(name) {
    if (name === 't') return this.t.subarray(0, this.n);
    const c = this.index.get(name);
    return c === undefined ? null : this.cols[c].subarray(0, this.n);
  }

  // {t, cols: {name: array}} to draw: every row, or the decimation past DRAW_CAP rows.
  display() {
    if (!this.dec) {
      const cols = {};
      this.names.forEach((n, c) => { cols[n] = this.cols[c].subarray(0, this.n); });
      return { t: this.t.subarray(0, this.n), cols };
    }
    const [x, ...ys] = this.dec.arrays();
    const cols = {};
    this.names.forEach((n, c) => { cols[n] = ys[c]; });
    return { t: x, cols };
  }
}
