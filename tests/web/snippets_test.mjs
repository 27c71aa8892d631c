// The design panel's "Copy as MATLAB" and "Copy as Python (python-control)" (issue 13, Reuse):
// the MATLAB text is RUN in GNU Octave with its control package (octave-cli, Debian's
// `octave` and `octave-control`) and its K must equal the server's to 1e-6 relative, for seed
// 000's LQR1, a discrete design (lqrd at Ts, and dlqr on a discrete model) and a pole placement;
// the Python text (python-control is no Debian package) is compiled by python3 and the numbers
// it holds (A, B, Q, R, poles, Ts, K_fulcrum) are read back from its syntax tree and compared
// with the server's; the buttons put on the clipboard exactly the text snippets.js makes.
// The module is imported from the web root under test (FULCRUM_WEB), so the suite fails on a
// dashboard without it.
import { test } from 'node:test';
import assert from 'node:assert/strict';
import { execFileSync, spawnSync } from 'node:child_process';
import path from 'node:path';
import { pathToFileURL } from 'node:url';
import { useLab, openDashboard, screenshots, seeds, webRoot, relClose, enterLqr, pressDesign, designSeesawLqr1 } from './support.mjs';

const lab = useLab();
const shot = screenshots('snippets');
const snippets = () => import(pathToFileURL(path.join(webRoot, 'js', 'design', 'snippets.js')).href);

// octave-cli is installed by scripts/install-deps.sh: missing, the suite fails saying so.
function octaveK(snippet) {
  const which = spawnSync('sh', ['-c', 'command -v octave-cli'], { encoding: 'utf8' });
  assert.equal(which.status, 0, 'octave-cli is missing: scripts/install-deps.sh installs Debian\'s octave and octave-control');
  const r = spawnSync('octave-cli', ['--no-gui', '-q', '--eval', `pkg load control;\n${snippet}printf('OCTAVE_K %s\\n', mat2str(K, 17));`],
    { encoding: 'utf8', timeout: 60000 });
  const m = /OCTAVE_K \[([^\]]*)\]/.exec(r.stdout || '');
  assert.ok(m, `Octave gave no K (status ${r.status}):\n${r.stdout}\n${r.stderr}`);
  return m[1].split(';').map((row) => row.trim().split(/\s+/).map(Number));
}

function assertSameK(got, want, what, ref = 'server') {
  assert.equal(got.length, want.length, `${what}: rows`);
  got.forEach((row, i) => {
    assert.equal(row.length, want[i].length, `${what}: columns`);
    row.forEach((v, j) => assert.ok(relClose(v, want[i][j], 1e-6), `${what}: K[${i}][${j}] = ${v}, the ${ref}'s ${want[i][j]}`));
  });
  console.log(`${what}: Octave K ${JSON.stringify(got[0])}\n${' '.repeat(what.length)}  ${ref} K ${JSON.stringify(want[0])}`);
}

// The Python text compiled, and its assignments' numbers read back from the syntax tree:
// {name: value}; np.array(x) is x, np.diag(x) is {diag: x}, r * np.eye(m) is {eye: [r, m]},
// complex(a, b) is [a, b].
const PY_READER = String.raw`
import ast, json, sys
src = sys.stdin.read()
compile(src, "snippet.py", "exec")
def val(n):
    if isinstance(n, ast.Constant): return n.value
    if isinstance(n, ast.UnaryOp) and isinstance(n.op, ast.USub): return -val(n.operand)
    if isinstance(n, (ast.List, ast.Tuple)): return [val(e) for e in n.elts]
    if isinstance(n, ast.Call):
        f = ast.unparse(n.func)
        if f == "complex": return [val(a) for a in n.args]
        if f == "np.array": return val(n.args[0])
        if f == "np.diag": return {"diag": val(n.args[0])}
        if f == "np.eye": return {"eye": val(n.args[0])}
    if isinstance(n, ast.BinOp) and isinstance(n.op, ast.Mult):
        return {"times": [val(n.left), val(n.right)]}
    raise ValueError("not a number: " + ast.unparse(n))
out = {}
for node in ast.parse(src).body:
    if isinstance(node, ast.Assign) and len(node.targets) == 1 and isinstance(node.targets[0], ast.Name):
        try: out[node.targets[0].id] = val(node.value)
        except ValueError: pass
print(json.dumps(out))
`;
function pythonNumbers(snippet) {
  return JSON.parse(execFileSync('python3', ['-c', PY_READER], { input: snippet, encoding: 'utf8' }));
}

