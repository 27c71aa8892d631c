// "Copy as MATLAB" and "Copy as Python (python-control)": the model and the design of a
// POST /api/design answer as a script a student runs in their course tools to check Fulcrum's
// K. Pure (no DOM), so node imports it too (tests/web/snippets_test.mjs runs the MATLAB text in
// GNU Octave). Numbers are written as JavaScript's shortest round-trip decimal: the script's
// doubles are the server's.
//
// designSource({request, response}, fallback) gathers what a snippet needs: A and B of the
// linearization the design used (response.linearization; the given model for a `model`
// request; `fallback` {A, B} for a K entered directly, which has no server answer), the
// weights or poles of the request, Ts, and the server's K.

const num = (v) => {
  if (typeof v !== 'number' || !Number.isFinite(v)) throw new Error(`snippets: not a finite number: ${v}`);
  return Object.is(v, -0) ? '0' : String(v);
};

const isMatrix = (M) => Array.isArray(M) && M.length > 0 && M.every((r) => Array.isArray(r) && r.length === M[0].length);

// The design's pieces; throws an Error saying what is missing.
export function designSource({ request = {}, response = {} } = {}, fallback = null) {
  const lin = response.linearization || (request.model ? { A: request.model.A, B: request.model.B } : fallback);
  if (!lin || !isMatrix(lin.A) || !isMatrix(lin.B)) throw new Error('snippets: the design has no model (A, B)');
  const A = lin.A, B = lin.B;
  const n = A.length, m = B[0].length;
  const method = request.K ? 'K' : response.method || request.method || 'lqr';
  const d = {
    A, B, n, m, method,
    states: lin.states || response.states || request.model?.states || Array.from({ length: n }, (_, i) => `x${i + 1}`),
    plant: request.plant || lin.plant || '',
    op: request.operating_point || lin.operating_point || '',
    params: request.params || {},
    K: Array.isArray(response.K) ? response.K : request.K || null,
  };
  if (method === 'lqr' || method === 'lqrd' || method === 'dlqr') {
    if (Array.isArray(request.Q)) d.Q = request.Q;
    else if (Array.isArray(request.Q_diag)) d.Q_diag = request.Q_diag;
    else throw new Error('snippets: an LQR design without Q or Q_diag');
    if (typeof request.R === 'number') d.R = request.R;
    else if (isMatrix(request.R)) d.R = request.R;
    else throw new Error('snippets: an LQR design without R');
    if (isMatrix(request.N)) d.N = request.N;
    if (method === 'lqrd') {
      d.Ts = request.Ts;
      if (!(d.Ts > 0)) throw new Error('snippets: an lqrd design without Ts');
    }
  } else if (method === 'place') {
    if (!Array.isArray(request.poles)) throw new Error('snippets: a pole placement without poles');
    d.poles = request.poles.map((p) => (Array.isArray(p) ? [p[0], p[1] ?? 0] : [p, 0]));
  } else if (method !== 'K') {
    throw new Error(`snippets: no snippet for method ${method}`);
  }
  return d;
}

// ---- MATLAB (and GNU Octave with its control package) ------------------------------------

function mMatrix(M) {
  return `[\n${M.map((r) => `  ${r.map(num).join(', ')}`).join('\n')}\n]`;
}

function mWeightR(d) {
  if (typeof d.R === 'number') return d.m === 1 ? num(d.R) : `${num(d.R)} * eye(${d.m})`;
  return mMatrix(d.R);
}

function header(d, comment, lang) {
  const what = d.method === 'K' ? 'K entered directly' : `method ${d.method}`;
  const edited = Object.entries(d.params).map(([k, v]) => `${k} = ${num(v)}`).join(', ');
  const lines = [
    `Fulcrum design${d.plant ? `: plant ${d.plant}` : ''}${d.op ? ` linearized at ${d.op}` : ''}, ${what}.`,
    `States x = [${d.states.join(', ')}] (SI units), u = -K x.`,
  ];
  if (edited) lines.push(`Edited parameters: ${edited}.`);
  if (lang === 'matlab') lines.push('GNU Octave: run "pkg load control" first.');
  else lines.push('Needs numpy, scipy and python-control (the "control" package).');
  return lines.map((l) => `${comment} ${l}`).join('\n');
}

