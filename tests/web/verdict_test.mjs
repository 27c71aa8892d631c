// The run's verdict apart from its status (issue 13): a seesaw that enters the band and swings
// over level onto its other stop completes, passes t_b < 5 s and fails its verdict; the
// history shows status and verdict in their own columns (completed no longer green) and
// filters by verdict; each rig shows its own checks (the QUBE is not given the Arduino rig's
// bounds, the Arduino rig is judged by seed 001's spread bounds). Screenshots in
// build/web-artifacts/verdict/.
import { test } from 'node:test';
import assert from 'node:assert/strict';
import { useLab, openDashboard, screenshots, designSeesawLqr1, pressDesign, runFastWith } from './support.mjs';

const lab = useLab();
const runOf = async (id) => (await fetch(`${lab.server.url}/api/runs/${id}`)).json();

// A fast run from x0 (array of strings as typed) for duration seconds; resolves to its id
// once its verdict is shown.
async function runFrom(page, x0, duration, name) {
  const { id } = await runFastWith(page, { name, duration, preset: null, x0 });
  await page.waitForSelector('#run-verdict[data-verdict]');
  return id;
}

const historyRow = (page, id) => page.locator(`#history-table tr[data-run-id="${id}"]`);

test('a seesaw that swings over level onto its other stop completes, passes t_b and fails its verdict', async () => {
  const shot = screenshots('verdict');
  const { page, problems } = await openDashboard(lab.browser.context, lab.server.url);
  await designSeesawLqr1(page);
  // The cart at its end stop (0.407 m) with the seesaw on its ground stop: the case.
  const over = await runFrom(page, ['0.407', '0.212232037043', '0', '0'], 6, 'over the top');
  const stored = await runOf(over);
  assert.equal(stored.status, 'completed');
  assert.ok(stored.metrics.balance_time_s < 0.5, `t_b ${stored.metrics.balance_time_s}`);
  assert.equal(await page.getAttribute('#run-verdict', 'data-verdict'), 'fail');
  assert.match(await page.textContent('#run-verdict .verdict-badge'), /FAIL/);
  assert.match(await page.textContent('#run-verdict'), /out of the \+-0\.05 rad band for 1\.\d+ s/);
  assert.match(await page.textContent('#run-verdict'), /run completed/);
  // At the top of the run panel too: "Completed" beside "FAIL", and not in the pass colour.
  assert.equal(await page.getAttribute('#run-verdict-chip', 'data-verdict'), 'fail');
  assert.equal((await page.textContent('#run-verdict-chip')).trim(), 'FAIL');
  const tops = await page.evaluate(() => ({
    status: getComputedStyle(document.getElementById('run-status')).backgroundColor,
    pass: getComputedStyle(document.querySelector('.run-verdict.verdict-fail')).backgroundColor,
  }));
  assert.notEqual(tops.status, tops.pass);
  // t_b's own check still passes, as it should: the verdict is what fails.
  assert.equal(await page.getAttribute('.checks [data-check="balance_time"]', 'class'), 'check pass');
  assert.equal(await page.getAttribute('.checks [data-check="stays_balanced"]', 'class'), 'check fail');
  await shot(page, 'swung-over');

  const good = await runFrom(page, ['-0.374', '0.212232037043', '0', '0'], 12, 'seed start');
  assert.equal(await page.getAttribute('#run-verdict', 'data-verdict'), 'pass');
  assert.equal(await page.getAttribute('#run-verdict-chip', 'data-verdict'), 'pass');
  assert.equal((await runOf(good)).metrics.verdict.result, 'pass');
  const chips = await page.evaluate(() => ({
    status: getComputedStyle(document.getElementById('run-status')).backgroundColor,
    pass: getComputedStyle(document.getElementById('run-verdict-chip')).backgroundColor,
  }));
  assert.notEqual(chips.status, chips.pass, 'the completed status does not wear the pass colour');

  // The history: status and verdict apart; "completed" is not the pass colour.
  await page.click('.history-reload');
  await historyRow(page, over).waitFor();
  await historyRow(page, good).waitFor();
  const cell = async (id, col) => (await historyRow(page, id).locator(`td.col-${col}`).textContent()).trim();
  assert.equal(await cell(over, 'status'), 'completed');
  assert.equal(await cell(over, 'verdict'), 'fail');
  assert.equal(await cell(good, 'verdict'), 'pass');
  const colours = await page.evaluate(([a, b]) => {
    const bg = (sel) => getComputedStyle(document.querySelector(sel)).backgroundColor;
    return { completed: bg(`tr[data-run-id="${a}"] td.col-status .badge`), pass: bg(`tr[data-run-id="${b}"] td.col-verdict .badge`) };
  }, [over, good]);
  assert.notEqual(colours.completed, colours.pass, 'a completed run does not wear the pass colour');
  // Filter by verdict (on the server: ?verdict=).
  const listed = page.waitForResponse((r) => r.url().includes('verdict=fail'));
  await page.selectOption('#history-filter-verdict', 'fail');
  await listed;
  await page.waitForFunction((id) => {
    const rows = [...document.querySelectorAll('#history-table tbody tr')];
    return rows.length === 1 && rows[0].dataset.runId === String(id);
  }, over);
  assert.match(await page.textContent('#history-total'), /1 run matches/);
  await page.selectOption('#history-filter-verdict', 'pass');
  await page.waitForFunction((id) => {
    const rows = [...document.querySelectorAll('#history-table tbody tr')];
    return rows.length === 1 && rows[0].dataset.runId === String(id);
  }, good);
  await shot(page, 'history-pass');
  assert.deepEqual(problems, []);
});

test("each rig is judged by its own checks: the QUBE by staying balanced, the Arduino rig by seed 001's spread bounds", async () => {
  const { page, problems } = await openDashboard(lab.browser.context, lab.server.url);
  const plants = await (await fetch(`${lab.server.url}/api/plants`)).json();
  const byId = Object.fromEntries((plants.plants || plants).map((p) => [p.id, p]));
  for (const id of ['qube', 'furuta']) {
    await page.selectOption('#plant-select', id);
    await page.waitForSelector('#matrix-A td');
    await pressDesign(page);
    assert.equal(await page.textContent('#design-error'), '');
    await page.click('#x0-preset-tilt');
    if (await page.isChecked('#realtime-checkbox')) await page.uncheck('#realtime-checkbox');
    await page.fill('#duration-input', '4');
    await page.click('#run-button');
    await page.waitForSelector('#run-status[data-status="completed"]', { timeout: 60000 });
    await page.waitForSelector('#run-verdict[data-verdict]');
    const shown = await page.$$eval('.checks .check', (els) => els.map((e) => [e.dataset.check, e.querySelector('.check-label').textContent]));
    assert.deepEqual(shown.map(([c]) => c), byId[id].checks.map((c) => c.id), `${id}: the plant's own checks`);
    for (const [, label] of shown) assert.doesNotMatch(label, /3 deg|30 deg/, `${id}: ${label}`);
    assert.equal(await page.getAttribute('#run-verdict', 'data-verdict'), 'pass', `${id} balances from 0.1 rad`);
  }
  const furuta = await page.$$eval('.checks .check-label', (els) => els.map((e) => e.textContent));
  assert.ok(furuta.some((l) => /RMS-4 spread of the pendulum < 6 deg/.test(l)), furuta.join(' | '));
  assert.deepEqual(problems, []);
});
