// The help panel (web/js/help.js, issue 13): every metric of a finished run has a "?" that
// opens the help at that metric's entry (focused, scrolled to the top of the panel) with the
// server's formula; each of the run's checks opens its own entry, which names its metric and
// threshold as GET /api/plants gives them; every plant's checks are in the help; Escape
// closes it and the focus goes back to the "?" it came from. All with the keyboard.
import { test } from 'node:test';
import assert from 'node:assert/strict';
import { useLab, openDashboard, screenshots, designSeesawLqr1, runFast } from './support.mjs';

const lab = useLab();
const shot = screenshots('help');

// The formula each metric's entry must show (core/metrics/metrics.hpp, shared/REFERENCE.md).
const FORMULAS = {
  balance_time_s: [/t_b = min \{ t_k : \|y\(t_k\)\| ≤ b \}/, /b = 0\.05 rad/],
  deviation_index: [/I_p = \(1\/W\) ∫ from t_b to t_b \+ W of \|y\(t\)\| dt/, /W = 10 s/],
  max_abs_after_balance: [/max \{ \|y\(t_k\)\| : t_k ≥ t_b \}/],
  'spread.mean': [/e_k = x_k − mean\(x\)/, /A = \{ e_k > 0 \},\s+B = \{ e_k < 0 \}/, /mean = mean_A\(e\) − mean_B\(e\)/],
  'spread.rms4': [/RMS-4 = \(mean_A\(e⁴\)\)\^\(1\/4\) \+ \(mean_B\(\|e\|⁴\)\)\^\(1\/4\)/],
  'spread.rms6': [/RMS-6 = \(mean_A\(e⁶\)\)\^\(1\/6\) \+ \(mean_B\(\|e\|⁶\)\)\^\(1\/6\)/],
};

// Opens the help from the "?" with data-help=key in the metrics panel (focus + Enter) and
// reads the panel: which entry is current and focused, where it sits, its formula text.
async function openFrom(page, selector) {
  await page.focus(selector);
  await page.keyboard.press('Enter');
  await page.waitForSelector('#help-panel[open]');
  return page.evaluate(() => {
    const d = document.getElementById('help-panel');
    const bodyBox = d.querySelector('.help-body').getBoundingClientRect();
    const current = [...d.querySelectorAll('.help-entry[aria-current="true"]')];
    const e = current[0];
    const r = e ? e.getBoundingClientRect() : null;
    return {
      current: current.map((n) => n.dataset.helpEntry),
      focused: document.activeElement === e,
      offset: r ? Math.round(r.top - bodyBox.top) : null,
      bodyHeight: Math.round(bodyBox.height),
      formula: e ? [...e.querySelectorAll('[data-formula]')].map((f) => f.innerText).join('\n') : '',
      text: e ? e.innerText : '',
      panelRight: Math.round(d.getBoundingClientRect().right),
      viewport: innerWidth,
    };
  });
}

// Escape closes the panel; resolves to whether the focus went back to `selector` (within 2 s:
// the dialog's close event comes a task after it closed).
async function closeWithEscape(page, selector) {
  await page.keyboard.press('Escape');
  await page.waitForFunction(() => !document.getElementById('help-panel').open);
  return page.waitForFunction((s) => document.activeElement === document.querySelector(s), selector, { timeout: 2000 })
    .then(() => true, () => false);
}

test('each metric and check of a run opens the help at its entry, with its formula', async () => {
  const { page, problems } = await openDashboard(lab.browser.context, lab.server.url);
  await designSeesawLqr1(page);
  const id = await runFast(page, 'help run');
  await page.waitForSelector('#metrics-panel [data-metric="spread.theta.rms6"]');
  const run = await (await page.request.get(`${lab.server.url}/api/runs/${id}`)).json();
  const checks = run.metrics.checks;
  assert.ok(checks.length >= 2, `the seesaw run has ${checks.length} checks`);

  const keys = await page.$$eval('#metrics-panel button.help-link', (bs) => bs.map((b) => b.dataset.help));
  for (const k of Object.keys(FORMULAS)) assert.ok(keys.includes(k), `no "?" for ${k} in the metrics panel (found ${keys.join(', ')})`);
  for (const c of checks) assert.ok(keys.includes(`check:seesaw:${c.id}`), `no "?" for the check ${c.id}`);

  let n = 0;
  for (const [key, patterns] of Object.entries(FORMULAS)) {
    // The first "?" of that key: a metric card's, or the spreads table's column head.
    const sel = `#metrics-panel button.help-link[data-help="${key}"]`;
    const h = await openFrom(page, sel);
    if (n++ === 0) await shot(page, `help-${key}`);
    assert.deepEqual(h.current, [key], `the help opened at ${h.current.join(', ') || 'no entry'} for ${key}`);
    assert.ok(h.focused, `the ${key} entry has not the focus`);
    assert.ok(h.offset >= -1 && h.offset <= 40, `the ${key} entry is ${h.offset} px from the top of the ${h.bodyHeight} px panel`);
    assert.ok(h.panelRight <= h.viewport, `the panel ends at ${h.panelRight} px of ${h.viewport}`);
    for (const p of patterns) assert.match(h.formula, p, `the ${key} entry's formula`);
    assert.ok(await closeWithEscape(page, sel), `Escape did not give the focus back to the ${key} "?"`);
  }

  for (const c of checks) {
    const sel = `#metrics-panel [data-check="${c.id}"] button.help-link`;
    const h = await openFrom(page, sel);
    assert.deepEqual(h.current, [`check:seesaw:${c.id}`]);
    assert.ok(h.focused);
    assert.ok(h.offset >= -1 && h.offset <= 40, `the check ${c.id} entry is ${h.offset} px from the top`);
    assert.ok(h.formula.includes(`${c.metric} < ${c.threshold}${c.unit ? ` ${c.unit}` : ''}`), `the check ${c.id} entry shows "${h.formula}"`);
    assert.ok(h.text.includes(c.label), `the check ${c.id} entry does not name "${c.label}"`);
    assert.ok(await closeWithEscape(page, sel));
  }
  await shot(page, 'closed');
  assert.deepEqual(problems, []);
});

test('the header\'s Help lists every check of every plant the server has', async () => {
  const page = lab.browser.context.pages()[0];
  const plants = await (await page.request.get(`${lab.server.url}/api/plants`)).json();
  const list = Array.isArray(plants) ? plants : plants.plants;
  await page.focus('#help-open');
  await page.keyboard.press('Enter');
  await page.waitForSelector('#help-panel[open]');
  const entries = await page.$$eval('#help-panel .help-entry', (es) => es.map((e) => ({ key: e.dataset.helpEntry, text: e.innerText })));
  await shot(page, 'from-header');
  for (const p of list) {
    for (const c of p.checks) {
      const e = entries.find((x) => x.key === `check:${p.id}:${c.id}`);
      assert.ok(e, `no help entry for ${p.id}'s check ${c.id}`);
      assert.ok(e.text.includes(c.label) && e.text.includes(String(c.threshold)), `${p.id}'s ${c.id}: ${e.text}`);
    }
  }
  assert.ok(await closeWithEscape(page, '#help-open'), 'Escape did not give the focus back to Help');
});
