// The run panel's inputs and its own live run: a comma in a number field is an inline error
// (not 5,5 read as 55) and starts nothing; a realtime run started here stays stoppable while
// the plots show a stored run, and Stop stops it. Screenshots in
// build/web-artifacts/run-input/.
import { test } from 'node:test';
import assert from 'node:assert/strict';
import { useLab, openDashboard, screenshots, seeds, designSeesawLqr1 } from './support.mjs';

const lab = useLab();
const LQR1 = seeds.seesaw.lqr[0];


const runsTotal = async () => (await (await fetch(`${lab.server.url}/api/runs`)).json()).total;
const runOf = async (id) => (await fetch(`${lab.server.url}/api/runs/${id}`)).json();

async function runError(page) {
  await page.waitForFunction(() => document.getElementById('run-error').textContent.trim() !== '');
  return page.textContent('#run-error');
}

test('a comma in a number field is an error naming it; nothing starts', async () => {
  const shot = screenshots('run-input');
  const { page, problems } = await openDashboard(lab.browser.context, lab.server.url);
  await designSeesawLqr1(page);
  assert.equal(await page.getAttribute('#saturation-input', 'type'), 'text');
  assert.equal(await page.getAttribute('#saturation-input', 'inputmode'), 'decimal');

  await page.fill('#saturation-input', '5,5');
  assert.equal(await page.inputValue('#saturation-input'), '5,5', 'the comma is kept as typed');
  await page.click('#run-button');
  const err = await runError(page);
  assert.match(err, /saturation/);
  assert.match(err, /use "\." as the decimal point/);
  assert.equal(await page.getAttribute('#saturation-input', 'aria-invalid'), 'true');
  await page.locator('#run-panel').scrollIntoViewIfNeeded();
  await shot(page, 'comma');

  // A negative with a comma in x0, and an empty required field: errors too.
  await page.fill('#saturation-input', '5.5');
  await page.fill('#x0-input-0', '-0,1');
  await page.click('#run-button');
  assert.match(await runError(page), /The start x_c.*decimal point/);
  assert.equal(await page.getAttribute('#x0-input-0', 'aria-invalid'), 'true');
  await page.click('#x0-preset-seed');
  await page.fill('#duration-input', '');
  await page.click('#run-button');
  assert.match(await runError(page), /The duration: enter a number/);
  assert.equal(await page.getAttribute('#duration-input', 'aria-invalid'), 'true');
  await page.fill('#duration-input', '1e1x');
  await page.click('#run-button');
  assert.match(await runError(page), /The duration: "1e1x" is not a number/);

  await page.waitForTimeout(300);
  assert.equal(await runsTotal(), 0, 'no run was started');
  assert.deepEqual(problems, []);
});

