// The identification panel end to end (issue 12): a logger's CSV of the QUBE (time in ms,
// the arm in degrees, its own column names) imported through the page with its columns and
// units mapped, b_r, b_p and k_m (k_t tied) fitted from guesses 2x off, the cost drawn as it
// falls, the estimates within 2 % of the simulator's parameters (seed 003 Table 4.6: b_r
// 0.0027, b_p 4.3e-5, k_m = k_t 0.042) with their standard errors, the overlay of measured and
// simulated outputs, and "Use these parameters" putting them into the design panel's table.
// The errors a student meets say what is wrong: no run chosen, a bad cell in the file (its line).
// The "measurement" is the simulator's own open-loop run under a PRBS input, made in the run
// panel (K = 0, the Excitation fieldset: controller.excitation). Screenshots in
// build/web-artifacts/identify/.
import { test } from 'node:test';
import assert from 'node:assert/strict';
import { mkdtempSync, writeFileSync, rmSync } from 'node:fs';
import { tmpdir } from 'node:os';
import path from 'node:path';
import { pathToFileURL } from 'node:url';
import { useLab, openDashboard, screenshots, relClose, webRoot } from './support.mjs';

const lab = useLab();
const TRUTH = { b_r: 0.0027, b_p: 4.3e-5, k_m: 0.042 };

async function api(method, p, body) {
  const res = await fetch(`${lab.server.url}${p}`, {
    method,
    headers: body === undefined ? {} : { 'Content-Type': 'application/json' },
    body: body === undefined ? undefined : JSON.stringify(body),
  });
  const text = await res.text();
  return { status: res.status, text, json: () => JSON.parse(text) };
}

// The simulator's QUBE, hanging, under a 1 V PRBS (0.2-5 Hz) for 8 s at 2 ms, made in the run
// panel (K = 0 entered directly, the Excitation fieldset), then written as a logger's CSV.
async function prbsRunThroughThePage(page) {
  await page.selectOption('#method-select', 'K');
  for (const input of await page.$$('input[data-k]')) await input.fill('0');
  if (await page.isChecked('#realtime-checkbox')) await page.uncheck('#realtime-checkbox');
  await page.fill('#duration-input', '8');
  await page.fill('#dt-input', '0.002');
  for (const [i, v] of [0, Math.PI, 0, 0].entries()) await page.fill(`#x0-input-${i}`, String(v));
  await page.selectOption('#excitation-shape', 'prbs');
  await page.fill('#excitation-amplitude', '1');
  await page.fill('#excitation-f-low', '0.2');
  await page.fill('#excitation-f-high', '5');
  await page.fill('#run-name', 'PRBS source');
  const created = page.waitForResponse((r) => r.url().endsWith('/api/runs') && r.request().method() === 'POST');
  await page.click('#run-button');
  const res = await created;
  assert.equal(res.status(), 201, await res.text());
  const sent = JSON.parse(res.request().postData());
  assert.deepEqual(sent.controller.excitation, { shape: 'prbs', amplitude: 1, band_hz: [0.2, 5] });
  const { id } = await res.json();
  await page.waitForSelector('#run-status[data-status="completed"]', { timeout: 60000 });
  return id;
}

async function loggerCsv(id, dir) {
  const csv = (await api('GET', `/api/runs/${id}/samples.csv`)).text.trim().split('\n');
  const head = csv[0].split(',');
  const col = (n) => head.indexOf(n);
  const lines = ['time_ms,arm_deg,pend_rad,volts'];
  for (const line of csv.slice(1)) {
    const c = line.split(',').map(Number);
    lines.push(`${c[col('t_s')] * 1000},${c[col('arm_meas_rad')] * 180 / Math.PI},${c[col('pendulum_meas_rad')]},${c[col('u_V')]}`);
  }
  // The input is the PRBS: +/- 1 V only.
  for (const line of csv.slice(1)) assert.equal(Math.abs(Number(line.split(',')[col('u_V')])), 1);
  const file = path.join(dir, 'qube-logger.csv');
  writeFileSync(file, `${lines.join('\n')}\n`);
  const bad = path.join(dir, 'bad.csv');
  writeFileSync(bad, 'time_ms,arm_deg,pend_rad,volts\n0,0,3.14,0\n2,zero,3.14,0\n');
  return { file, bad, rows: lines.length - 1 };
}

