// The dashboard's main path in real headless Chromium against a real server and SQLite file:
// pick the seesaw, enter LQR1's Q and R, see K equal to seed 000's Table 4 gain, run fast,
// see the plot and the metrics, download the CSV, find the run in the history, overlay it
// with a second run, and see an inline error for a bad Q. A screenshot per step goes to
// build/web-artifacts/dashboard/.
import { test } from 'node:test';
import assert from 'node:assert/strict';
import { readFileSync } from 'node:fs';
import { useLab, openDashboard, screenshots, seeds, relClose, enterLqr, pressDesign, runFast } from './support.mjs';

const seesaw = seeds.seesaw;
const LQR1 = seesaw.lqr[0];
const LQR2 = seesaw.lqr[1];
const lab = useLab();

async function readK(page, n) {
  const k = [];
  for (let j = 0; j < n; j += 1) k.push(Number(await page.getAttribute(`#k-result [data-k="0,${j}"]`, 'data-value')));
  return k;
}

test('design LQR1, run, metrics, CSV, history, overlay, bad Q', async () => {
  const shot = screenshots('dashboard');
  const { page, problems } = await openDashboard(lab.browser.context, lab.server.url);
  await shot(page, 'opened');

  // Swing-up is offered where the server has the model for it (the QUBE), not on the
  // Arduino rig; the seesaw has none.
  await page.selectOption('#plant-select', 'furuta');
  await page.waitForSelector('#swingup-unavailable:not([hidden])');
  assert.equal(await page.isDisabled('#swingup-enabled'), true);
  await page.selectOption('#plant-select', 'qube');
  await page.waitForSelector('#swingup-unavailable[hidden]', { state: 'attached' });
  assert.equal(await page.isDisabled('#swingup-enabled'), false);

  // The plant and its model.
  await page.selectOption('#plant-select', 'seesaw');
  await page.waitForSelector('#matrix-A td');
  assert.match(await page.textContent('#controllable'), /^controllable/);
  assert.equal(await page.locator('#pole-plot .pole-open').count(), 4);
  await shot(page, 'seesaw-model');

  // LQR1: K as seed 000's Table 4 (Octave's lqr), to the 12 digits the reference keeps.
  await enterLqr(page, LQR1.Q_diag, seesaw.lqr_R);
  await pressDesign(page);
  assert.equal(await page.textContent('#design-error'), '');
  const k = await readK(page, 4);
  LQR1.K[0].forEach((expected, j) => assert.ok(relClose(k[j], expected, 1e-9), `K[${j}] = ${k[j]}, seed ${expected}`));
  assert.equal(await page.locator('#pole-plot .pole-closed').count(), 4);
  await shot(page, 'lqr1-designed');

  // A fast run from the seed's start.
  const id1 = await runFast(page, 'LQR1 from the dashboard');
  const run1 = await (await page.request.get(`${lab.server.url}/api/runs/${id1}`)).json();
  assert.equal(run1.samples, 20001);
  const points = await page.$$eval('#plots .plot[data-signal]', (els) => els.map((e) => Number(e.dataset.points)));
  assert.ok(points.length >= 2, `plots: ${points}`);
  assert.ok(points.every((p) => p === 20001), `every plot drew 20,001 samples: ${points}`);
  const tb = Number((await page.textContent('[data-metric="balance_time_s"]')).match(/[\d.]+/)[0]);
  assert.ok(relClose(tb, run1.metrics.balance_time_s, 1e-3), `t_b shown ${tb}, stored ${run1.metrics.balance_time_s}`);
  assert.ok(tb < 5, 'the seed asks for t_b < 5 s');
  assert.equal(await page.getAttribute('[data-check="balance_time"]', 'class').then((c) => /pass/.test(c)), true);
  assert.equal(await page.getAttribute('[data-check="deviation_index"]', 'class').then((c) => /pass/.test(c)), true);
  await page.locator('#metrics-panel').scrollIntoViewIfNeeded();
  await shot(page, 'lqr1-run-metrics');

  // The CSV download: the header of fulcrum simulate --csv and one row per sample.
  const download = page.waitForEvent('download');
  await page.click('#csv-link');
  const file = await (await download).path();
  const lines = readFileSync(file, 'utf8').trimEnd().split('\n');
  // The API's columns (names) with their units from its layout, '/' written "_per_".
  assert.equal(lines[0], run1.layout.map((c) => (c.unit ? `${c.name}_${c.unit.replace('/', '_per_')}` : c.name)).join(','));
  // Each column with its unit (the seesaw's states: m, rad, m/s, rad/s; u in V).
  assert.equal(lines[0].split(',').slice(0, 6).join(','), 't_s,x_c_m,theta_rad,x_c_dot_m_per_s,theta_dot_rad_per_s,u_V');
  assert.equal(lines.length - 1, 20001);

  // The history has it; a second run (LQR2) to compare with.
  await page.waitForSelector(`#history-table tr[data-run-id="${id1}"]`);
  assert.match(await page.textContent(`#history-table tr[data-run-id="${id1}"]`), /LQR1 from the dashboard/);
  await enterLqr(page, LQR2.Q_diag, seesaw.lqr_R);
  await pressDesign(page);
  const k2 = await readK(page, 4);
  LQR2.K[0].forEach((expected, j) => assert.ok(relClose(k2[j], expected, 1e-9), `LQR2 K[${j}] = ${k2[j]}`));
  const id2 = await runFast(page, 'LQR2 from the dashboard');
  await page.waitForSelector(`#history-table tr[data-run-id="${id2}"]`);
  await page.locator('#history-panel').scrollIntoViewIfNeeded();
  await shot(page, 'history');

  // Overlay the two runs on the same axes.
  await page.check(`#history-table tr[data-run-id="${id1}"] input.overlay-pick`);
  await page.check(`#history-table tr[data-run-id="${id2}"] input.overlay-pick`);
  await page.click('#overlay-button');
  await page.waitForFunction(() => document.querySelectorAll('#overlay-legend [data-run-id]').length === 2);
  const legend = await page.$$eval('#overlay-legend [data-run-id]', (els) => els.map((e) => Number(e.dataset.runId)));
  assert.deepEqual(legend.sort(), [id1, id2].sort());
  await page.locator('#plots').scrollIntoViewIfNeeded();
  await shot(page, 'overlay');

  // A bad Q: a clear inline error naming it, and the input marked.
  await page.locator('#design-panel').scrollIntoViewIfNeeded();
  await page.fill('input[data-q="0,0"]', '-1');
  await pressDesign(page);
  const err = await page.textContent('#design-error');
  assert.match(err, /Q/);
  assert.ok((await page.locator('#design-panel [aria-invalid="true"]').count()) >= 1, 'the bad input is marked');
  await shot(page, 'bad-q');

  assert.deepEqual(problems, []);
});