export function matlabSnippet(design, fallback = null) {
  const d = designSource(design, fallback);
  const out = [header(d, '%', 'matlab'), `A = ${mMatrix(d.A)};`, `B = ${mMatrix(d.B)};`];
  if (d.method === 'lqr' || d.method === 'lqrd' || d.method === 'dlqr') {
    out.push(d.Q ? `Q = ${mMatrix(d.Q)};` : `Q = diag([${d.Q_diag.map(num).join(', ')}]);`);
    out.push(`R = ${mWeightR(d)};`);
    if (d.N) out.push(`N = ${mMatrix(d.N)};`);
  }
  if (d.method === 'lqr') {
    out.push(d.N ? '[K, S, e] = lqr(A, B, Q, R, N);' : '[K, S, e] = lqr(A, B, Q, R);');
  } else if (d.method === 'dlqr') {
    out.push(d.N ? '[K, S, e] = dlqr(A, B, Q, R, N);' : '[K, S, e] = dlqr(A, B, Q, R);');
  } else if (d.method === 'lqrd') {
    out.push(
      `Ts = ${num(d.Ts)};`,
      '% The discrete gain for the continuous cost at Ts (what MATLAB\'s lqrd does): the plant',
      '% through a zero-order hold, and the cost integrated over one period (Van Loan 1978).',
      'n = size(A, 1); m = size(B, 2);',
      'sysd = c2d(ss(A, B, eye(n), zeros(n, m)), Ts, \'zoh\');',
      '[Ad, Bd] = ssdata(sysd);',
      d.N ? '' : 'N = zeros(n, m);',
      'F = [A, B; zeros(m, n + m)];',
      'W = [Q, N; N\', R];',
      'E = expm([-F\', W; zeros(n + m), F] * Ts);',
      'Wd = E(n+m+1:end, n+m+1:end)\' * E(1:n+m, n+m+1:end);',
      'Qd = (Wd(1:n, 1:n) + Wd(1:n, 1:n)\') / 2;',
      'Rd = (Wd(n+1:end, n+1:end) + Wd(n+1:end, n+1:end)\') / 2;',
      'Nd = Wd(1:n, n+1:end);',
      '[K, S, e] = dlqr(Ad, Bd, Qd, Rd, Nd);');
  } else if (d.method === 'place') {
    const p = d.poles.map(([re, im]) => (im ? `complex(${num(re)}, ${num(im)})` : num(re)));
    out.push(`p = [${p.join(', ')}];`, 'K = place(A, B, p);');
  } else {
    out.push(`K = ${mMatrix(d.K)};`);
  }
  out.push('disp(\'K =\'); disp(K);');
  if (d.method !== 'K' && d.K)
    out.push(`K_fulcrum = ${mMatrix(d.K)};`, 'fprintf(\'relative difference to Fulcrum\'\'s K: %g\\n\', norm(K - K_fulcrum) / norm(K_fulcrum));');
  const [a, b] = d.method === 'lqrd' ? ['Ad', 'Bd'] : ['A', 'B'];
  const plane = d.method === 'lqrd' || d.method === 'dlqr' ? ' (z-plane)' : '';
  out.push(`disp('closed-loop poles${plane}:'); disp(eig(${a} - ${b} * K));`);
  return `${out.filter((l) => l !== '').join('\n')}\n`;
}

// ---- Python with python-control ----------------------------------------------------------

function pyMatrix(M) {
  return `np.array([\n${M.map((r) => `    [${r.map(num).join(', ')}],`).join('\n')}\n], dtype=float)`;
}

function pyWeightR(d) {
  if (typeof d.R === 'number') return `${num(d.R)} * np.eye(${d.m})`;
  return pyMatrix(d.R);
}

export function pythonSnippet(design, fallback = null) {
  const d = designSource(design, fallback);
  const out = [header(d, '#', 'python'), 'import numpy as np', 'import control'];
  if (d.method === 'lqrd') out.push('from scipy.linalg import expm');
  out.push('', `A = ${pyMatrix(d.A)}`, `B = ${pyMatrix(d.B)}`);
  if (d.method === 'lqr' || d.method === 'lqrd' || d.method === 'dlqr') {
    out.push(d.Q ? `Q = ${pyMatrix(d.Q)}` : `Q = np.diag(np.array([${d.Q_diag.map(num).join(', ')}], dtype=float))`);
    out.push(`R = ${pyWeightR(d)}`);
    if (d.N) out.push(`N = ${pyMatrix(d.N)}`);
  }
  if (d.method === 'lqr') {
    out.push(d.N ? 'K, S, E = control.lqr(A, B, Q, R, N)' : 'K, S, E = control.lqr(A, B, Q, R)');
  } else if (d.method === 'dlqr') {
    out.push(d.N ? 'K, S, E = control.dlqr(A, B, Q, R, N)' : 'K, S, E = control.dlqr(A, B, Q, R)');
  } else if (d.method === 'lqrd') {
    out.push(
      `Ts = ${num(d.Ts)}`,
      '# The discrete gain for the continuous cost at Ts (what MATLAB\'s lqrd does): the plant',
      '# through a zero-order hold, and the cost integrated over one period (Van Loan 1978).',
      'n, m = B.shape',
      'sysd = control.c2d(control.ss(A, B, np.eye(n), np.zeros((n, m))), Ts, method="zoh")',
      'Ad, Bd = sysd.A, sysd.B',
      d.N ? '' : 'N = np.zeros((n, m))',
      'F = np.block([[A, B], [np.zeros((m, n + m))]])',
      'W = np.block([[Q, N], [N.T, R]])',
      'E = expm(np.block([[-F.T, W], [np.zeros((n + m, n + m)), F]]) * Ts)',
      'Wd = E[n + m:, n + m:].T @ E[:n + m, n + m:]',
      'Qd = (Wd[:n, :n] + Wd[:n, :n].T) / 2',
      'Rd = (Wd[n:, n:] + Wd[n:, n:].T) / 2',
      'Nd = Wd[:n, n:]',
      'K, S, E = control.dlqr(Ad, Bd, Qd, Rd, Nd)');
  } else if (d.method === 'place') {
    const p = d.poles.map(([re, im]) => (im ? `complex(${num(re)}, ${num(im)})` : num(re)));
    out.push(`p = np.array([${p.join(', ')}])`, 'K = control.place(A, B, p)');
  } else {
    out.push(`K = ${pyMatrix(d.K)}`);
  }
  out.push('print("K =", K)');
  if (d.method !== 'K' && d.K) {
    out.push(`K_fulcrum = ${pyMatrix(d.K)}`,
      'print("relative difference to Fulcrum\'s K:", np.linalg.norm(K - K_fulcrum) / np.linalg.norm(K_fulcrum))');
  }
  const [a, b] = d.method === 'lqrd' ? ['Ad', 'Bd'] : ['A', 'B'];
  out.push(`print("closed-loop poles:", np.linalg.eigvals(${a} - ${b} @ K))`);
  return `${out.filter((l) => l !== '').join('\n')}\n`;
}