async function design(request) {
  const res = await fetch(`${lab.server.url}/api/design`, { method: 'POST', headers: { 'Content-Type': 'application/json' }, body: JSON.stringify(request) });
  const body = await res.json();
  assert.equal(res.status, 200, JSON.stringify(body));
  return body;
}

const LQR1 = { plant: 'seesaw', operating_point: 'upright', method: 'lqr', Q_diag: seeds.seesaw.lqr[0].Q_diag, R: seeds.seesaw.lqr_R };
const SFC1 = { plant: 'seesaw', operating_point: 'upright', method: 'place', poles: seeds.seesaw.place[0].poles };
const LQRD = { ...LQR1, method: 'lqrd', Ts: 0.005 };

test('the MATLAB snippet run in Octave gives the server\'s K: LQR1, lqrd, dlqr on a discrete model, SFC1', async () => {
  const { matlabSnippet } = await snippets();
  for (const [what, request] of [['LQR1', LQR1], ['lqrd Ts=5ms', LQRD], ['SFC1 place', SFC1]]) {
    const response = await design(request);
    assertSameK(octaveK(matlabSnippet({ request, response })), response.K, what);
  }
  // The seed's own K (recomputed in Octave, tests/data/seed-values.json) for the two seed designs.
  const lqr1 = await design(LQR1);
  assertSameK(octaveK(matlabSnippet({ request: LQR1, response: lqr1 })), seeds.seesaw.lqr[0].K, 'LQR1', 'seed-values');
  // A full Q (off-diagonal entries) and a cross weight N: lqr(A, B, Q, R, N).
  const full = { plant: 'seesaw', operating_point: 'upright', method: 'lqr', R: 10, N: [[1], [-2], [0.5], [0]],
    Q: [[2000, 100, 0, 0], [100, 6000, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1]] };
  const fullK = await design(full);
  const fullText = matlabSnippet({ request: full, response: fullK });
  assert.match(fullText, /lqr\(A, B, Q, R, N\)/);
  assertSameK(octaveK(fullText), fullK.K, 'full Q, N');
  // dlqr on a model given as discrete matrices (the lqrd answer's ZOH plant), Q and R as given.
  const zoh = (await design(LQRD)).discrete_model;
  const dlqr = { model: { A: zoh.A, B: zoh.B, Ts: zoh.Ts }, method: 'dlqr', Q_diag: [2000, 6000, 1, 0], R: 10 };
  const response = await design(dlqr);
  assert.equal(response.method, 'dlqr');
  const text = matlabSnippet({ request: dlqr, response });
  assert.match(text, /dlqr\(A, B, Q, R\)/);
  assertSameK(octaveK(text), response.K, 'dlqr model');
});

test('the Python snippet compiles and holds the server\'s A, B, weights, poles, Ts and K', async () => {
  const { pythonSnippet } = await snippets();
  const lqr = await design(LQR1);
  let py = pythonNumbers(pythonSnippet({ request: LQR1, response: lqr }));
  assert.deepEqual(py.A, lqr.linearization.A);
  assert.deepEqual(py.B, lqr.linearization.B);
  assert.deepEqual(py.Q, { diag: LQR1.Q_diag });
  assert.deepEqual(py.R, { times: [LQR1.R, { eye: 1 }] });
  assert.deepEqual(py.K_fulcrum, lqr.K);

  const lqrd = await design(LQRD);
  py = pythonNumbers(pythonSnippet({ request: LQRD, response: lqrd }));
  assert.equal(py.Ts, 0.005);
  assert.deepEqual(py.A, lqrd.linearization.A);
  assert.deepEqual(py.K_fulcrum, lqrd.K);

  const place = await design(SFC1);
  const text = pythonSnippet({ request: SFC1, response: place });
  assert.match(text, /control\.place\(A, B, p\)/);
  py = pythonNumbers(text);
  assert.deepEqual(py.p, SFC1.poles.map(([re, im]) => (im ? [re, im] : re)));
  assert.deepEqual(py.B, place.linearization.B);
  assert.deepEqual(py.K_fulcrum, place.K);
});

