// The main path without a mouse: Tab to each control, type, Enter or Space to act. Every
// control on the way must be reachable in the tab order; the run must start and finish and
// its metrics show. Screenshots in build/web-artifacts/keyboard/.
import { test } from 'node:test';
import assert from 'node:assert/strict';
import { useLab, openDashboard, screenshots, seeds, relClose } from './support.mjs';

const lab = useLab();

// Presses Tab until the focused element matches `selector`; fails if it is not in the order.
async function tabTo(page, selector, max = 400) {
  for (let i = 0; i < max; i += 1) {
    if (await page.evaluate((s) => document.activeElement && document.activeElement.matches(s), selector)) return;
    await page.keyboard.press('Tab');
  }
  assert.fail(`${selector} is not reachable with Tab`);
}

async function typeInto(page, selector, text) {
  await tabTo(page, selector);
  await page.keyboard.press('Control+A');
  await page.keyboard.type(text);
}

test('design LQR1 and run it with the keyboard only', async () => {
  const shot = screenshots('keyboard');
  const { page, problems } = await openDashboard(lab.browser.context, lab.server.url);
  await page.evaluate(() => document.activeElement && document.activeElement.blur());

  await tabTo(page, '#plant-select');
  await page.selectOption('#plant-select', 'seesaw');  // a <select>'s options are keyboard-driven natively
  const lqr1 = seeds.seesaw.lqr[0];
  for (let i = 0; i < 4; i += 1) await typeInto(page, `input[data-q="${i},${i}"]`, String(lqr1.Q_diag[i]));
  await typeInto(page, '#r-input', String(seeds.seesaw.lqr_R));
  await tabTo(page, '#design-button');
  await page.keyboard.press('Enter');
  await page.waitForSelector('#k-result [data-k="0,0"]');
  const k00 = Number(await page.getAttribute('#k-result [data-k="0,0"]', 'data-value'));
  assert.ok(relClose(k00, lqr1.K[0][0], 1e-9), `K[0] = ${k00}`);
  await shot(page, 'designed');

  await tabTo(page, '#x0-preset-seed');
  await page.keyboard.press('Enter');
  await tabTo(page, '#realtime-checkbox');
  if (await page.isChecked('#realtime-checkbox')) await page.keyboard.press('Space');
  assert.equal(await page.isChecked('#realtime-checkbox'), false);
  await typeInto(page, '#run-name', 'keyboard only');
  await tabTo(page, '#run-button');
  await page.keyboard.press('Enter');
  await page.waitForSelector('#run-status[data-status="completed"]', { timeout: 60000 });
  await page.waitForSelector('[data-metric="balance_time_s"]');
  await shot(page, 'ran');

  // The run's CSV link and the history row's actions are in the tab order too.
  await tabTo(page, '#csv-link');
  await tabTo(page, '#history-table button.open-run');
  // app.css: :focus-visible { outline: 3px solid var(--focus) }, amber #f59e0b.
  const ring = await page.evaluate(() => {
    const s = getComputedStyle(document.activeElement);
    return { style: s.outlineStyle, width: s.outlineWidth, color: s.outlineColor };
  });
  assert.deepEqual(ring, { style: 'solid', width: '3px', color: 'rgb(245, 158, 11)' }, 'the focused control shows the focus ring');
  await shot(page, 'history-focus');
  assert.deepEqual(problems, []);
});