test('import a CSV, fit b_r, b_p, k_m, see the cost and the overlay, use the estimates', async () => {
  const dir = mkdtempSync(path.join(tmpdir(), 'fulcrum-web-identify-'));
  try {
    const shot = screenshots('identify');
    const { page, problems } = await openDashboard(lab.browser.context, lab.server.url);
    await page.selectOption('#plant-select', 'qube');
    await page.waitForSelector('#identify-params tr[data-name="b_r"]');
    const source = await prbsRunThroughThePage(page);
    const { file, bad, rows } = await loggerCsv(source, dir);

    // A bad cell: the server's refusal names the line and the column.
    await page.click('#import-box summary');
    await page.setInputFiles('#import-file', bad);
    await page.waitForSelector('#import-col-t option[value="time_ms"]', { state: 'attached' });
    await page.selectOption('#import-col-arm', 'arm_deg');
    await page.click('#import-button');
    await page.waitForFunction(() => document.getElementById('import-error').textContent.includes('line 3'));
    assert.match(await page.textContent('#import-error'), /arm_deg/);

    // The logger's file, mapped: time in ms, the arm in degrees, the pendulum in rad, volts.
    await page.setInputFiles('#import-file', file);
    await page.waitForFunction(() => document.getElementById('import-status').textContent.includes('4 columns'));
    await page.selectOption('#import-col-t', 'time_ms');
    await page.selectOption('#import-unit-t', 'ms');
    await page.selectOption('#import-col-arm', 'arm_deg');
    await page.selectOption('#import-unit-arm', 'deg');
    await page.selectOption('#import-col-pendulum', 'pend_rad');
    await page.selectOption('#import-col-input', 'volts');
    await page.fill('#import-name', 'logger sweep');
    await page.click('#import-button');
    await page.waitForFunction(() => document.getElementById('import-status').textContent.includes('imported as run'));
    assert.match(await page.textContent('#import-status'), new RegExp(`\\(${rows} samples\\)`));
    const imported = Number(/run (\d+)/.exec(await page.textContent('#import-status'))[1]);
    const run = (await api('GET', `/api/runs/${imported}`)).json();
    assert.equal(run.source, 'imported');
    assert.equal(run.name, 'logger sweep');
    await shot(page, 'imported');

    // Nothing chosen to fit from: said before anything is sent.
    await page.waitForSelector(`#identify-data option[value="${imported}"]`, { state: 'attached' });
    await page.$eval('#identify-data', (s) => { for (const o of s.options) o.selected = false; });
    await page.click('#identify-button');
    await page.waitForFunction(() => document.getElementById('identify-error').textContent.includes('choose at least one estimation run'));

    // b_r, b_p, k_m (k_t tied) from guesses 2x off.
    await page.selectOption('#identify-data', String(imported));
    const guess = { b_r: 0.0054, b_p: 2.15e-5, k_m: 0.084 };
    for (const [name, g] of Object.entries(guess)) {
      await page.check(`input[data-estimate="${name}"]`);
      await page.fill(`input[data-initial="${name}"]`, String(g));
    }
    await page.fill('input[data-min="b_p"]', '');
    await page.fill('input[data-max="b_p"]', '');
    await page.selectOption('select[data-tie="k_m"]', 'k_t');
    await page.click('#identify-button');
    await page.waitForSelector('#identify-status[data-status="completed"]', { timeout: 60000 });
    assert.equal(await page.textContent('#identify-error'), '');

    // The cost, drawn point by point, falls.
    const points = Number(await page.getAttribute('#identify-cost', 'data-points'));
    assert.ok(points >= 3, `cost points: ${points}`);
    const job = (await api('GET', '/api/identify/1')).json();
    assert.equal(job.status, 'completed');
    assert.deepEqual(job.runs.estimation, [imported]);
    assert.ok(job.result.cost.at(-1) < 1e-2 * job.result.cost[0]);

    // The estimates, within 2 % of the simulator's, each with its standard error.
    for (const [name, truth] of Object.entries(TRUTH)) {
      const v = Number(await page.getAttribute(`#identify-estimates tr[data-param="${name}"] td[data-value]`, 'data-value'));
      assert.ok(relClose(v, truth, 0.02), `${name} = ${v}, truth ${truth}`);
      assert.match(await page.textContent(`#identify-estimates tr[data-param="${name}"]`), /±/);
    }
    assert.match(await page.textContent('#identify-estimates tr[data-param="k_m"]'), /= k_t/);
    // The fit per output, and the overlay of both outputs.
    const fit = Number(await page.getAttribute('#identify-fit tr[data-fit="estimation:0:arm"] td:nth-child(4)', 'data-value'));
    assert.ok(fit > 99, `arm fit ${fit} %`);
    for (const out of ['arm', 'pendulum']) await page.waitForSelector(`#identify-overlay .plot[data-overlay="estimation:${out}"] canvas`);
    await page.$eval('#identify-panel', (e) => e.scrollIntoView());
    await shot(page, 'identified');

    // As a params file for fulcrum design / simulate: the estimates and the tied k_t.
    const href = await page.getAttribute('#identify-download', 'href');
    const fragment = JSON.parse(decodeURIComponent(href.slice(href.indexOf(',') + 1)));
    assert.equal(fragment.plant, 'qube');
    assert.deepEqual(Object.keys(fragment.params).sort(), ['b_p', 'b_r', 'k_m', 'k_t']);
    assert.equal(fragment.params.k_t, fragment.params.k_m);

    // Into the design panel's table.
    await page.click('#identify-apply');
    await page.waitForFunction(() => document.getElementById('identify-apply-note').textContent.includes('parameter table'));
    for (const name of ['b_r', 'k_m', 'k_t']) {
      const shown = Number(await page.inputValue(`#params-table input[data-param="${name}"]`));
      assert.ok(relClose(shown, TRUTH[name === 'k_t' ? 'k_m' : name], 0.02), `${name} in the table: ${shown}`);
    }
    await page.waitForFunction(() => document.querySelector('#params-table tr[data-name="b_r"]').classList.contains('edited'));
    await shot(page, 'applied');

    // The identification is stored: chosen again from the list, its result comes back.
    await page.waitForSelector('#identify-history option[value="1"]', { state: 'attached' });
    await page.evaluate(() => { document.getElementById('identify-results').replaceChildren(); });
    await page.selectOption('#identify-history', '1');
    await page.waitForSelector('#identify-estimates tr[data-param="b_r"]');
    assert.match(await page.textContent('#identify-status'), /identification 1 completed/);
    assert.deepEqual(problems, []);
  } finally {
    rmSync(dir, { recursive: true, force: true });
  }
});

test("the import form's column guesses: an exported run's header by name and unit, never another unit", async () => {
  const { guessColumn } = await import(pathToFileURL(path.join(webRoot, 'js', 'identify', 'csv_header.js')).href);
  const names = ['t_s', 'arm_rad', 'pendulum_rad', 'u_V', 'arm_meas_rad', 'pendulum_meas_rad', 'mode'];
  assert.equal(guessColumn(names, 't', ['time', 'time_s'], 's'), 't_s');
  assert.equal(guessColumn(names, 'arm', [], 'rad'), 'arm_meas_rad');  // the measurement first
  assert.equal(guessColumn(names, 'u', ['volts'], 'V'), 'u_V');
  assert.equal(guessColumn(['t', 'arm_deg'], 'arm', [], 'rad'), '');  // degrees are not radians
  assert.equal(guessColumn(['t', 'arm', 'arm_meas'], 'arm', [], 'rad'), 'arm');  // a bare name first
});