// The page: Design, then each button; the clipboard holds what snippets.js makes of the
// design request and answer the page exchanged, and that text gives the page's K in Octave.
test('the copy buttons put the snippet of the design shown on the clipboard', async () => {
  const { matlabSnippet, pythonSnippet } = await snippets();
  const { context } = lab.browser;
  await context.grantPermissions(['clipboard-read', 'clipboard-write'], { origin: lab.server.url });
  const { page, problems } = await openDashboard(context, lab.server.url);
  const readClipboard = () => page.evaluate(() => navigator.clipboard.readText());
  const pageK = async () => page.$$eval('#k-result [data-k]', (cells) => {
    const K = [];
    for (const c of cells) {
      const [i, j] = c.dataset.k.split(',').map(Number);
      (K[i] ||= [])[j] = Number(c.dataset.value);
    }
    return K;
  });
  // Presses Design and returns the {request, response} the page exchanged.
  const designInPage = async (enter) => {
    const exchanged = page.waitForResponse((r) => r.url().endsWith('/api/design') && r.request().method() === 'POST');
    await enter();
    const res = await exchanged;
    return { request: res.request().postDataJSON(), response: await res.json() };
  };

  assert.ok(await page.isDisabled('#copy-matlab'), 'no design yet: nothing to copy');
  const lqr1 = await designInPage(() => designSeesawLqr1(page));
  await shot(page, 'lqr1-designed');
  await page.click('#copy-matlab');
  await page.waitForSelector('.snippet-box[data-copied="matlab"]');
  const m = await readClipboard();
  assert.equal(m, matlabSnippet(lqr1));
  assertSameK(octaveK(m), await pageK(), 'page LQR1');
  await page.click('#copy-python');
  await page.waitForSelector('.snippet-box[data-copied="python"]');
  const p = await readClipboard();
  assert.equal(p, pythonSnippet(lqr1));
  assert.deepEqual(pythonNumbers(p).K_fulcrum, await pageK());
  await shot(page, 'copied');

  // Discrete (lqrd at the Run panel's dt).
  await page.fill('#dt-input', '0.01');
  const discrete = await designInPage(async () => {
    await page.selectOption('#domain-select', 'discrete');
    await pressDesign(page);
  });
  assert.equal(discrete.request.method, 'lqrd');
  assert.equal(discrete.request.Ts, 0.01);
  await page.click('#copy-matlab');
  await page.waitForSelector('.snippet-box[data-copied="matlab"]');
  const md = await readClipboard();
  assert.equal(md, matlabSnippet(discrete));
  assertSameK(octaveK(md), await pageK(), 'page lqrd');

  // An edit makes the design stale: nothing to copy until Design again.
  await enterLqr(page, [1000, 6000, 0, 0], 10);
  assert.ok(await page.isDisabled('#copy-matlab'), 'a stale design is not copied');

  // Pole placement: seed 000's SFC1.
  const place = await designInPage(async () => {
    await page.selectOption('#method-select', 'place');
    for (let k = 0; k < SFC1.poles.length; k += 1) {
      await page.fill(`input[data-pole-re="${k}"]`, String(SFC1.poles[k][0]));
      await page.fill(`input[data-pole-im="${k}"]`, String(SFC1.poles[k][1]));
    }
    await pressDesign(page);
  });
  assert.equal(await page.textContent('#design-error'), '');
  await page.click('#copy-matlab');
  await page.waitForSelector('.snippet-box[data-copied="matlab"]');
  const mp = await readClipboard();
  assert.equal(mp, matlabSnippet(place));
  assertSameK(octaveK(mp), await pageK(), 'page SFC1');
  assertSameK(octaveK(mp), seeds.seesaw.place[0].K, 'page SFC1', 'seed-values');
  await shot(page, 'place-copied');

  // A browser that refuses the clipboard: the text is shown, selected, to copy by hand.
  await page.evaluate(() => {
    navigator.clipboard.writeText = () => Promise.reject(new DOMException('denied', 'NotAllowedError'));
  });
  await page.click('#copy-python');
  await page.waitForSelector('.snippet-box[data-copied="python-shown"] #snippet-text:not([hidden])');
  assert.equal(await page.inputValue('#snippet-text'), pythonSnippet(place));
  const selected = await page.evaluate(() => {
    const t = document.getElementById('snippet-text');
    return document.activeElement === t && t.selectionStart === 0 && t.selectionEnd === t.value.length;
  });
  assert.ok(selected, 'the shown text is focused and selected');
  await shot(page, 'clipboard-refused');
  assert.deepEqual(problems, []);
});
