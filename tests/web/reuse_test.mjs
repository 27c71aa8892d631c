// "Load this run's settings" (issue 13, Reuse): the history shows for a stored run the K, the
// Q/R or poles and the start state it used (#run-settings-box, from GET /api/runs/{id}), and
// #load-settings-button puts its spec back into the design and run panels so that Run
// repeats it: the new run's spec and K (read from the API) are the first run's, not those of
// the default run made in between.
import { test } from 'node:test';
import assert from 'node:assert/strict';
import { useLab, openDashboard, screenshots, enterLqr, runFast, relClose } from './support.mjs';

const lab = useLab();
const shot = screenshots('reuse');

const getRun = async (id) => (await fetch(`${lab.server.url}/api/runs/${id}`)).json();

async function startRun(page) {
  const created = page.waitForResponse((r) => r.url().endsWith('/api/runs') && r.request().method() === 'POST');
  await page.click('#run-button');
  const res = await created;
  assert.equal(res.status(), 201, await res.text());
  const { id } = await res.json();
  // The page shows this run (not the one opened before) as completed.
  await page.waitForFunction((rid) => new RegExp(`^run ${rid}\\b`).test(document.getElementById('run-id').textContent) &&
    document.getElementById('run-status').dataset.status === 'completed', id, { timeout: 60000 });
  return id;
}

// Opens run `id` from the history and loads its settings; resolves once they are in.
async function loadSettingsOf(page, id) {
  await page.click(`#history-table tr[data-run-id="${id}"] button.open-run`);
  await page.waitForSelector(`#run-settings-box[data-run-id="${id}"] #run-settings-k [data-k="0,0"]`);
  await page.click('#load-settings-button');
  await page.waitForSelector(`#run-settings-box[data-run-id="${id}"][data-loaded]`);
  return page.getAttribute('#run-settings-box', 'data-loaded');
}

const sameK = (a, b) => a.length === b.length && a.every((row, i) => row.every((v, j) => relClose(v, b[i][j], 1e-12)));

test('a run\'s Q, R and x0 loaded from the history: the panels show them and Run repeats its K', async () => {
  const { page, problems } = await openDashboard(lab.browser.context, lab.server.url);
  await page.selectOption('#plant-select', 'seesaw');
  await page.waitForSelector('#matrix-A td');

  // Run 1: non-default Q, R, x0, duration and dt, fast.
  const Q1 = [1000, 5000, 10, 1], R1 = 3, x01 = [-0.25, 0.1, 0.05, -0.02];
  await enterLqr(page, Q1, R1);
  for (let i = 0; i < x01.length; i += 1) await page.fill(`#x0-input-${i}`, String(x01[i]));
  await page.fill('#duration-input', '5');
  await page.fill('#dt-input', '0.002');
  if (await page.isChecked('#realtime-checkbox')) await page.uncheck('#realtime-checkbox');
  await page.fill('#run-name', 'tuned');
  const id1 = await startRun(page);
  const run1 = await getRun(id1);
  assert.deepEqual(run1.spec.controller, { method: 'lqr', Q_diag: Q1, R: R1 });
  assert.deepEqual(run1.spec.x0, x01);

  // Run 2: a fresh page, the plant's defaults and the seed's start.
  await page.reload();
  await page.waitForSelector('body[data-ready="true"]');
  await page.selectOption('#plant-select', 'seesaw');
  await page.waitForSelector('#matrix-A td');
  const id2 = await runFast(page, 'defaults');
  const run2 = await getRun(id2);
  assert.ok(!sameK(run1.K, run2.K), 'the default run has another K than run 1');
  assert.notDeepEqual(run2.spec.x0, x01);

  // Another plant shown, so that loading has to switch back.
  await page.selectOption('#plant-select', 'qube');
  await page.waitForFunction(() => document.getElementById('plant-select').value === 'qube' && document.querySelector('#x0-input-0'));

  // The history shows run 1's K, Q/R and start state.
  await page.waitForSelector(`#history-table tr[data-run-id="${id1}"]`);
  await page.click(`#history-table tr[data-run-id="${id1}"] button.open-run`);
  await page.waitForSelector(`#run-settings-box[data-run-id="${id1}"] #run-settings-k [data-k="0,0"]`);
  const shownK = await page.$$eval('#run-settings-k [data-k]', (cells) => cells.map((c) => [c.dataset.k, Number(c.dataset.value)]));
  assert.deepEqual(shownK, run1.K[0].map((v, j) => [`0,${j}`, v]));
  const shownX0 = await page.$$eval('#run-settings-x0 [data-x0]', (cells) => cells.map((c) => Number(c.dataset.value)));
  assert.deepEqual(shownX0, x01);
  const text = await page.textContent('#run-settings-box');
  assert.match(text, /Q_diag\s*\[1000, 5000, 10, 1\]/);
  assert.match(text, /R\s*3/);
  await shot(page, 'run1-settings');

  // Load them: the panels hold run 1's spec.
  assert.equal(await loadSettingsOf(page, id1), 'all', await page.textContent('#load-settings-status'));
  assert.equal(await page.inputValue('#plant-select'), 'seesaw');
  assert.equal(await page.inputValue('#method-select'), 'lqr');
  assert.equal(await page.inputValue('#domain-select'), 'continuous');
  for (let i = 0; i < Q1.length; i += 1) assert.equal(Number(await page.inputValue(`input[data-q="${i},${i}"]`)), Q1[i], `Q[${i}][${i}]`);
  assert.equal(Number(await page.inputValue('#r-input')), R1);
  for (let i = 0; i < x01.length; i += 1) assert.equal(Number(await page.inputValue(`#x0-input-${i}`)), x01[i], `x0[${i}]`);
  assert.equal(Number(await page.inputValue('#duration-input')), 5);
  assert.equal(Number(await page.inputValue('#dt-input')), 0.002);
  assert.equal(await page.isChecked('#realtime-checkbox'), false);
  await shot(page, 'run1-loaded');

  // Run: the new run is run 1 again.
  const id3 = await startRun(page);
  const run3 = await getRun(id3);
  assert.deepEqual(run3.spec.controller, run1.spec.controller);
  assert.deepEqual(run3.spec.x0, run1.spec.x0);
  assert.equal(run3.spec.dt_s, 0.002);
  assert.equal(run3.spec.duration_s, 5);
  assert.ok(sameK(run3.K, run1.K), `run ${id3} K ${JSON.stringify(run3.K)} is run ${id1}'s ${JSON.stringify(run1.K)}`);
  assert.ok(!sameK(run3.K, run2.K));
  assert.deepEqual(problems, []);
});