test('a start the rig cannot be in (the cart at 5 m, past its 0.407 m stop) is refused at its field, not clamped', async () => {
  // Issue 13: the seesaw's cart "at 5 m" used to start silently at the end stop, and the run
  // then passed. The server refuses it naming x0[0] and the range; the page marks the input.
  const { page, problems } = await openDashboard(lab.browser.context, lab.server.url);
  await designSeesawLqr1(page);
  const before = await runsTotal();
  await page.click('#x0-preset-seed');
  await page.fill('#x0-input-0', '5');
  await page.click('#run-button');
  const err = await runError(page);
  assert.match(err, /x_c = 5 m is outside the cart's travel/);
  assert.match(err, /-0\.407 to 0\.407 m/);
  assert.equal(await page.getAttribute('#x0-input-0', 'aria-invalid'), 'true');
  await page.waitForTimeout(300);
  assert.equal(await runsTotal(), before, 'no run was started');
  // The seed's own start rests on the ground stop (12.16 deg) and is accepted.
  await page.click('#x0-preset-seed');
  const plant = await (await fetch(`${lab.server.url}/api/plants/seesaw`)).json();
  assert.deepEqual(plant.start_ranges.map((r) => r.state), ['x_c', 'theta']);
  assert.deepEqual(problems, []);
});

test('a run that never balances: its spreads say why once, and their caption names where the definitions come from', async () => {
  // Issue 13: the same long "undefined" reason filled all 15 cells of the spreads table, and a
  // seesaw's spreads were captioned "(seed 001, 6.2)" as if they were that seed's numbers.
  const { page, problems } = await openDashboard(lab.browser.context, lab.server.url);
  await designSeesawLqr1(page);
  if (await page.isChecked('#realtime-checkbox')) await page.uncheck('#realtime-checkbox');
  await page.fill('#duration-input', '0.3');
  await page.fill('#dt-input', '0.001');
  await page.click('#x0-preset-seed');
  await page.click('#run-button');
  await page.waitForSelector('#run-status[data-status="completed"]', { timeout: 60000 });
  await page.waitForSelector('.spread-table');
  const reasons = await page.$$eval('.spread-table .metric-reason', (els) => els.map((e) => e.textContent));
  assert.equal(reasons.length, 1, `reasons shown: ${reasons.length}`);
  assert.match(reasons[0], /t_b|balance/);
  // Every cell still says it is undefined, with the reason in its title.
  const cells = await page.$$eval('.spread-table [data-metric^="spread."]', (els) => els.map((e) => [e.textContent, e.dataset.reason]));
  assert.equal(cells.length, 15);
  for (const [text, reason] of cells) {
    assert.equal(text, 'undefined');
    assert.equal(reason, reasons[0]);
  }
  const caption = await page.textContent('.spread-table caption');
  assert.doesNotMatch(caption, /\(seed 001, 6\.2\)$/);
  assert.match(caption, /definitions from seed 001, section 6\.2/);
  assert.deepEqual(problems, []);
});

test('the live run stays stoppable while a stored run is shown', async () => {
  const shot = screenshots('run-live');
  // A stored run to open meanwhile.
  const spec = {
    plant: 'seesaw', duration_s: 2, dt_s: 0.001, x0: seeds.seesaw.initial_state,
    controller: { method: 'lqr', Q_diag: LQR1.Q_diag, R: seeds.seesaw.lqr_R },
    realtime: false, name: 'stored, fast',
  };
  const res = await fetch(`${lab.server.url}/api/runs`, { method: 'POST', headers: { 'Content-Type': 'application/json' }, body: JSON.stringify(spec) });
  assert.equal(res.status, 201);
  const { id: storedId } = await res.json();
  for (let i = 0; i < 100 && (await runOf(storedId)).status !== 'completed'; i += 1) await new Promise((r) => setTimeout(r, 100));
  assert.equal((await runOf(storedId)).status, 'completed');

  const { page, problems } = await openDashboard(lab.browser.context, lab.server.url);
  // The run panel's "run-finished" events, seen through the page's own bus.
  await page.evaluate(async () => {
    const { bus } = await import('/js/state.js');
    window.finishedRuns = [];
    bus.on('run-finished', (d) => window.finishedRuns.push(d.id));
  });
  await designSeesawLqr1(page);
  await page.click('#x0-preset-seed');
  await page.fill('#saturation-input', '6');
  await page.fill('#duration-input', '10');
  if (!(await page.isChecked('#realtime-checkbox'))) await page.check('#realtime-checkbox');
  const created = page.waitForResponse((r) => r.url().endsWith('/api/runs') && r.request().method() === 'POST');
  await page.click('#run-button');
  const started = await created;
  assert.equal(started.status(), 201, await started.text());
  const { id: liveId } = await started.json();
  await page.waitForSelector('#run-status[data-status="running"]');
  assert.equal(await page.isEnabled('#stop-button'), true);
  assert.equal(await page.isDisabled('#run-button'), true);
  assert.equal(await page.isHidden('#live-run-bar'), true, 'no bar while the live run is shown');

  // Open the stored run: the live one goes on, Stop still stops it, Run waits.
  await page.waitForSelector(`#history-table tr[data-run-id="${storedId}"] button.open-run`);
  await page.click(`#history-table tr[data-run-id="${storedId}"] button.open-run`);
  await page.waitForSelector('#run-status[data-status="completed"]');
  assert.match(await page.textContent('#run-id'), new RegExp(`run ${storedId}\\b`));
  assert.equal((await runOf(liveId)).status, 'running');
  assert.equal(await page.isEnabled('#stop-button'), true, 'Stop stays enabled for the live run');
  assert.equal(await page.isDisabled('#run-button'), true, 'Run stays disabled while the live run goes');
  await page.waitForSelector('#live-run-bar:not([hidden])');
  assert.match(await page.textContent('#live-run-bar'), new RegExp(`run ${liveId} is running`));
  await page.locator('#run-panel').scrollIntoViewIfNeeded();
  await shot(page, 'stored-shown-live-bar');

  // Show brings the live run back into the plots.
  await page.click('#live-run-bar button');
  await page.waitForSelector('#live-run-bar', { state: 'hidden' });
  await page.waitForSelector('#run-status[data-status="running"]');
  assert.match(await page.textContent('#run-id'), new RegExp(`run ${liveId}\\b`));
  await page.waitForFunction(() => Number(document.querySelector('#plots .plot[data-signal]').dataset.points) > 0);

  // Again a stored run, then Stop: it stops the live run, found by polling.
  await page.click(`#history-table tr[data-run-id="${storedId}"] button.open-run`);
  await page.waitForSelector('#run-status[data-status="completed"]');
  await page.waitForSelector('#live-run-bar:not([hidden])');
  assert.equal((await runOf(liveId)).status, 'running', 'still going when Stop is pressed');
  await page.click('#stop-button');
  await page.waitForSelector('#live-run-bar', { state: 'hidden', timeout: 10000 });
  assert.equal((await runOf(liveId)).status, 'stopped');
  await page.waitForFunction(() => !document.getElementById('run-button').disabled);
  assert.equal(await page.isDisabled('#stop-button'), true);
  assert.deepEqual(await page.evaluate(() => window.finishedRuns), [liveId]);
  assert.match(await page.textContent('#run-id'), new RegExp(`run ${storedId}\\b`), 'the plots still show the stored run');
  await shot(page, 'stopped');
  assert.deepEqual(problems, []);
});
