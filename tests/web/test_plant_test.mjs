// The dashboard knows no plant by name: a plant the server registers only for tests
// (tests/support/test_plant.cpp, `test_cart`: 2 states p [m] and v [m/s], one input u [V],
// no schematic) goes through the whole main path on the server's facts alone: the generic
// schematic, its parameters, the model summary, a pole placement from its default_design,
// a fast run from its own preset, the plot of its 2 states and the checks from
// metrics.checks; a run stored without checks says "no verdict stored". Needs
// FULCRUM_TEST_SERVE (tests/CMakeLists.txt sets it to <build>/tests/fulcrum_test_serve).
// Screenshots in build/web-artifacts/test-plant/.
import { test } from 'node:test';
import assert from 'node:assert/strict';
import { useLab, openDashboard, screenshots, relClose, pressDesign, runFastWith } from './support.mjs';

const testServe = process.env.FULCRUM_TEST_SERVE;
const ID = 'test_cart';

if (!testServe) {
  test('a test-only plant through the dashboard', {
    skip: 'FULCRUM_TEST_SERVE is not set: point it at <build>/tests/fulcrum_test_serve (ctest sets it)',
  }, () => {});
} else {
  const lab = useLab({ binary: testServe });

  const getJson = async (page, p) => {
    const res = await page.request.get(`${lab.server.url}${p}`);
    assert.equal(res.status(), 200, `GET ${p}: ${await res.text()}`);
    return res.json();
  };
  const dataValues = (page, selector) => page.$$eval(selector, (els) => els.map((e) => Number(e.dataset.value)));

  test('a test-only plant through the dashboard', async () => {
    const shot = screenshots('test-plant');
    const { page, problems } = await openDashboard(lab.browser.context, lab.server.url);
    const detail = await getJson(page, `/api/plants/${ID}`);
    const param = Object.fromEntries(detail.parameters.map((p) => [p.name, p.value]));
    const { a, b, c } = param;
    assert.deepEqual(detail.states, ['p', 'v']);

    // The plant the server lists, picked like any other.
    await page.waitForSelector(`#plant-select option[value="${ID}"]`, { state: 'attached' });
    await page.selectOption('#plant-select', ID);
    await page.waitForFunction(async (id) => (await import('/js/state.js')).state.plant?.id === id, ID);

    // No schematic: the generic drawing, naming the plant, its states and its input.
    assert.equal(await page.getAttribute('#plant-schematic', 'data-schematic'), 'generic');
    const drawing = await page.textContent('#plant-schematic');
    assert.match(drawing, new RegExp(detail.name.replace(/[()]/g, '\\$&')));
    assert.match(drawing, /states: p, v/);
    assert.match(await page.textContent('#plant-info'), /States: p \(m\), v \(m\/s\)/);

    // Its parameters, with their units.
    const shown = await page.$$eval('#params-table input[data-param]', (els) => els.map((e) => [e.dataset.param, Number(e.value)]));
    assert.deepEqual(shown, detail.parameters.map((p) => [p.name, p.value]));
    for (const p of detail.parameters)
      assert.equal((await page.textContent(`#params-table tr[data-name="${p.name}"] td.unit`)).trim(), p.unit);

    // The model summary: ẋ = [[0, 1], [a, −b]] x + [0; c] u (test_plant.cpp), from the
    // parameters the table shows; its open-loop poles the roots of s² + b s − a.
    assert.deepEqual(await dataValues(page, '#matrix-A tbody td'), [0, 1, a, -b]);
    assert.deepEqual(await dataValues(page, '#matrix-B tbody td'), [0, c]);
    assert.equal((await page.textContent('#controllable')).trim(), 'controllable (rank 2)');
    const open = await page.$$eval('#open-loop-poles li', (els) => els.map((e) => Number(e.dataset.re)).sort((x, y) => x - y));
    const disc = Math.sqrt(b * b + 4 * a);
    assert.equal(open.length, 2);
    assert.ok(relClose(open[0], (-b - disc) / 2, 1e-12) && relClose(open[1], (-b + disc) / 2, 1e-12), `open-loop poles ${open}`);
    assert.equal(await page.locator('#pole-plot .pole-open').count(), 2);
    // Neither a catch range nor a swing-up for this rig.
    assert.equal(await page.isHidden('#swingup-fields'), true);
    await shot(page, 'test-plant-model');

    // The editors start from its default_design: Q_diag and R, the poles, the observer poles.
    const dd = detail.default_design;
    assert.deepEqual(await page.$$eval('#q-grid input[data-q="0,0"], #q-grid input[data-q="1,1"]', (els) => els.map((e) => Number(e.value))), dd.Q_diag);
    assert.equal(Number(await page.inputValue('#r-input')), dd.R);
    await page.selectOption('#estimator-select', 'luenberger');
    assert.equal(await page.inputValue('#est-poles'), dd.observer_poles.map(([re]) => String(re)).join(', '));
    await page.selectOption('#estimator-select', 'high_pass');

    // Pole placement at the default poles: s² + (b + c k₂) s + (c k₁ − a) = (s − p₁)(s − p₂),
    // so K = [(p₁p₂ + a) / c, (−(p₁ + p₂) − b) / c].
    await page.selectOption('#method-select', 'place');
    const poles = dd.poles.map(([re]) => re);
    const re = await page.$$eval('#poles-list input[data-pole-re]', (els) => els.map((e) => Number(e.value)));
    assert.deepEqual(re, poles);
    await pressDesign(page);
    assert.equal(await page.textContent('#design-error'), '');
    const [p1, p2] = poles;
    const kRef = [(p1 * p2 + a) / c, (-(p1 + p2) - b) / c];
    const k = await dataValues(page, '#k-result [data-k]');
    assert.equal(k.length, 2);
    kRef.forEach((expected, j) => assert.ok(relClose(k[j], expected, 1e-9), `K[${j}] = ${k[j]}, expected ${expected}`));
    const closed = await page.$$eval('#closed-loop-poles li', (els) => els.map((e) => Number(e.dataset.re)).sort((x, y) => x - y));
    [...poles].sort((x, y) => x - y).forEach((p, i) => assert.ok(relClose(closed[i], p, 1e-9), `closed-loop pole ${closed[i]}`));
    await shot(page, 'test-plant-designed');

    // A fast run from its own preset (not the seed's start: it has none).
    const presetIds = await page.$$eval('.x0-presets button', (els) => els.map((e) => e.id));
    assert.deepEqual(presetIds, detail.presets.map((p) => `x0-preset-${p.id}`));
    const start = detail.presets.find((p) => p.x0.some((v) => v !== 0));
    await page.click(`#x0-preset-${start.id}`);
    assert.deepEqual([Number(await page.inputValue('#x0-input-0')), Number(await page.inputValue('#x0-input-1'))], start.x0);
    const { id } = await runFastWith(page, { name: 'test cart from the dashboard', preset: null });
    const run = await getJson(page, `/api/runs/${id}`);
    assert.equal(run.plant, ID);
    assert.deepEqual(run.spec.controller.poles, poles);
    assert.equal(run.samples, 20001);

    // The plot: both states (from the run's layout, by role) and the input, every sample.
    const states = run.layout.filter((col) => col.role === 'state').map((col) => col.name);
    assert.deepEqual(states, ['p', 'v']);
    const plotted = await page.$$eval('#plots .plot[data-signal]', (els) => els.map((e) => e.dataset.signals.split(' ')).flat());
    for (const s of [...states, 'u']) assert.ok(plotted.includes(s), `${s} is plotted: ${plotted}`);
    const points = await page.$$eval('#plots .plot[data-signal]', (els) => els.map((e) => Number(e.dataset.points)));
    assert.ok(points.length >= 2 && points.every((n) => n === 20001), `every plot drew 20,001 samples: ${points}`);
    assert.equal(await page.getAttribute('#plots .plot[data-signal="p"]', 'data-signal'), detail.balanced_signal);

    // The checks are the server's (metrics.checks), as many as it gave, with its labels and
    // verdicts; t_b < 3 s also holds by the number shown.
    const checks = run.metrics.checks;
    assert.deepEqual(checks.map((x) => x.id), detail.checks.map((x) => x.id));
    assert.equal(await page.locator('#metrics-panel [data-check]').count(), checks.length);
    for (const x of checks) {
      const cls = await page.getAttribute(`#metrics-panel [data-check="${x.id}"]`, 'class');
      assert.equal(/\bpass\b/.test(cls), x.pass === true, `${x.id}: ${cls}`);
      assert.equal((await page.textContent(`#metrics-panel [data-check="${x.id}"] .check-label`)).trim(), x.label);
    }
    const tb = Number(await page.getAttribute('[data-metric="balance_time_s"]', 'data-value'));
    assert.equal(tb, run.metrics.balance_time_s);
    assert.equal(checks.find((x) => x.id === 'balance_time').pass, tb < 3);
    // t_b against the continuous closed loop from (p₀, 0) at rest, distinct real poles:
    // p(t) = p₀ (p₂ e^(p₁t) − p₁ e^(p₂t)) / (p₂ − p₁), first |p| <= band. The run samples at
    // 1 ms with the high-pass velocity estimate, which moves it by a few ms.
    const pOf = (t) => (start.x0[0] * (p2 * Math.exp(p1 * t) - p1 * Math.exp(p2 * t))) / (p2 - p1);
    let lo = 0, hi = 20;
    for (let i = 0; i < 60; i += 1) {
      const mid = (lo + hi) / 2;
      if (Math.abs(pOf(mid)) > run.metrics.band) lo = mid;
      else hi = mid;
    }
    assert.ok(Math.abs(tb - hi) < 0.02, `t_b = ${tb} s, the continuous closed loop gives ${hi.toFixed(4)} s`);
    await page.locator('#metrics-panel').scrollIntoViewIfNeeded();
    await shot(page, 'test-plant-run');

    // A run stored before the server judged runs (no metrics.checks): no verdict, none made up.
    await page.route(`**/api/runs/${id}`, async (route) => {
      const r = await route.fetch();
      const body = await r.json();
      delete body.metrics.checks;
      await route.fulfill({ response: r, json: body });
    });
    await page.waitForSelector(`#history-table tr[data-run-id="${id}"] button.open-run`);
    await page.click(`#history-table tr[data-run-id="${id}"] button.open-run`);
    await page.waitForSelector('#metrics-panel [data-checks="none"]');
    assert.match(await page.textContent('#metrics-panel [data-checks="none"]'), /no verdict stored/);
    assert.equal(await page.locator('#metrics-panel [data-check]').count(), 0);
    await page.waitForSelector('#run-status[data-status="completed"]');
    await shot(page, 'test-plant-no-verdict');
    await page.unroute(`**/api/runs/${id}`);

    assert.deepEqual(problems, []);
  });
}