// A pole placement made through the API with the run panel's other settings (noise, a
// disturbance, a PRBS excitation, no saturation) and an edited parameter: all of it is loaded.
test('a pole placement with noise, a disturbance, an excitation and an edited parameter is loaded whole', async () => {
  const poles = [-13.5729, -7, [-1.7025, 1.1532], [-1.7025, -1.1532]];
  const spec = {
    plant: 'seesaw', name: 'api placement', duration_s: 4, dt_s: 0.001, realtime: false,
    params: { m_c: 0.8 },
    x0: [0.1, -0.05, 0, 0],
    controller: { method: 'place', poles, excitation: { shape: 'prbs', amplitude: 0.5, band_hz: [0.3, 4] } },
    actuator: { saturation_v: null },
    sensors: { noise_std: [0.001, 0.001] },
    disturbances: [{ type: 'input_step', t_s: 2, magnitude: 0.4 }],
  };
  const res = await fetch(`${lab.server.url}/api/runs`, { method: 'POST', headers: { 'Content-Type': 'application/json' }, body: JSON.stringify(spec) });
  const body = await res.text();
  assert.equal(res.status, 201, body);
  const { id } = JSON.parse(body);
  for (let i = 0; i < 100 && (await getRun(id)).status !== 'completed'; i += 1) await new Promise((r) => setTimeout(r, 100));
  const run = await getRun(id);
  assert.equal(run.status, 'completed');

  const { page, problems } = await openDashboard(lab.browser.context, lab.server.url);
  await page.waitForSelector(`#history-table tr[data-run-id="${id}"]`);
  assert.equal(await loadSettingsOf(page, id), 'all', await page.textContent('#load-settings-status'));
  assert.equal(await page.inputValue('#method-select'), 'place');
  const re = await page.$$eval('input[data-pole-re]', (ins) => ins.map((i) => Number(i.value)));
  const im = await page.$$eval('input[data-pole-im]', (ins) => ins.map((i) => Number(i.value)));
  assert.deepEqual(re, [-13.5729, -7, -1.7025, -1.7025]);
  assert.deepEqual(im, [0, 0, 1.1532, -1.1532]);
  assert.equal(Number(await page.inputValue('input[data-param="m_c"]')), 0.8);
  assert.equal(await page.inputValue('#saturation-input'), '');
  assert.equal(Number(await page.inputValue('#noise-input')), 0.001);
  assert.equal(await page.inputValue('#disturbance-type'), 'input_step');
  assert.equal(Number(await page.inputValue('#disturbance-time')), 2);
  assert.equal(Number(await page.inputValue('#disturbance-magnitude')), 0.4);
  assert.equal(await page.inputValue('#excitation-shape'), 'prbs');
  assert.equal(Number(await page.inputValue('#excitation-amplitude')), 0.5);
  assert.equal(Number(await page.inputValue('#excitation-f-low')), 0.3);
  assert.equal(Number(await page.inputValue('#excitation-f-high')), 4);
  await shot(page, 'placement-loaded');

  const again = await startRun(page);
  const rerun = await getRun(again);
  const { name, ...want } = run.spec;
  const { name: name2, ...got } = rerun.spec;
  assert.deepEqual(got, want);
  assert.ok(sameK(rerun.K, run.K), `K ${JSON.stringify(rerun.K)} vs ${JSON.stringify(run.K)}`);
  assert.deepEqual(problems, []);
});

