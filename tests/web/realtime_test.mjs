// Joining a realtime run in progress: a run started through the API (as a script would),
// then opened from the dashboard's history while it goes; the plot must grow as samples
// stream in, and end with the run's full length. Screenshots in build/web-artifacts/realtime/.
import { test } from 'node:test';
import assert from 'node:assert/strict';
import { useLab, openDashboard, screenshots, seeds } from './support.mjs';

const lab = useLab();

const drawn = (page) =>
  page.$$eval('#plots .plot[data-signal]', (els) => Math.max(0, ...els.map((e) => Number(e.dataset.points || 0))));

test('join a realtime run in progress and see the plot grow', async () => {
  const shot = screenshots('realtime');
  // The page first (a slow machine takes seconds to start Chromium), then the run.
  const { page, problems } = await openDashboard(lab.browser.context, lab.server.url);
  const spec = {
    plant: 'seesaw', duration_s: 15, dt_s: 0.001, x0: seeds.seesaw.initial_state,
    controller: { method: 'lqr', Q_diag: seeds.seesaw.lqr[0].Q_diag, R: seeds.seesaw.lqr_R },
    actuator: { saturation_v: 6 }, realtime: true, name: 'realtime, joined from the dashboard',
  };
  const res = await fetch(`${lab.server.url}/api/runs`, { method: 'POST', headers: { 'Content-Type': 'application/json' }, body: JSON.stringify(spec) });
  assert.equal(res.status, 201);
  const { id } = await res.json();

  await page.waitForSelector(`#history-table tr[data-run-id="${id}"]`);
  await page.click(`#history-table tr[data-run-id="${id}"] button.open-run`);
  await page.waitForFunction(() => {
    const p = document.querySelector('#plots .plot[data-signal]');
    return p && Number(p.dataset.points) > 0;
  });
  const first = await drawn(page);
  await shot(page, 'joined');
  await page.waitForTimeout(1500);
  const second = await drawn(page);
  await shot(page, 'growing');
  // 1.5 s at 1 kHz: about 1,500 more samples (at least 1,000 allows for a slow machine).
  assert.ok(second - first >= 1000, `the plot grew from ${first} to ${second} samples`);
  assert.ok(second < 15001, 'still running');
  await page.waitForFunction(
    () => Number(document.querySelector('#plots .plot[data-signal]').dataset.points) === 15001, null, { timeout: 30000 });
  const run = await (await fetch(`${lab.server.url}/api/runs/${id}`)).json();
  assert.equal(run.status, 'completed');
  await shot(page, 'finished');
  assert.deepEqual(problems, []);
});