// A discrete LQR (lqrd at the run's dt), and a QUBE run with a gain given directly, a
// Luenberger observer with complex poles, the energy swing-up and a catch range: each loaded
// into the editors it belongs to, and Run posts the same spec and gets the same K.
test('a discrete LQR, and a QUBE gain given directly with an observer, swing-up and catch range, are loaded and repeated', async () => {
  const specs = [
    { plant: 'seesaw', duration_s: 3, dt_s: 0.002, realtime: false, x0: [-0.3, 0.2, 0, 0],
      controller: { method: 'lqrd', Ts: 0.002, Q_diag: [2000, 6000, 0, 0], R: 10 }, actuator: { saturation_v: 6 } },
    { plant: 'qube', duration_s: 3, dt_s: 0.001, realtime: false, x0: [0, 3.141592653589793, 0, 0],
      controller: { K: [[-2, 35, -1.5, 3]], estimator: { type: 'luenberger', poles: [[-80, 10], [-80, -10], -100, -110] },
        catch_deg: 25, swing_up: { k_e: 800, a_max: 4 } },
      actuator: { saturation_v: 10 } },
  ];
  const { page, problems } = await openDashboard(lab.browser.context, lab.server.url);
  for (const spec of specs) {
    const res = await fetch(`${lab.server.url}/api/runs`, { method: 'POST', headers: { 'Content-Type': 'application/json' }, body: JSON.stringify(spec) });
    const body = await res.text();
    assert.equal(res.status, 201, body);
    const { id } = JSON.parse(body);
    for (let i = 0; i < 100 && ['queued', 'running'].includes((await getRun(id)).status); i += 1) await new Promise((r) => setTimeout(r, 100));
    const run = await getRun(id);
    await page.click('#history-panel .history-reload');
    await page.waitForSelector(`#history-table tr[data-run-id="${id}"]`);
    assert.equal(await loadSettingsOf(page, id), 'all', await page.textContent('#load-settings-status'));
    assert.equal(await page.inputValue('#plant-select'), spec.plant);
    if (spec.controller.method === 'lqrd') {
      assert.equal(await page.inputValue('#method-select'), 'lqr');
      assert.equal(await page.inputValue('#domain-select'), 'discrete');
      assert.equal(Number(await page.inputValue('#dt-input')), 0.002);
    } else {
      assert.equal(await page.inputValue('#method-select'), 'K');
      const K = await page.$$eval('input[data-k]', (ins) => ins.map((i) => Number(i.value)));
      assert.deepEqual(K, spec.controller.K[0]);
      assert.equal(await page.inputValue('#estimator-select'), 'luenberger');
      assert.equal(await page.isChecked('#swingup-enabled'), true);
      assert.equal(Number(await page.inputValue('#swingup-k-e')), 800);
      assert.equal(Number(await page.inputValue('#catch-deg')), 25);
    }
    await shot(page, `${spec.plant}-loaded`);
    const again = await startRun(page);
    const rerun = await getRun(again);
    assert.deepEqual(rerun.spec, run.spec);
    assert.ok(sameK(rerun.K, run.K), `K ${JSON.stringify(rerun.K)} vs ${JSON.stringify(run.K)}`);
  }
  assert.deepEqual(problems, []);
});
